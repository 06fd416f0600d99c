#include "client/render_command.h"

#include "client/flag_value.h"
#include "client/ortho_render.h"
#include "client/synth_command.h"
#include "core/mesh/import.h"
#include "core/rig/map_rig.h"
#include "core/rig/posing.h"
#include "core/synth/humanoid.h"

#include <cstdio>
#include <filesystem>
#include <optional>
#include <stdexcept>

namespace autorig::client {
int run_render(const std::vector<std::string>& args) {
  synth::SynthOptions options;
  std::string file, out;
  std::optional<std::uint64_t> seed;
  bool weights = false;
  int size = 900;
  double repose_deg = 0;
  std::uint64_t pose_seed = 2025;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (parse_synth_option(args, &i, &options)) continue;
    if (args[i] == "--out") out = value();
    else if (args[i] == "--synth") seed = parse_uint_option("--synth", value(), ~std::uint64_t{0} / 2);
    else if (args[i] == "--weights") weights = true;
    else if (args[i] == "--repose") repose_deg = std::stod(value());
    else if (args[i] == "--pose-seed") pose_seed = parse_uint_option("--pose-seed", value(), ~std::uint64_t{0} / 2);
    else if (args[i] == "--size") size = static_cast<int>(parse_uint_option("--size", value(), 8192));
    else if (!args[i].empty() && args[i][0] == '-') throw std::invalid_argument("unknown option " + args[i]);
    else if (file.empty()) file = args[i];
    else throw std::invalid_argument("more than one input file");
  }
  if (out.empty()) throw std::invalid_argument("--out PNG is required");
  if (file.empty() == !seed) throw std::invalid_argument("give either FILE or --synth SEED");
  if (size < 64) throw std::invalid_argument("--size wants 64..8192");
  if (!(repose_deg >= 0 && repose_deg <= 180)) throw std::invalid_argument("--repose wants 0..180 degrees");

  mesh::RiggedAsset asset;
  rig::StandardRig standard;
  std::string title;
  if (seed) {
    synth::SyntheticCharacter c = synth::generate_humanoid(*seed, options);
    asset = std::move(c.asset);
    standard = std::move(c.rig);
    title = "synth " + std::to_string(*seed);
  } else {
    auto imported = mesh::import_asset(file);
    if (!imported.ok()) {
      std::fprintf(stderr, "rigctl render: %s\n", std::string(imported.status().message()).c_str());
      return 1;
    }
    asset = *std::move(imported);
    standard = rig::map_to_standard(asset);
    title = std::filesystem::path(file).filename().string();
  }
  if (repose_deg > 0) {
    // Posed by its own rig (for a predicted GLB: the predicted joints and skin), root upright.
    if (!standard.missing.empty() || standard.skin.cols() != asset.vertex_count()) {
      std::fprintf(stderr, "rigctl render: --repose needs all 22 joints and a skin on every vertex\n");
      return 1;
    }
    nn::Rng rng(pose_seed);
    nn::Mat<float> pose = rig::random_pose_degrees(repose_deg, rng);
    pose.leftCols(3).setIdentity();
    rig::repose(asset, standard, pose);
    title += " posed " + std::to_string(static_cast<int>(repose_deg)) + " deg";
  }
  RenderScene scene;
  scene.vertices = &asset.vertices;
  scene.faces = &asset.faces;
  scene.joints = standard.joints;
  for (const std::string& name : standard.missing)
    for (int j = 0; j < rig::kNumJoints; ++j)
      if (rig::kJointNames[j] == name) scene.joint_found[j] = false;
  if (weights && standard.skin.rows() == rig::kNumJoints && standard.skin.cols() == asset.vertex_count())
    scene.skin = &standard.skin;
  scene.title = title;
  const Image image = render_views(scene, size);
  if (!write_png(out, image)) {
    std::fprintf(stderr, "rigctl render: cannot write %s\n", out.c_str());
    return 1;
  }
  std::printf("wrote %s (%dx%d): %lld vertices, %lld faces, %zu joints missing\n", out.c_str(), image.width,
              image.height, static_cast<long long>(asset.vertex_count()),
              static_cast<long long>(asset.face_count()), standard.missing.size());
  return 0;
}

}  // namespace autorig::client
