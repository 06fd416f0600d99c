#include "client/evaluate_command.h"

#include "client/evaluate_files.h"
#include "client/flag_value.h"
#include "client/template_rig.h"

#include "core/io/bounded_json.h"
#include "core/models/model.h"
#include "core/nn/checkpoint.h"
#include "core/nn/thread_pool.h"
#include "core/predict/section_centring.h"
#include "core/predict/test_time.h"
#include "core/rig/skeleton.h"
#include "core/train/dataset.h"
#include "core/train/trainer.h"
#include "core/train/validation.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <thread>

namespace autorig::client {
namespace {

using nn::Index;
using nn::Mat;

// The mean of the real training characters (of all, when there are only synthetic ones).
rig::JointMatrix mean_training_skeleton(const train::Dataset& data) {
  rig::JointMatrix mean = rig::JointMatrix::Zero();
  const bool any_real = data.real_train > 0;
  int count = 0;
  for (const auto& c : data.train)
    if (!c.synthetic || !any_real) mean += c.joints, ++count;
  if (count == 0) throw std::runtime_error("evaluate: no training character for the template");
  return mean / static_cast<float>(count);
}

train::TrainConfig read_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("evaluate: cannot read " + path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto j = io::parse_bounded_json(text, path);
  if (!j.ok()) throw std::invalid_argument("evaluate: " + std::string(j.status().message()));
  auto config = train::parse_train_config(*j);
  if (!config.ok()) throw std::invalid_argument("evaluate: " + std::string(config.status().message()));
  return *std::move(config);
}

template <class M>
std::unique_ptr<M> load(const std::string& path) {
  auto data = nn::load_checkpoint(path);
  if (!data.ok()) throw std::runtime_error(std::string(data.status().message()));
  models::ModelConfig config;
  from_json(data->model_config, config);
  std::unique_ptr<M> model;
  if constexpr (std::is_same_v<M, models::SkeletonModel<float>>)
    model = models::make_skeleton_model<float>(config);
  else
    model = models::make_skin_model<float>(config);
  if (auto st = nn::restore_into(*data, model->params()); !st.ok())
    throw std::runtime_error(path + ": " + std::string(st.message()));
  return model;
}

}  // namespace

nlohmann::json evaluate(const EvaluateOptions& o) {
  if (o.config_path.empty() || (o.skeleton_path.empty() && !o.use_template))
    throw std::invalid_argument("evaluate: needs --config and --skeleton (or --template)");
  const std::string& config_path = o.config_path;
  const double repose = o.repose_deg;
  const bool use_template = o.use_template;
  train::TrainConfig config = read_config(config_path);
  config.validation.repose_angle_deg = repose;
  config.validation.skin_max_influences = o.max_influences;
  config.validation.skin_min_weight = o.min_weight;
  if (o.clouds < 1 || o.clouds > predict::kMaxClouds)
    throw std::invalid_argument("evaluate: --clouds wants 1.." + std::to_string(predict::kMaxClouds));
  config.validation.clouds = o.clouds;
  config.validation.section_centring.joints = o.centre_joints;
  config.validation.per_joint_errors = o.per_joint;

  nn::ThreadPool pool(std::max(1, o.threads));
  auto data = train::load_dataset(config.data, &pool);
  if (!data.ok()) throw std::runtime_error("evaluate: " + std::string(data.status().message()));
  const auto samples = train::make_validation_samples(data->validation, config);

  std::unique_ptr<models::SkeletonModel<float>> skeleton;
  std::unique_ptr<models::SkinModel<float>> skin;
  if (use_template) {
    skeleton = std::make_unique<TemplateSkeleton>(mean_training_skeleton(*data));
    skin = std::make_unique<NearestBoneSkin>();
  } else {
    skeleton = load<models::SkeletonModel<float>>(o.skeleton_path);
    if (!o.skin_path.empty()) skin = load<models::SkinModel<float>>(o.skin_path);
  }
  if (skeleton) skeleton->params().set_pool(&pool);
  if (skin) skin->params().set_pool(&pool);
  // The mirror here; validate() puts the clouds around it (config.validation.clouds).
  const predict::TestTimeModels mirrored(skeleton.get(), skin.get(), {.mirror_average = o.mirror_average});
  train::SingleProcessCommunicator comm;
  const auto mode = skin ? train::TrainMode::kEndToEnd : train::TrainMode::kSkeleton;
  const auto metrics =
      train::validate(samples, {mirrored.skeleton(), mirrored.skin(), nullptr}, mode, config.validation, comm);
  std::vector<std::string> names;
  for (const auto& c : data->validation) names.push_back(c.name);
  return {{"config", config_path},
          {"validation_characters", names},
          {"models", use_template ? nlohmann::json("template") : nlohmann::json({o.skeleton_path, o.skin_path})},
          {"repose_deg", repose},
          {"mirror_average", o.mirror_average},
          {"clouds", o.clouds},
          {"centre_joints", o.centre_joints},
          {"max_influences", o.max_influences},
          {"min_weight", o.min_weight},
          {"characters", static_cast<std::int64_t>(samples.size())},
          {"metrics", metrics}};
}

int run_evaluate(const std::vector<std::string>& args) {
  EvaluateOptions o;
  o.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::string> files;  // --character: single files instead of a config's split
  bool json_out = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (args[i] == "--config") o.config_path = value();
    else if (args[i] == "--skeleton") o.skeleton_path = value();
    else if (args[i] == "--skin") o.skin_path = value();
    else if (args[i] == "--repose") o.repose_deg = std::stod(value());
    else if (args[i] == "--threads") o.threads = std::stoi(value());
    else if (args[i] == "--character") files.push_back(value());
    else if (args[i] == "--template") o.use_template = true;
    else if (args[i] == "--mirror-average") o.mirror_average = true;
    else if (args[i] == "--clouds") o.clouds = std::stoi(value());
    else if (args[i] == "--max-influences") o.max_influences = std::stoi(value());
    else if (args[i] == "--min-weight") o.min_weight = std::stod(value());
    else if (args[i] == "--centre-joints") o.centre_joints = predict::parse_section_joints(value());
    else if (args[i] == "--per-joint") o.per_joint = true;
    else if (args[i] == "--json") json_out = true;
    else throw std::invalid_argument("evaluate: unknown option " + args[i]);
  }
  if (!files.empty()) {
    if (o.config_path.empty() != !o.use_template)
      throw std::invalid_argument("evaluate: --character takes --config only with --template (its training mean)");
    EvaluateFilesOptions f{files, o.skeleton_path, o.skin_path, o.repose_deg, 2025, o.threads,
                           o.mirror_average, o.clouds, o.max_influences, o.min_weight, o.centre_joints, std::nullopt};
    if (o.use_template) {
      nn::ThreadPool pool(std::max(1, o.threads));
      auto data = train::load_dataset(read_config(o.config_path).data, &pool);
      if (!data.ok()) throw std::runtime_error("evaluate: " + std::string(data.status().message()));
      f.template_joints = mean_training_skeleton(*data);
    }
    const nlohmann::json out = evaluate_files(f);
    if (json_out) {
      std::printf("%s\n", out.dump(2).c_str());
      return 0;
    }
    for (const auto& c : out["characters"])
      std::printf("%s (%lld vertices%s): j2j %.5f  skin_l1 %.5f  vertex_loss %.5f\n", c["file"].get<std::string>().c_str(),
                  c["vertices"].get<long long>(), c["missing_joints"].empty() ? "" : ", scored without its missing joints",
                  c["j2j"].get<double>(), c["skin_l1"].get<double>(), c["vertex_loss"].get<double>());
    return 0;
  }
  const nlohmann::json out = evaluate(o);
  if (json_out) {
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::printf("%d validation characters, %s, %s\n", out["characters"].get<int>(),
              o.repose_deg > 0 ? ("re-posed " + std::to_string(o.repose_deg) + " deg").c_str() : "at rest",
              o.use_template ? "template floor" : "checkpoints");
  for (const auto& [k, v] : out["metrics"].items()) std::printf("  %-28s %.5f\n", k.c_str(), v.get<double>());
  return 0;
}

}  // namespace autorig::client
