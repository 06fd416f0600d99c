// TrainConfig ⇄ JSON.  One field table per section drives parsing and serialization, so a
// field cannot be half-serialized; unknown keys and bad values name the full key path.
#include "core/train/train_config.h"

#include "core/io/bounded_json.h"
#include "core/models/model.h"
#include "core/nn/losses.h"
#include "core/predict/test_time.h"
#include "core/train/trainer.h"

#include <absl/status/status.h>
#include <absl/strings/str_cat.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <set>
#include <stdexcept>
#include <string>

namespace autorig::train {
namespace {

using nlohmann::json;

struct ConfigError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

template <class Visitor>
void visit(DataConfig& c, Visitor&& v) {
  v("paths", c.paths);
  v("validation_fraction", c.validation_fraction);
  v("split_seed", c.split_seed);
  v("max_files", c.max_files);
  v("synthetic_train", c.synthetic_train);
  v("synthetic_validation", c.synthetic_validation);
  v("synthetic_ratio", c.synthetic_ratio);
  v("synthetic_seed", c.synthetic_seed);
  v("synthetic_cells_per_height", c.synthetic_cells_per_height);
  v("synthetic_pose_probability", c.synthetic_pose_probability);
  v("synthetic_min_vertices", c.synthetic_min_vertices);
  v("synthetic_max_vertices", c.synthetic_max_vertices);
  v("points", c.points);
  v("vertex_samples", c.vertex_samples);
  v("area_squared", c.area_squared);
}

template <class Visitor>
void visit(AugmentConfig& c, Visitor&& v) {
  v("repose_probability", c.repose_probability);
  v("repose_angle_deg", c.repose_angle_deg);
  v("repose_root", c.repose_root);
  v("rotate_probability", c.rotate_probability);
  v("rotate_max_deg", c.rotate_max_deg);
  v("scale_probability", c.scale_probability);
  v("scale_min", c.scale_min);
  v("scale_max", c.scale_max);
  v("mirror_probability", c.mirror_probability);
  v("proportion_probability", c.proportion_probability);
  v("head_scale_max", c.head_scale_max);
  v("limb_scale_min", c.limb_scale_min);
  v("limb_scale_max", c.limb_scale_max);
}

template <class Visitor>
void visit(LossConfig& c, Visitor&& v) {
  v("joint_mse", c.joint_mse);
  v("chamfer", c.chamfer);
  v("symmetry", c.symmetry);
  v("symmetry_mode", c.symmetry_mode);
  v("skin_l1", c.skin_l1);
  v("skin_symmetry", c.skin_symmetry);
  v("mirror_tolerance", c.mirror_tolerance);
  v("vertex", c.vertex);
  v("vertex_poses", c.vertex_poses);
  v("vertex_angle_deg", c.vertex_angle_deg);
}

template <class Visitor>
void visit(EndToEndConfig& c, Visitor&& v) {
  v("joint_start", c.joint_start);
  v("joint_end", c.joint_end);
  v("skin_start", c.skin_start);
  v("skin_end", c.skin_end);
  v("vertex_start", c.vertex_start);
  v("vertex_end", c.vertex_end);
  v("ramp_epochs", c.ramp_epochs);
  v("gt_joints_epochs", c.gt_joints_epochs);
}

template <class Visitor>
void visit(OptimConfig& c, Visitor&& v) {
  v("variant", c.variant);
  v("lr", c.lr);
  v("lr_end", c.lr_end);
  v("warmup_epochs", c.warmup_epochs);
  v("beta1", c.beta1);
  v("beta2", c.beta2);
  v("eps", c.eps);
  v("weight_decay", c.weight_decay);
  v("no_decay_bias_bn", c.no_decay_bias_bn);
  v("clip_norm", c.clip_norm);
}

template <class Visitor>
void visit(ValidationConfig& c, Visitor&& v) {
  v("every_epochs", c.every_epochs);
  v("batch_size", c.batch_size);
  v("max_vertices", c.max_vertices);
  v("vertex_loss_poses", c.vertex_loss_poses);
  v("vertex_loss_angle_deg", c.vertex_loss_angle_deg);
  v("vertex_loss_seed", c.vertex_loss_seed);
  v("sample_seed", c.sample_seed);
  v("repose_angle_deg", c.repose_angle_deg);
  v("clouds", c.clouds);
  v("skin_max_influences", c.skin_max_influences);
  v("skin_min_weight", c.skin_min_weight);
  v("best_metric", c.best_metric);
}

template <class Visitor>
void visit_top(TrainConfig& c, Visitor&& v) {
  v("skeleton_checkpoint", c.skeleton_checkpoint);
  v("init_checkpoint", c.init_checkpoint);
  v("seed", c.seed);
  v("epochs", c.epochs);
  v("batch_size", c.batch_size);
  v("steps_per_epoch", c.steps_per_epoch);
  v("drop_last", c.drop_last);
  v("checkpoint_every_steps", c.checkpoint_every_steps);
  v("log_every_steps", c.log_every_steps);
  v("tensorboard", c.tensorboard);
}

constexpr const char* kModeNames[] = {"skeleton", "skin", "end_to_end"};
constexpr const char* kBatchNormNames[] = {"batch", "sync", "frozen"};

// Reads the known keys of one JSON object into a section; unknown keys throw.
template <class Section, class VisitFn>
void read_section(const json& j, const std::string& prefix, Section& section, VisitFn visit_fn) {
  if (!j.is_object()) throw ConfigError(prefix + ": expected a JSON object");
  std::set<std::string> known;
  visit_fn(section, [&](const char* key, auto& value) {
    known.insert(key);
    const auto it = j.find(key);
    if (it == j.end()) return;
    bool fits = false;
    try {
      fits = io::get_exact(*it, value);  // not get_to: it casts 1e300 into an int (undefined)
    } catch (const json::exception&) {
    }
    if (!fits) throw ConfigError(prefix + key + ": bad value " + it->dump());
  });
  for (const auto& item : j.items())
    if (!known.contains(item.key())) throw ConfigError(prefix + item.key() + ": unknown key");
}

template <class Section, class VisitFn>
json write_section(const Section& section, VisitFn visit_fn) {
  json j = json::object();
  visit_fn(const_cast<Section&>(section), [&](const char* key, const auto& value) { j[key] = value; });
  return j;
}

void require(bool ok, const std::string& key, const std::string& what) {
  if (!ok) throw ConfigError(key + ": " + what);
}
bool finite(double x) { return std::isfinite(x); }
void probability(double p, const std::string& key) {
  require(finite(p) && p >= 0 && p <= 1, key, "must be in [0, 1]");
}
void non_negative(double x, const std::string& key) {
  require(finite(x) && x >= 0, key, "must be finite and >= 0");
}

void validate_config(const TrainConfig& c) {
  const auto& d = c.data;
  require(d.validation_fraction >= 0 && d.validation_fraction < 1, "data.validation_fraction",
          "must be in [0, 1)");
  require(d.max_files >= 0, "data.max_files", "must be >= 0");
  require(d.synthetic_train >= 0, "data.synthetic_train", "must be >= 0");
  require(d.synthetic_validation >= 0, "data.synthetic_validation", "must be >= 0");
  require(d.synthetic_ratio >= 0 && d.synthetic_ratio < 1, "data.synthetic_ratio", "must be in [0, 1)");
  require(d.synthetic_ratio == 0 || d.synthetic_train > 0, "data.synthetic_ratio",
          "needs data.synthetic_train > 0");
  non_negative(d.synthetic_cells_per_height, "data.synthetic_cells_per_height");
  probability(d.synthetic_pose_probability, "data.synthetic_pose_probability");
  require(d.synthetic_min_vertices >= 0 && d.synthetic_max_vertices >= 0, "data.synthetic_min_vertices",
          "must be >= 0");
  require(d.points >= 2, "data.points", "must be >= 2");
  require(d.vertex_samples >= 0 && d.vertex_samples <= d.points, "data.vertex_samples",
          "must be in [0, data.points]");
  require(!d.paths.empty() || d.synthetic_train > 0, "data.paths",
          "no data: give paths or data.synthetic_train > 0");

  const auto& a = c.augment;
  probability(a.repose_probability, "augment.repose_probability");
  non_negative(a.repose_angle_deg, "augment.repose_angle_deg");
  probability(a.rotate_probability, "augment.rotate_probability");
  non_negative(a.rotate_max_deg, "augment.rotate_max_deg");
  probability(a.scale_probability, "augment.scale_probability");
  require(finite(a.scale_min) && a.scale_min > 0 && finite(a.scale_max) && a.scale_max >= a.scale_min,
          "augment.scale_min", "needs 0 < scale_min <= scale_max");
  probability(a.mirror_probability, "augment.mirror_probability");
  probability(a.proportion_probability, "augment.proportion_probability");
  require(finite(a.head_scale_max) && a.head_scale_max >= 0.9, "augment.head_scale_max", "must be >= 0.9");
  require(finite(a.limb_scale_min) && a.limb_scale_min > 0 && finite(a.limb_scale_max) &&
              a.limb_scale_max >= a.limb_scale_min,
          "augment.limb_scale_min", "needs 0 < limb_scale_min <= limb_scale_max");

  const auto& l = c.loss;
  non_negative(l.joint_mse, "loss.joint_mse");
  non_negative(l.chamfer, "loss.chamfer");
  non_negative(l.symmetry, "loss.symmetry");
  try {
    const auto mode = nn::parse_symmetry_mode(l.symmetry_mode);
    require(mode != nn::SymmetryMode::kNone || l.symmetry == 0, "loss.symmetry_mode",
            "\"none\" with loss.symmetry > 0");
  } catch (const std::invalid_argument&) {
    throw ConfigError("loss.symmetry_mode: must be position, structure or none");
  }
  non_negative(l.skin_l1, "loss.skin_l1");
  non_negative(l.skin_symmetry, "loss.skin_symmetry");
  non_negative(l.mirror_tolerance, "loss.mirror_tolerance");
  non_negative(l.vertex, "loss.vertex");
  require(l.vertex_poses >= 1, "loss.vertex_poses", "must be >= 1");
  non_negative(l.vertex_angle_deg, "loss.vertex_angle_deg");

  const auto& e = c.end_to_end;
  for (double w : {e.joint_start, e.joint_end, e.skin_start, e.skin_end, e.vertex_start, e.vertex_end})
    non_negative(w, "end_to_end weights");
  require(e.ramp_epochs >= 0, "end_to_end.ramp_epochs", "must be >= 0");
  require(e.gt_joints_epochs >= 0, "end_to_end.gt_joints_epochs", "must be >= 0");

  const auto& o = c.optim;
  require(o.variant == "adam" || o.variant == "adamw", "optim.variant", "must be adam or adamw");
  non_negative(o.lr, "optim.lr");
  non_negative(o.lr_end, "optim.lr_end");
  require(o.warmup_epochs >= 0 && o.warmup_epochs <= c.epochs, "optim.warmup_epochs",
          "must be in [0, epochs]");
  require(o.beta1 >= 0 && o.beta1 < 1, "optim.beta1", "must be in [0, 1)");
  require(o.beta2 >= 0 && o.beta2 < 1, "optim.beta2", "must be in [0, 1)");
  non_negative(o.eps, "optim.eps");
  non_negative(o.weight_decay, "optim.weight_decay");
  non_negative(o.clip_norm, "optim.clip_norm");

  const auto& v = c.validation;
  require(v.every_epochs >= 1, "validation.every_epochs", "must be >= 1");
  require(v.batch_size >= 1, "validation.batch_size", "must be >= 1");
  require(v.max_vertices >= 0, "validation.max_vertices", "must be >= 0");
  require(v.vertex_loss_poses >= 1, "validation.vertex_loss_poses", "must be >= 1");
  non_negative(v.vertex_loss_angle_deg, "validation.vertex_loss_angle_deg");
  non_negative(v.repose_angle_deg, "validation.repose_angle_deg");
  require(v.clouds >= 1 && v.clouds <= predict::kMaxClouds, "validation.clouds",
          "must be in [1, " + std::to_string(predict::kMaxClouds) + "]");
  require(v.skin_max_influences >= 0, "validation.skin_max_influences", "must be >= 0");
  require(std::isfinite(v.skin_min_weight) && v.skin_min_weight >= 0 && v.skin_min_weight < 1,
          "validation.skin_min_weight", "must be in [0, 1)");

  require(c.epochs >= 1, "epochs", "must be >= 1");
  require(c.batch_size >= 1, "batch_size", "must be >= 1");
  require(c.steps_per_epoch >= 0, "steps_per_epoch", "must be >= 0");
  require(c.checkpoint_every_steps >= 0, "checkpoint_every_steps", "must be >= 0");
  require(c.log_every_steps >= 1, "log_every_steps", "must be >= 1");
}

models::ModelConfig read_model(const json& j, const std::string& key) {
  models::ModelConfig m;
  try {
    from_json(j, m);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(key + ": " + e.what());
  }
  try {
    (void)models::model_kind(m.model);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(key + ".model: " + e.what());
  }
  require(m.num_joints == 22, key + ".num_joints", "the trainer uses the 22-joint skeleton");
  return m;
}

template <std::size_t N>
int parse_enum(const json& j, const char* key, const char* const (&names)[N]) {
  if (!j.is_string()) throw ConfigError(std::string(key) + ": expected a string");
  const auto s = j.get<std::string>();
  for (std::size_t i = 0; i < N; ++i)
    if (s == names[i]) return static_cast<int>(i);
  std::string list;
  for (const char* n : names) list += std::string(list.empty() ? "" : ", ") + n;
  throw ConfigError(std::string(key) + ": \"" + s + "\" is not one of " + list);
}

}  // namespace

absl::Status check_no_local_paths(const json& config, std::string_view what) {
  if (!config.is_object()) return absl::OkStatus();
  for (const char* key : {"skeleton_checkpoint", "init_checkpoint"})
    if (const auto it = config.find(key); it != config.end() && !(it->is_string() && it->get<std::string>().empty()))
      return absl::InvalidArgumentError(absl::StrCat(std::string(what), ": ", key,
                                                     " names a file on the worker; a job's data and models come "
                                                     "from its dataset_id and the model catalog"));
  return absl::OkStatus();  // data.paths is always replaced by the job's dataset (worker/train_job.cpp)
}

absl::StatusOr<TrainConfig> parse_train_config(const json& j) {
  TrainConfig c;
  try {
    if (!j.is_object()) throw ConfigError("train config: expected a JSON object");
    static const std::set<std::string> sections = {"mode",      "model",    "skin_model", "data",
                                                   "augment",   "loss",     "end_to_end", "optim",
                                                   "validation", "batchnorm"};
    json top = json::object();
    for (const auto& item : j.items())
      if (!sections.contains(item.key())) top[item.key()] = item.value();
    read_section(top, "", c, [](TrainConfig& s, auto&& v) { visit_top(s, v); });
    if (j.contains("mode")) c.mode = static_cast<TrainMode>(parse_enum(j["mode"], "mode", kModeNames));
    if (j.contains("batchnorm"))
      c.batchnorm = static_cast<BatchNormMode>(parse_enum(j["batchnorm"], "batchnorm", kBatchNormNames));
    auto section = [&](const char* key, auto& s) {
      if (j.contains(key)) read_section(j[key], std::string(key) + ".", s, [](auto& x, auto&& v) { visit(x, v); });
    };
    section("data", c.data);
    section("augment", c.augment);
    section("loss", c.loss);
    section("end_to_end", c.end_to_end);
    section("optim", c.optim);
    section("validation", c.validation);
    if (j.contains("model")) c.model = read_model(j["model"], "model");
    if (j.contains("skin_model")) c.skin_model = read_model(j["skin_model"], "skin_model");
    else c.skin_model.model = "ptcnn-skin";

    const auto kind = models::model_kind(c.model.model);
    const bool want_skin = c.mode == TrainMode::kSkin;
    require((kind == models::ModelKind::kSkin) == want_skin, "model.model",
            "\"" + c.model.model + "\" does not fit mode \"" + kModeNames[static_cast<int>(c.mode)] + "\"");
    if (c.mode == TrainMode::kEndToEnd)
      require(models::model_kind(c.skin_model.model) == models::ModelKind::kSkin, "skin_model.model",
              "must be a skin network");
    validate_config(c);
  } catch (const ConfigError& e) {
    return absl::InvalidArgumentError(std::string("train config: ") + e.what());
  } catch (const std::invalid_argument& e) {
    return absl::InvalidArgumentError(std::string("train config: ") + e.what());
  }
  return c;
}

json to_json(const TrainConfig& c) {
  json j = write_section(c, [](TrainConfig& s, auto&& v) { visit_top(s, v); });
  j["mode"] = kModeNames[static_cast<int>(c.mode)];
  j["batchnorm"] = kBatchNormNames[static_cast<int>(c.batchnorm)];
  auto put = [&](const char* key, const auto& s) {
    j[key] = write_section(s, [](auto& x, auto&& v) { visit(x, v); });
  };
  put("data", c.data);
  put("augment", c.augment);
  put("loss", c.loss);
  put("end_to_end", c.end_to_end);
  put("optim", c.optim);
  put("validation", c.validation);
  j["model"] = c.model;
  j["skin_model"] = c.skin_model;
  return j;
}

std::string_view mode_name(TrainMode mode) { return kModeNames[static_cast<int>(mode)]; }
std::string_view batchnorm_mode_name(BatchNormMode mode) {
  return kBatchNormNames[static_cast<int>(mode)];
}

}  // namespace autorig::train
