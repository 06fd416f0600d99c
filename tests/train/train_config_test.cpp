// TrainConfig ⇄ JSON: defaults, round trip, and errors that name the key.
#include "core/train/trainer.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace autorig::train {
namespace {

using nlohmann::json;

TEST(TrainConfig, DefaultsNeedData) {
  auto r = parse_train_config(json::object());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("data.paths"), std::string::npos) << r.status();
}

TEST(TrainConfig, RoundTrip) {
  TrainConfig c = testing::tiny_config(TrainMode::kEndToEnd);
  c.batchnorm = BatchNormMode::kSync;
  c.loss.symmetry = 0.01;
  c.loss.symmetry_mode = "structure";
  c.data.paths = {"a", "b.txt"};
  const json j = to_json(c);
  auto back = parse_train_config(j);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(to_json(*back), j);
  EXPECT_EQ(back->mode, TrainMode::kEndToEnd);
  EXPECT_EQ(back->batchnorm, BatchNormMode::kSync);
  EXPECT_EQ(back->model.fuse, 32);
}

TEST(TrainConfig, ErrorsNameTheKey) {
  const json base = to_json(testing::tiny_config());
  auto expect_error = [&](json j, const std::string& key) {
    auto r = parse_train_config(j);
    ASSERT_FALSE(r.ok()) << key;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(key), std::string::npos) << r.status();
  };
  json j = base;
  j["data"]["validation_fraction"] = 1.5;
  expect_error(j, "data.validation_fraction");
  j = base;
  j["data"]["bogus"] = 1;
  expect_error(j, "data.bogus");
  j = base;
  j["bogus_top"] = 1;
  expect_error(j, "bogus_top");
  j = base;
  j["augment"]["mirror_probability"] = -0.1;
  expect_error(j, "augment.mirror_probability");
  j = base;
  j["mode"] = "dance";
  expect_error(j, "mode");
  j = base;
  j["mode"] = "skin";  // the model is a skeleton network
  expect_error(j, "model.model");
  j = base;
  j["model"]["fuse"] = -3;
  expect_error(j, "model");
  j = base;
  j["loss"]["symmetry_mode"] = "sideways";
  expect_error(j, "loss.symmetry_mode");
  j = base;
  j["optim"]["variant"] = "sgd";
  expect_error(j, "optim.variant");
  j = base;
  j["batch_size"] = "sixteen";
  expect_error(j, "batch_size");
  j = base;
  j["batchnorm"] = "magic";
  expect_error(j, "batchnorm");
}

// A number goes into a field only if it fits the field's type.  nlohmann's get_to cast it:
// 1.6e116 into model.feat (an int) was undefined behaviour (UBSan, fuzz_train_config),
// 4294967297 epochs became 1, a seed of -1 became 2^64 - 1, 2.5 epochs became 2.
TEST(TrainConfig, NumbersMustFitTheirFields) {
  const json base = to_json(testing::tiny_config());
  auto expect_error = [&](const json& j, const std::string& key) {
    auto r = parse_train_config(j);
    ASSERT_FALSE(r.ok()) << key << " in " << j.dump();
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(key), std::string::npos) << r.status();
  };
  for (const json& bad : {json(1.6777e116), json(1e300), json(4294967297ull), json(-4294967295ll), json(2.5), json(true)}) {
    json j = base;
    j["model"]["feat"] = bad;
    expect_error(j, "feat");
    j = base;
    j["epochs"] = bad;
    expect_error(j, "epochs");
    j = base;
    j["validation"]["batch_size"] = bad;
    expect_error(j, "validation.batch_size");
  }
  for (const json& bad : {json(-1), json(1e30), json(-0.5)}) {
    json j = base;
    j["seed"] = bad;
    expect_error(j, "seed");
    j = base;
    j["model"]["seed"] = bad;
    expect_error(j, "seed");
  }
  json j = base;
  j["optim"]["lr"] = true;
  expect_error(j, "optim.lr");
  j = base;
  j["drop_last"] = 1;
  expect_error(j, "drop_last");

  // What fits is read as before: integers, integral floats, integers into doubles.
  j = base;
  j["epochs"] = 3.0;
  j["seed"] = 18446744073709551615ull;
  j["model"]["feat"] = 64;
  j["optim"]["lr"] = 1;
  j["data"]["split_seed"] = 1e3;
  auto r = parse_train_config(j);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->epochs, 3);
  EXPECT_EQ(r->seed, 18446744073709551615ull);
  EXPECT_EQ(r->model.feat, 64);
  EXPECT_EQ(r->optim.lr, 1.0);
  EXPECT_EQ(r->data.split_seed, 1000u);
  auto back = parse_train_config(to_json(*r));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(to_json(*back), to_json(*r));
}

}  // namespace
}  // namespace autorig::train

namespace autorig::train {
namespace {

// Every experiment config of the report parses (experiments/*.json).
TEST(TrainConfig, ExperimentConfigsParse) {
  const std::filesystem::path dir = std::filesystem::path(AUTORIG_FIXTURE_DIR) / ".." / ".." / "experiments";
  int n = 0;
  for (const auto& f : std::filesystem::directory_iterator(dir)) {
    if (f.path().extension() != ".json") continue;
    std::ifstream in(f.path());
    auto r = parse_train_config(nlohmann::json::parse(in));
    EXPECT_TRUE(r.ok()) << f.path() << ": " << r.status();
    ++n;
  }
  EXPECT_GE(n, 10);
}

}  // namespace
}  // namespace autorig::train
