#include "client/demo_command.h"

#include "client/flag_value.h"
#include "core/io/npy.h"
#include "core/models/model.h"
#include "core/nn/rng.h"
#include "core/nn/thread_pool.h"
#include "core/rig/skeleton.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <algorithm>
#include <filesystem>
#include <thread>
#include <stdexcept>

namespace autorig::client {
namespace {

using Clock = std::chrono::steady_clock;
using nn::Index;
using Cloud = nn::Mat<float>;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// A T-posed stick figure in the normalized cube: points scattered around the bones of a
// fixed rest skeleton (parents from core/rig/skeleton.h).  Enough to exercise every stage.
Cloud stick_figure(Index points, std::uint64_t seed) {
  static const float rest[22][3] = {
      {0, 0, 0},        {0, .12f, 0},     {0, .24f, 0},     {0, .36f, 0},     {0, .48f, 0},
      {0, .58f, 0},     {.06f, .42f, 0},  {.16f, .42f, 0},  {.40f, .42f, 0},  {.62f, .42f, 0},
      {-.06f, .42f, 0}, {-.16f, .42f, 0}, {-.40f, .42f, 0}, {-.62f, .42f, 0}, {.10f, -.04f, 0},
      {.10f, -.48f, 0}, {.10f, -.90f, 0}, {.10f, -.96f, .12f}, {-.10f, -.04f, 0},
      {-.10f, -.48f, 0}, {-.10f, -.90f, 0}, {-.10f, -.96f, .12f}};
  nn::Rng rng(seed);
  Cloud cloud(3, points);
  for (Index i = 0; i < points; ++i) {
    const int j = 1 + static_cast<int>(rng.below(rig::kNumJoints - 1));
    const int p = rig::kParents[static_cast<std::size_t>(j)];
    const float t = static_cast<float>(rng.uniform());
    for (int c = 0; c < 3; ++c) {
      const float jitter = static_cast<float>(rng.uniform(-0.04, 0.04));
      cloud(c, i) = rest[p][c] + t * (rest[j][c] - rest[p][c]) + jitter;
    }
  }
  return cloud;
}

}  // namespace

int run_demo(const std::vector<std::string>& args) {
  std::string out_dir = "out/demo";
  std::string skeleton_name = "ptcnn-skeleton", skin_name = "ptcnn-skin";
  for (std::size_t i = 0; i < args.size(); ++i) {
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (args[i] == "--out") out_dir = value();
    else if (args[i] == "--skeleton-model") skeleton_name = value();
    else if (args[i] == "--skin-model") skin_name = value();
    else throw std::invalid_argument("demo: unknown option " + args[i]);
  }
  constexpr Index kPoints = 1024;
  const Cloud cloud = stick_figure(kPoints, 1);

  models::ModelConfig skeleton_config, skin_config;
  skeleton_config.model = skeleton_name;
  skin_config.model = skin_name;
  auto t0 = Clock::now();
  auto skeleton = models::make_skeleton_model<float>(skeleton_config);
  auto skin = models::make_skin_model<float>(skin_config);
  nn::ThreadPool pool(static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  skeleton->params().set_pool(&pool);
  skin->params().set_pool(&pool);
  spdlog::info("event=models_built skeleton={} params={} skin={} params={} ms={:.1f}", skeleton_name,
               skeleton->params().size(), skin_name, skin->params().size(), ms_since(t0));

  t0 = Clock::now();
  const nn::Mat<float> joints = skeleton->forward(cloud, 1, nn::Mode::kInfer);  // 3 × 22
  const double skeleton_ms = ms_since(t0);
  t0 = Clock::now();
  const nn::Mat<float>& weights = skin->forward(cloud, joints, 1, nn::Mode::kInfer);  // 22 × N
  const double skin_ms = ms_since(t0);
  spdlog::info("event=predicted points={} skeleton_ms={:.1f} skin_ms={:.1f}", kPoints, skeleton_ms,
               skin_ms);

  std::filesystem::create_directories(out_dir);
  // Both layouts are already the competition's C-order arrays: (22, 3) and (N, 22).
  for (const auto& [name, status] :
       {std::pair{"predict_skeleton.npy",
                  io::save_npy(out_dir + "/predict_skeleton.npy", joints.data(), {rig::kNumJoints, 3})},
        std::pair{"predict_skin.npy",
                  io::save_npy(out_dir + "/predict_skin.npy", weights.data(), {kPoints, rig::kNumJoints})},
        std::pair{"transformed_vertices.npy",
                  io::save_npy(out_dir + "/transformed_vertices.npy", cloud.data(), {kPoints, 3})}}) {
    if (!status.ok()) {
      spdlog::error("event=write_failed file={} error={}", name, status.ToString());
      return 1;
    }
  }
  std::printf("untrained %s + %s on a %ld-point stick figure: skeleton %.1f ms, skin %.1f ms\n",
              skeleton_name.c_str(), skin_name.c_str(), static_cast<long>(kPoints), skeleton_ms,
              skin_ms);
  std::printf("wrote %s/{predict_skeleton,predict_skin,transformed_vertices}.npy\n", out_dir.c_str());
  return 0;
}

}  // namespace autorig::client
