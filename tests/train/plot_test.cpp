// Curves from metrics.jsonl and their picture (`rigctl plot`).
#include "client/plot_command.h"
#include "core/train/plot.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace autorig::train {
namespace {

const char* kLog =
    R"({"event":"step","epoch":0,"step":1,"values":{"loss":2.0,"lr":0.001}})" "\n"
    R"({"event":"step","epoch":0,"step":2,"values":{"loss":1.0,"lr":0.001}})" "\n"
    R"({"event":"epoch","epoch":0,"step":2,"train":{"loss":1.5},"validation":{"j2j":0.2,"characters":3}})" "\n"
    R"({"event":"checkpoint","path":"x","epoch":1,"step":2,"best":true,"metrics":{}})" "\n"
    R"({"event":"step","epoch":1,"step":3,"values":{"loss":0.9,"lr":null}})" "\n"
    "not json\n"
    // a resume from the checkpoint at step 2 redoes step 3
    R"({"event":"warning","message":"resumed"})" "\n"
    R"({"event":"step","epoch":1,"step":3,"values":{"loss":0.8,"lr":0.0005}})" "\n"
    R"({"event":"step","epoch":1,"step":4,"values":{"loss":0.7,"lr":0.0005}})" "\n";

TEST(Plot, ReadsSeriesAndReplacesRedoneSteps) {
  const Curves c = read_curves(kLog);
  EXPECT_EQ(c.bad_lines, 1);
  const auto& loss = c.series.at("train/loss");
  ASSERT_EQ(loss.size(), 4u);
  EXPECT_EQ(loss[2], (std::pair<double, double>{3, 0.8}));
  EXPECT_EQ(loss[3], (std::pair<double, double>{4, 0.7}));
  EXPECT_EQ(c.series.at("train/lr").size(), 4u);  // the null was skipped, then step 3 again
  EXPECT_EQ(c.series.at("validation/j2j").size(), 1u);
  EXPECT_EQ(c.series.at("epoch/train/loss")[0].second, 1.5);
}

TEST(Plot, RendersAndWritesAPng) {
  const Curves c = read_curves(kLog);
  const client::Image img = client::render_curves(c, 800);
  EXPECT_EQ(img.width, 800);
  EXPECT_GT(img.height, 0);
  std::size_t coloured = 0;  // not white, not grey: curve pixels
  for (std::size_t i = 0; i + 2 < img.rgb.size(); i += 3)
    coloured += !(img.rgb[i] == img.rgb[i + 1] && img.rgb[i + 1] == img.rgb[i + 2]);
  EXPECT_GT(coloured, 100u);
  const auto dir = std::filesystem::temp_directory_path() / ("autorig_plot_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "metrics.jsonl") << kLog;
  EXPECT_EQ(client::run_plot({(dir / "metrics.jsonl").string(), "-o", (dir / "curves.png").string()}), 0);
  std::ifstream png(dir / "curves.png", std::ios::binary);
  char magic[8] = {};
  png.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  EXPECT_EQ(client::run_plot({(dir / "missing.jsonl").string(), "-o", (dir / "x.png").string()}), 1);
  EXPECT_THROW(client::run_plot({"-o"}), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace autorig::train
