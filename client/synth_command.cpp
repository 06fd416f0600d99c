#include "client/synth_command.h"

#include "client/flag_value.h"
#include "core/mesh/glb_export.h"
#include "core/synth/competition.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace autorig::client {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double parse_double(const std::string& flag, const std::string& v, double lo, double hi) {
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || !(x >= lo && x <= hi)) {
    char range[64];
    std::snprintf(range, sizeof range, "[%g, %g]", lo, hi);
    throw std::invalid_argument(flag + " wants a number in " + range + ", got \"" + v + "\"");
  }
  return x;
}

const char* clothing_summary(const synth::Clothing& c, std::string* s) {
  *s = "";
  if (c.skirt) *s += "skirt ";
  if (c.coat) *s += "coat ";
  if (c.long_hair) *s += "long_hair ";
  switch (c.head_piece) {
    case synth::HeadPiece::kHelmet: *s += "helmet "; break;
    case synth::HeadPiece::kHat: *s += "hat "; break;
    case synth::HeadPiece::kBigHair: *s += "big_hair "; break;
    case synth::HeadPiece::kNone: break;
  }
  if (!s->empty()) s->pop_back();
  return s->c_str();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

bool parse_synth_option(const std::vector<std::string>& args, std::size_t* i, synth::SynthOptions* o) {
  const std::string& flag = args[*i];
  const auto value = [&]() -> const std::string& { return flag_value(args, *i); };
  if (flag == "--rest") {
    const std::string& v = value();
    if (v == "random") o->rest_pose = synth::RestPose::kRandom;
    else if (v == "t" || v == "T") o->rest_pose = synth::RestPose::kT;
    else if (v == "a" || v == "A") o->rest_pose = synth::RestPose::kA;
    else throw std::invalid_argument("--rest wants random, t or a, got \"" + v + "\"");
  } else if (flag == "--pose-probability") {
    o->pose_probability = parse_double(flag, value(), 0.0, 1.0);
  } else if (flag == "--pose-angle") {
    o->pose_angle_deg = parse_double(flag, value(), 0.0, 90.0);
  } else if (flag == "--cells") {
    o->cells_per_height = parse_double(flag, value(), 20.0, 400.0);
  } else if (flag == "--no-clothing") {
    o->clothing = false;
  } else {
    return false;
  }
  return true;
}

int run_synth(const std::vector<std::string>& args) {
  synth::SynthOptions options;
  std::string out_dir, format = "npz";
  long long count = -1;
  std::uint64_t first_seed = 1;
  bool deflate = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (parse_synth_option(args, &i, &options)) continue;
    if (args[i] == "--count") count = static_cast<long long>(parse_uint_option("--count", value(), 10'000'000));
    else if (args[i] == "--out") out_dir = value();
    else if (args[i] == "--seed") first_seed = parse_uint_option("--seed", value(), ~std::uint64_t{0} / 2);
    else if (args[i] == "--format") format = value();
    else if (args[i] == "--deflate") deflate = true;
    else throw std::invalid_argument("unknown option " + args[i]);
  }
  if (count < 1) throw std::invalid_argument("--count N (at least 1) is required");
  if (out_dir.empty()) throw std::invalid_argument("--out DIR is required");
  if (format != "npz" && format != "glb" && format != "both")
    throw std::invalid_argument("--format wants npz, glb or both, got \"" + format + "\"");
  std::filesystem::create_directories(out_dir);

  synth::HumanoidGenerator generator(options);
  std::vector<double> gen_ms, total_ms;
  nlohmann::json manifest = nlohmann::json::array();
  long long min_v = -1, max_v = 0;
  const auto start = Clock::now();
  for (long long n = 0; n < count; ++n) {
    const std::uint64_t seed = first_seed + static_cast<std::uint64_t>(n);
    const auto t0 = Clock::now();
    const synth::SyntheticCharacter c = generator.generate(seed);
    const double g = ms_since(t0);
    const std::string stem = out_dir + "/" + std::to_string(seed);
    if (format != "glb") {
      const auto st = io::save_competition_npz(stem + ".npz", synth::competition_character(c),
                                               deflate ? io::NpzCompression::kDeflated : io::NpzCompression::kStored);
      if (!st.ok()) {
        std::fprintf(stderr, "rigctl synth: %s\n", std::string(st.message()).c_str());
        return 1;
      }
    }
    if (format != "npz") {
      const auto st = mesh::write_glb(stem + ".glb", c.asset, c.rig);
      if (!st.ok()) {
        std::fprintf(stderr, "rigctl synth: %s\n", std::string(st.status().message()).c_str());
        return 1;
      }
    }
    gen_ms.push_back(g);
    total_ms.push_back(ms_since(t0));
    const long long V = c.asset.vertex_count();
    min_v = min_v < 0 ? V : std::min(min_v, V);
    max_v = std::max(max_v, V);
    std::string clothes;
    manifest.push_back({{"seed", seed},
                        {"vertices", V},
                        {"faces", c.asset.face_count()},
                        {"posed", c.posed},
                        {"stylized", c.proportions.stylized},
                        {"height_m", c.proportions.height},
                        {"clothing", clothing_summary(c.proportions.clothing, &clothes)},
                        {"generate_ms", g}});
  }
  const double wall = ms_since(start);
  {
    std::ofstream f(out_dir + "/manifest.json");
    f << manifest.dump(1) << "\n";
    if (!f) {
      std::fprintf(stderr, "rigctl synth: cannot write %s/manifest.json\n", out_dir.c_str());
      return 1;
    }
  }
  const double med = median(gen_ms), med_total = median(total_ms);
  std::printf("wrote %lld characters (%s) to %s: %lld–%lld vertices\n", count, format.c_str(),
              out_dir.c_str(), min_v, max_v);
  std::printf("generation: median %.1f ms per character = %.2f characters/s (n=%lld)\n", med,
              med > 0 ? 1000.0 / med : 0.0, count);
  std::printf("with writing: median %.1f ms per character; wall %.1f s = %.2f characters/s\n", med_total,
              wall / 1000.0, wall > 0 ? 1000.0 * count / wall : 0.0);
  return 0;
}

}  // namespace autorig::client
