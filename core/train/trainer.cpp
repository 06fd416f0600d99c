// The training loop (contract: trainer.h; behaviour: docs/training.md).
//
// Determinism: every random draw is derived from the config's seed and a position, never
// from a running stream — a sample from (seed, epoch, slot in the epoch), the epoch's order
// from (seed, epoch), dropout masks from (seed, global step, rank).  So a run resumed from
// any checkpoint continues exactly, and the samples do not depend on how the global batch
// is sharded.
//
// Data parallelism: rank r of R takes the r-th contiguous part of every global batch, scales
// its loss gradients by (its samples / global batch), and the ranks sum one buffer per step:
// all gradients followed by the loss terms (× samples) — one allreduce.
#include "core/train/trainer.h"

#include "core/models/model.h"
#include "core/nn/batch_stat_reducer.h"
#include "core/nn/checkpoint.h"
#include "core/nn/losses.h"
#include "core/nn/lr_schedule.h"
#include "core/nn/optimizer.h"
#include "core/rig/lbs.h"
#include "core/train/dataset.h"
#include "core/train/sample.h"
#include "core/train/train_log.h"
#include "core/train/validation.h"

#include <absl/status/status.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>

namespace autorig::train {
namespace {

using Mat = nn::Mat<float>;
using nlohmann::json;

class CommBatchStatReducer final : public nn::BatchStatReducer {
 public:
  explicit CommBatchStatReducer(Communicator* comm) : comm_(comm) {}
  void allreduce_sum(std::span<double> v) override { comm_->allreduce_sum(v); }

 private:
  Communicator* comm_;
};

double system_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

struct Trainable {
  std::string role;  // "skeleton" | "skin": the file suffix of its checkpoint
  models::Model<float>* model = nullptr;
  std::optional<nn::AdamOptimizer<float>> opt;
};

std::vector<std::string> term_names(TrainMode mode) {
  switch (mode) {
    case TrainMode::kSkeleton: return {"loss", "joint_mse", "chamfer", "symmetry"};
    case TrainMode::kSkin: return {"loss", "skin_l1", "skin_symmetry", "vertex"};
    case TrainMode::kEndToEnd:
      return {"loss", "joint_mse", "chamfer", "symmetry", "skin_l1", "skin_symmetry", "vertex"};
  }
  return {};
}

std::string default_best_metric(TrainMode mode) {
  switch (mode) {
    case TrainMode::kSkeleton: return "j2j";
    case TrainMode::kSkin: return "skin_l1";
    case TrainMode::kEndToEnd: return "vertex_loss";
  }
  return "j2j";
}

double ramp(double start, double end, int epoch, int ramp_epochs) {
  const double t = ramp_epochs <= 0 ? 1.0 : std::min(1.0, static_cast<double>(epoch) / ramp_epochs);
  return start + (end - start) * t;
}

// "DIR/last.ckpt" → "DIR/last.skin.ckpt": the end-to-end skin network's companion file.
std::string companion_path(const std::string& primary) {
  const std::string ext = ".ckpt";
  if (primary.size() >= ext.size() && primary.compare(primary.size() - ext.size(), ext.size(), ext) == 0)
    return primary.substr(0, primary.size() - ext.size()) + ".skin.ckpt";
  return primary + ".skin";
}

class Run {
 public:
  Run(const TrainConfig& c, const TrainEnvironment& env)
      : c_(c), env_(env), comm_(env.comm), reducer_(env.comm),
        names_(term_names(c.mode)) {}

  absl::StatusOr<TrainResult> run();

 private:
  absl::Status setup();
  absl::Status build_models();
  absl::Status restore(const std::string& path);
  void broadcast_state();
  std::map<std::string, double> train_step(std::int64_t epoch, std::int64_t step, const EpochPlan& plan);
  void forward_backward(const Batch& b, std::int64_t epoch, double weight, std::vector<double>& terms);
  absl::Status save(const std::string& base, const std::map<std::string, double>& validation, bool best);
  json state_json() const;
  void load_state_json(const json& j);
  double now() const { return env_.clock ? env_.clock() : system_seconds(); }
  bool rank0() const { return comm_->rank() == 0; }
  void warn(const std::string& m) {
    if (observer_) observer_->on_warning(m);
  }

  const TrainConfig& c_;
  const TrainEnvironment& env_;
  Communicator* comm_;
  CommBatchStatReducer reducer_;
  std::vector<std::string> names_;  // loss terms of this mode, in buffer order

  std::unique_ptr<TrainLog> log_;
  TrainObserver* observer_ = nullptr;  // rank 0: the log (which forwards to env.observer)

  std::unique_ptr<models::SkeletonModel<float>> skel_;
  std::unique_ptr<models::SkinModel<float>> skin_;
  std::unique_ptr<models::SkeletonModel<float>> eval_skel_;
  std::vector<Trainable> trainables_;
  std::optional<nn::LrSchedule> schedule_;
  Dataset data_;
  std::vector<Sample> validation_;
  rig::VertexLoss<float> vertex_loss_;

  // Where the run is: the epoch in progress and how many of its steps are done.
  std::int64_t epoch_ = 0, step_in_epoch_ = 0, global_step_ = 0;
  std::vector<double> epoch_sums_;  // terms × samples, this epoch so far
  double epoch_samples_ = 0;
  std::optional<double> best_value_;
  std::int64_t best_epoch_ = -1;
  std::map<std::string, double> best_metrics_;
  std::string best_path_, last_path_;

  std::vector<float> sync_;  // gradients ⊕ terms ⊕ samples: the one allreduce per step
  Mat dj_, dskin_, g_, gs_, gj_;
};

absl::Status Run::build_models() {
  try {
    if (c_.mode == TrainMode::kSkeleton || c_.mode == TrainMode::kEndToEnd) {
      skel_ = models::make_skeleton_model<float>(c_.model);
      trainables_.push_back({"skeleton", skel_.get(), std::nullopt});
    }
    if (c_.mode == TrainMode::kSkin) {
      skin_ = models::make_skin_model<float>(c_.model);
      trainables_.push_back({"skin", skin_.get(), std::nullopt});
    }
    if (c_.mode == TrainMode::kEndToEnd) {
      skin_ = models::make_skin_model<float>(c_.skin_model);
      trainables_.push_back({"skin", skin_.get(), std::nullopt});
    }
    if (c_.mode == TrainMode::kSkin && !c_.skeleton_checkpoint.empty()) {
      auto ck = nn::load_checkpoint(c_.skeleton_checkpoint);
      if (!ck.ok()) return ck.status();
      models::ModelConfig mc;
      from_json(ck->model_config, mc);
      if (models::model_kind(mc.model) != models::ModelKind::kSkeleton)
        return absl::InvalidArgumentError("skeleton_checkpoint: " + c_.skeleton_checkpoint +
                                          " holds a skin network");
      eval_skel_ = models::make_skeleton_model<float>(mc);
      if (auto st = nn::restore_into(*ck, eval_skel_->params()); !st.ok()) return st;
      eval_skel_->params().set_pool(env_.pool);
    }
  } catch (const std::invalid_argument& e) {
    return absl::InvalidArgumentError(std::string("train: ") + e.what());
  }
  if (!c_.init_checkpoint.empty()) {
    auto ck = nn::load_checkpoint(c_.init_checkpoint);
    if (!ck.ok()) return absl::Status(ck.status().code(), "init_checkpoint: " + std::string(ck.status().message()));
    auto report = nn::restore_matching(*ck, trainables_.front().model->params());
    if (!report.ok()) return report.status();
    if (report->copied.empty())
      return absl::InvalidArgumentError("init_checkpoint: " + c_.init_checkpoint + " shares no tensor with " +
                                        c_.model.model);
    warn("init_checkpoint " + c_.init_checkpoint + ": " + std::to_string(report->copied.size()) +
         " tensors copied, " + std::to_string(report->kept.size()) + " initialized");
  }
  nn::AdamConfig ac;
  auto variant = nn::parse_variant(c_.optim.variant);
  if (!variant.ok()) return variant.status();
  ac.variant = *variant;
  ac.lr = c_.optim.lr;
  ac.beta1 = c_.optim.beta1;
  ac.beta2 = c_.optim.beta2;
  ac.eps = c_.optim.eps;
  ac.weight_decay = c_.optim.weight_decay;
  for (auto& t : trainables_) {
    auto& store = t.model->params();
    store.set_pool(env_.pool);
    if (c_.batchnorm == BatchNormMode::kSync) store.set_batch_stat_reducer(&reducer_);
    auto opt = nn::AdamOptimizer<float>::create(ac, store.size());
    if (!opt.ok()) return opt.status();
    t.opt.emplace(std::move(*opt));
    if (c_.optim.no_decay_bias_bn)
      if (auto st = t.opt->set_no_decay(nn::no_decay_ranges(store)); !st.ok()) return st;
  }
  nn::LrScheduleConfig lc{c_.optim.lr, c_.optim.lr_end, c_.epochs, c_.optim.warmup_epochs};
  auto sched = nn::LrSchedule::create(lc);
  if (!sched.ok()) return sched.status();
  schedule_.emplace(*sched);
  return absl::OkStatus();
}

absl::Status Run::setup() {
  if (!comm_) return absl::InvalidArgumentError("train: TrainEnvironment::comm is required");
  if (env_.output_dir.empty()) return absl::InvalidArgumentError("train: TrainEnvironment::output_dir is empty");
  const int ranks = comm_->size();
  if (c_.batch_size < ranks)
    return absl::InvalidArgumentError("train: batch_size " + std::to_string(c_.batch_size) + " < " +
                                      std::to_string(ranks) + " ranks");
  if (c_.batchnorm == BatchNormMode::kSync && (c_.batch_size % ranks != 0 || !c_.drop_last))
    return absl::InvalidArgumentError(
        "train: batchnorm \"sync\" needs batch_size divisible by the ranks and drop_last (equal shards)");
  if (rank0()) {
    std::error_code ec;
    std::filesystem::create_directories(env_.output_dir, ec);
    if (ec) return absl::PermissionDeniedError("train: cannot create " + env_.output_dir + ": " + ec.message());
    auto log = TrainLog::open(env_.output_dir, c_.tensorboard, [this] { return now(); }, env_.observer);
    if (!log.ok()) return log.status();
    log_ = std::move(*log);
    observer_ = log_.get();
  }
  if (auto st = build_models(); !st.ok()) return st;

  auto data = load_dataset(c_.data, env_.pool, env_.import);
  if (!data.ok()) return data.status();
  data_ = std::move(*data);
  for (const auto& w : data_.warnings) warn(w);
  validation_ = make_validation_samples(data_.validation, c_);
  epoch_sums_.assign(names_.size(), 0.0);

  if (env_.resume_from) {
    // Rank 0 reads the files; the state reaches the other ranks by broadcast.  An error
    // must stop every rank, so it travels too.
    std::string error;
    if (rank0())
      if (auto st = restore(*env_.resume_from); !st.ok()) error = std::string(st.message());
    comm_->broadcast(error, 0);
    if (!error.empty()) return absl::FailedPreconditionError("train: resume: " + error);
  }
  broadcast_state();
  return absl::OkStatus();
}

json Run::state_json() const {
  json t = json::object();
  t["mode"] = mode_name(c_.mode);
  t["epoch"] = epoch_;
  t["step_in_epoch"] = step_in_epoch_;
  t["global_step"] = global_step_;
  t["epoch_sums"] = epoch_sums_;
  t["epoch_samples"] = epoch_samples_;
  t["best_value"] = best_value_ ? json(*best_value_) : json(nullptr);
  t["best_epoch"] = best_epoch_;
  t["best_metrics"] = best_metrics_;
  t["best_checkpoint"] = best_path_;
  std::vector<std::int64_t> steps;
  for (const auto& tr : trainables_) steps.push_back(tr.opt->step_count());
  t["optimizer_steps"] = steps;
  return t;
}

void Run::load_state_json(const json& t) {
  epoch_ = t.at("epoch").get<std::int64_t>();
  step_in_epoch_ = t.at("step_in_epoch").get<std::int64_t>();
  global_step_ = t.at("global_step").get<std::int64_t>();
  epoch_sums_ = t.at("epoch_sums").get<std::vector<double>>();
  epoch_samples_ = t.at("epoch_samples").get<double>();
  best_value_.reset();
  if (!t.at("best_value").is_null()) best_value_ = t.at("best_value").get<double>();
  best_epoch_ = t.at("best_epoch").get<std::int64_t>();
  best_metrics_ = t.at("best_metrics").get<std::map<std::string, double>>();
  best_path_ = t.at("best_checkpoint").get<std::string>();
}

absl::Status Run::restore(const std::string& path) {
  json state;
  for (std::size_t i = 0; i < trainables_.size(); ++i) {
    auto& t = trainables_[i];
    const std::string p = i == 0 ? path : companion_path(path);
    auto ck = nn::load_checkpoint(p);
    if (!ck.ok()) return ck.status();
    if (auto st = nn::restore_into(*ck, t.model->params()); !st.ok()) return st;
    if (auto st = nn::restore_optimizer(*ck, t.model->params(), *t.opt); !st.ok()) return st;
    if (i == 0) {
      const auto it = ck->metrics.find("trainer");
      if (it == ck->metrics.end() || !it->is_object())
        return absl::FailedPreconditionError(p + " has no trainer state (not written by the trainer)");
      state = *it;
    }
  }
  if (state.value("mode", "") != mode_name(c_.mode))
    return absl::FailedPreconditionError(path + " was written in mode \"" + state.value("mode", "") +
                                         "\", this run is \"" + std::string(mode_name(c_.mode)) + "\"");
  try {
    load_state_json(state);
  } catch (const json::exception& e) {
    return absl::DataLossError(path + ": bad trainer state: " + e.what());
  }
  if (epoch_sums_.size() != names_.size()) return absl::DataLossError(path + ": bad trainer state: epoch_sums");
  return absl::OkStatus();
}

void Run::broadcast_state() {
  std::string state = rank0() ? state_json().dump() : std::string();
  comm_->broadcast(state, 0);
  const json j = json::parse(state);
  if (!rank0()) load_state_json(j);
  const auto steps = j.at("optimizer_steps").get<std::vector<std::int64_t>>();
  for (std::size_t i = 0; i < trainables_.size(); ++i) {
    auto& store = trainables_[i].model->params();
    auto& opt = *trainables_[i].opt;
    comm_->broadcast(std::span<float>(store.values(), static_cast<std::size_t>(store.size())), 0);
    comm_->broadcast(std::span<float>(store.buffers(), static_cast<std::size_t>(store.buffer_size())), 0);
    std::vector<float> m = opt.m(), v = opt.v();
    comm_->broadcast(std::span<float>(m), 0);
    comm_->broadcast(std::span<float>(v), 0);
    (void)opt.set_state(std::move(m), std::move(v), steps[i]);
  }
}

void Run::forward_backward(const Batch& b, std::int64_t epoch, double weight, std::vector<double>& terms) {
  const auto& L = c_.loss;
  const nn::Mode mode = c_.batchnorm == BatchNormMode::kFrozen ? nn::Mode::kInfer : nn::Mode::kTrain;
  const nn::Index n = b.points.cols() / b.size;
  const bool e2e = c_.mode == TrainMode::kEndToEnd;
  auto term = [&](const char* name) -> double& {
    return terms[static_cast<std::size_t>(std::find(names_.begin(), names_.end(), name) - names_.begin())];
  };
  double wj = 1, ws = 1, wv = 1;
  if (e2e) {
    const auto& e = c_.end_to_end;
    wj = ramp(e.joint_start, e.joint_end, static_cast<int>(epoch), e.ramp_epochs);
    ws = ramp(e.skin_start, e.skin_end, static_cast<int>(epoch), e.ramp_epochs);
    wv = ramp(e.vertex_start, e.vertex_end, static_cast<int>(epoch), e.ramp_epochs);
  }
  double total = 0;
  const Mat* pred_joints = nullptr;
  if (skel_) {
    pred_joints = &skel_->forward(b.points, b.size, mode);
    dj_.setZero(3, pred_joints->cols());
    const double mse = nn::joint_mse<float>(*pred_joints, b.joints, &g_);
    dj_ += static_cast<float>(wj * L.joint_mse) * g_;
    const double ch = nn::chamfer_joint_loss<float>(*pred_joints, b.joints, rig::kNumJoints, &g_);
    if (L.chamfer > 0) dj_ += static_cast<float>(wj * L.chamfer) * g_;
    double sym = 0;
    if (L.symmetry > 0) {
      sym = nn::symmetric_joint_loss<float>(*pred_joints, nn::parse_symmetry_mode(L.symmetry_mode), &g_);
      dj_ += static_cast<float>(wj * L.symmetry) * g_;
    }
    term("joint_mse") = mse;
    term("chamfer") = ch;
    term("symmetry") = sym;
    total += wj * (L.joint_mse * mse + L.chamfer * ch + L.symmetry * sym);
  }
  if (skin_) {
    const bool gt_in = !e2e || epoch < c_.end_to_end.gt_joints_epochs;
    const Mat& joints_in = gt_in ? b.joints : *pred_joints;
    const Mat& pred = skin_->forward(b.points, joints_in, b.size, mode);
    dskin_.setZero(pred.rows(), pred.cols());
    const double l1 = nn::skin_l1<float>(pred, b.skin, &gs_);
    dskin_ += static_cast<float>(ws * L.skin_l1) * gs_;
    double ss = 0, vl = 0;
    if (L.skin_symmetry > 0) {
      ss = nn::symmetric_skin_loss<float>(pred, b.mirror, n, &gs_);
      dskin_ += static_cast<float>(ws * L.skin_symmetry) * gs_;
    }
    if (L.vertex > 0) {
      const Mat& vj = e2e ? *pred_joints : b.joints;
      vl = vertex_loss_.compute(b.points, pred, vj, b.skin, b.joints, b.poses, &gs_, e2e ? &gj_ : nullptr);
      dskin_ += static_cast<float>(wv * L.vertex) * gs_;
      if (e2e) dj_ += static_cast<float>(wv * L.vertex) * gj_;
    }
    term("skin_l1") = l1;
    term("skin_symmetry") = ss;
    term("vertex") = vl;
    total += ws * (L.skin_l1 * l1 + L.skin_symmetry * ss) + wv * L.vertex * vl;
    dskin_ *= static_cast<float>(weight);
    const Mat& dj_skin = skin_->backward(dskin_);
    if (skel_) {
      dj_ *= static_cast<float>(weight);
      if (!gt_in) dj_ += dj_skin;
      skel_->backward(dj_);
    }
  } else if (skel_) {
    dj_ *= static_cast<float>(weight);
    skel_->backward(dj_);
  }
  term("loss") = total;
}

std::map<std::string, double> Run::train_step(std::int64_t epoch, std::int64_t step, const EpochPlan& plan) {
  const double t0 = now();
  const auto B = static_cast<std::int64_t>(c_.batch_size);
  const std::int64_t first = step * B;
  const std::int64_t count = std::min<std::int64_t>(B, static_cast<std::int64_t>(plan.order.size()) - first);
  const std::int64_t R = comm_->size(), r = comm_->rank();
  const std::int64_t lo = first + count * r / R, hi = first + count * (r + 1) / R;
  const auto local = static_cast<std::size_t>(hi - lo);

  // This rank's samples, prepared on the pool.
  SampleRequest req;
  req.augment = &c_.augment;
  req.points = c_.data.points;
  req.vertex_samples = c_.data.vertex_samples;
  req.area_squared = c_.data.area_squared;
  if (c_.loss.skin_symmetry > 0 && skin_) req.mirror_tolerance = c_.loss.mirror_tolerance;
  if (c_.loss.vertex > 0 && skin_) {
    req.vertex_poses = c_.loss.vertex_poses;
    req.vertex_angle_deg = c_.loss.vertex_angle_deg;
  }
  std::vector<Sample> samples(local);
  auto prepare = [&](std::size_t i) {
    const std::int64_t slot = lo + static_cast<std::int64_t>(i);
    nn::Rng rng(sample_seed(c_.seed, epoch, slot));
    samples[i] = make_sample(data_.train[static_cast<std::size_t>(plan.order[static_cast<std::size_t>(slot)])], req, rng);
  };
  if (env_.pool && local > 1) {
    const int tasks = env_.pool->threads();
    env_.pool->run(tasks, [&](int task) {
      for (std::size_t i = static_cast<std::size_t>(task); i < local; i += static_cast<std::size_t>(tasks)) prepare(i);
    });
  } else {
    for (std::size_t i = 0; i < local; ++i) prepare(i);
  }

  for (auto& t : trainables_) {
    t.model->params().zero_grad();
    if (nn::Rng* d = t.model->dropout_rng()) d->reseed(sample_seed(c_.seed ^ 0xD509D509ull, global_step_, r));
  }
  std::vector<double> terms(names_.size(), 0.0);
  if (local > 0) {
    std::vector<const Sample*> ptrs;
    for (const auto& s : samples) ptrs.push_back(&s);
    const Batch b = make_batch(ptrs);
    forward_backward(b, epoch, static_cast<double>(local) / static_cast<double>(count), terms);
  }

  // One allreduce: [gradients of every trainable][terms × local samples][local samples].
  std::size_t grads = 0;
  for (const auto& t : trainables_) grads += static_cast<std::size_t>(t.model->params().size());
  sync_.resize(grads + names_.size() + 1);
  std::size_t at = 0;
  for (const auto& t : trainables_) {
    const auto& s = t.model->params();
    std::copy(s.grads(), s.grads() + s.size(), sync_.begin() + static_cast<std::ptrdiff_t>(at));
    at += static_cast<std::size_t>(s.size());
  }
  for (std::size_t k = 0; k < names_.size(); ++k) sync_[at + k] = static_cast<float>(terms[k] * static_cast<double>(local));
  sync_[at + names_.size()] = static_cast<float>(local);
  if (R > 1) comm_->allreduce_sum(std::span<float>(sync_));
  at = 0;
  double norm2 = 0;
  for (auto& t : trainables_) {
    auto& s = t.model->params();
    std::copy(sync_.begin() + static_cast<std::ptrdiff_t>(at), sync_.begin() + static_cast<std::ptrdiff_t>(at + static_cast<std::size_t>(s.size())), s.grads());
    at += static_cast<std::size_t>(s.size());
    for (nn::Index i = 0; i < s.size(); ++i) norm2 += static_cast<double>(s.grads()[i]) * s.grads()[i];
  }
  const double samples_total = sync_[at + names_.size()];
  std::map<std::string, double> values;
  for (std::size_t k = 0; k < names_.size(); ++k) {
    const double sum = sync_[at + k];
    values[names_[k]] = sum / samples_total;
    epoch_sums_[k] += sum;
  }
  epoch_samples_ += samples_total;

  // Clipping over all trained parameters (torch.nn.utils.clip_grad_norm_), then the step.
  const double norm = std::sqrt(norm2);
  values["grad_norm"] = norm;
  if (!std::isfinite(norm)) {
    values["skipped"] = 1;  // every rank sees the same reduced gradients: all skip
  } else {
    if (c_.optim.clip_norm > 0) {
      const double coef = c_.optim.clip_norm / (norm + 1e-6);
      if (coef < 1)
        for (auto& t : trainables_) {
          auto& s = t.model->params();
          for (nn::Index i = 0; i < s.size(); ++i) s.grads()[i] = static_cast<float>(s.grads()[i] * coef);
        }
    }
    for (auto& t : trainables_) (void)t.opt->step(t.model->params());
  }
  values["lr"] = trainables_.front().opt->lr();
  const double dt = now() - t0;
  values["step_seconds"] = dt;
  values["samples_per_second"] = dt > 0 ? samples_total / dt : 0;
  return values;
}

absl::Status Run::save(const std::string& base, const std::map<std::string, double>& validation, bool best) {
  if (!rank0()) return absl::OkStatus();
  const std::string primary = env_.output_dir + "/" + base + ".ckpt";
  json vj = json::object();
  for (const auto& [k, v] : validation) vj[k] = v;
  for (std::size_t i = 0; i < trainables_.size(); ++i) {
    const auto& t = trainables_[i];
    nn::CheckpointData d;
    d.model_config = t.model->config();
    nn::capture_model(t.model->params(), d);
    nn::capture_optimizer(*t.opt, d);
    d.epoch = epoch_;
    d.global_step = global_step_;
    if (nn::Rng* r = t.model->dropout_rng()) d.rng = r->state();
    d.metrics = json{{"validation", vj}, {"role", t.role}, {"train_config", to_json(c_)}};
    if (i == 0) d.metrics["trainer"] = state_json();
    const std::string path = i == 0 ? primary : companion_path(primary);
    if (auto st = nn::save_checkpoint(path, d); !st.ok()) return st;
  }
  if (observer_) observer_->on_checkpoint({primary, epoch_, global_step_, best, validation});
  (best ? best_path_ : last_path_) = primary;
  return absl::OkStatus();
}

absl::StatusOr<TrainResult> Run::run() {
  if (auto st = setup(); !st.ok()) return st;
  TrainResult result;
  const std::string best_key = c_.validation.best_metric.empty() ? default_best_metric(c_.mode)
                                                                 : c_.validation.best_metric;
  std::vector<float> stop(1, 0.0f);
  for (; epoch_ < c_.epochs; ++epoch_) {
    const double epoch_t0 = now();
    const double lr = schedule_->lr(static_cast<int>(epoch_));
    for (auto& t : trainables_)
      if (auto st = t.opt->set_lr(lr); !st.ok()) return st;
    const EpochPlan plan = plan_epoch(data_.real_train, static_cast<int>(data_.train.size()) - data_.real_train,
                                      c_.data.synthetic_ratio, c_.seed, epoch_, c_.batch_size,
                                      c_.steps_per_epoch, c_.drop_last);
    if (plan.steps == 0)
      return absl::FailedPreconditionError("train: an epoch has " + std::to_string(plan.order.size()) +
                                           " samples, fewer than one batch of " + std::to_string(c_.batch_size));
    for (; step_in_epoch_ < plan.steps; ++step_in_epoch_) {
      std::map<std::string, double> values;
      try {
        values = train_step(epoch_, step_in_epoch_, plan);
      } catch (const std::invalid_argument& e) {
        return absl::InvalidArgumentError(std::string("train: step failed: ") + e.what());
      }
      ++global_step_;
      if (observer_ && (global_step_ % c_.log_every_steps == 0 || step_in_epoch_ + 1 == plan.steps))
        observer_->on_step({epoch_, c_.epochs, global_step_, plan.steps * c_.epochs, values});
      stop[0] = rank0() && env_.observer && env_.observer->stop_requested() ? 1.0f : 0.0f;
      comm_->broadcast(std::span<float>(stop), 0);
      const bool periodic = c_.checkpoint_every_steps > 0 && global_step_ % c_.checkpoint_every_steps == 0;
      if (stop[0] != 0 || periodic) {
        ++step_in_epoch_;  // the checkpoint records the step as done
        if (auto st = save("last", {}, false); !st.ok()) return st;
        --step_in_epoch_;
        if (stop[0] != 0) {
          result.outcome = TrainOutcome::kStopped;
          result.last_checkpoint = last_path_;
          result.best_checkpoint = best_path_;
          result.best_metrics = best_metrics_;
          result.epochs_done = epoch_;
          result.steps_done = global_step_;
          return result;
        }
      }
    }
    std::map<std::string, double> validation;
    const bool validate_now = (epoch_ + 1) % c_.validation.every_epochs == 0 || epoch_ + 1 == c_.epochs;
    if (validate_now && !validation_.empty()) {
      try {
        validation = validate(validation_, {skel_.get(), skin_.get(), eval_skel_.get()}, c_.mode,
                              c_.validation, *comm_);
      } catch (const std::invalid_argument& e) {
        return absl::InvalidArgumentError(std::string("train: validation failed: ") + e.what());
      }
    }
    EpochReport report;
    report.epoch = epoch_;
    report.epochs = c_.epochs;
    report.step = global_step_;
    for (std::size_t k = 0; k < names_.size(); ++k)
      report.train[names_[k]] = epoch_samples_ > 0 ? epoch_sums_[k] / epoch_samples_ : 0;
    report.train["lr"] = lr;
    report.validation = validation;
    report.seconds = now() - epoch_t0;

    const auto it = validation.find(best_key);
    const bool improved = it != validation.end() && std::isfinite(it->second) &&
                          (!best_value_ || it->second < *best_value_);
    // The state as of the end of this epoch: the next run starts at the next one.
    ++epoch_;
    step_in_epoch_ = 0;
    std::fill(epoch_sums_.begin(), epoch_sums_.end(), 0.0);
    epoch_samples_ = 0;
    if (improved) {
      best_value_ = it->second;
      best_epoch_ = epoch_ - 1;
      best_metrics_ = validation;
      best_path_ = env_.output_dir + "/best.ckpt";
      if (auto st = save("best", validation, true); !st.ok()) return st;
    }
    if (auto st = save("last", validation, false); !st.ok()) return st;
    if (observer_) observer_->on_epoch(report);
    --epoch_;  // the loop's ++ moves on
  }
  result.outcome = TrainOutcome::kCompleted;
  result.last_checkpoint = env_.output_dir + "/last.ckpt";
  result.best_checkpoint = best_path_;
  result.best_metrics = best_metrics_;
  result.epochs_done = epoch_;
  result.steps_done = global_step_;
  return result;
}

}  // namespace

absl::StatusOr<TrainResult> run_training(const TrainConfig& config, const TrainEnvironment& env) {
  Run run(config, env);
  return run.run();
}

}  // namespace autorig::train
