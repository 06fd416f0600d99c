// The training loop on tiny networks and coarse synthetic characters: it runs, validates,
// keeps the best and last checkpoints, logs, stops on request, and resumes exactly.
#include "core/nn/checkpoint.h"
#include "core/train/tfevents.h"
#include "core/train/trainer.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::train {
namespace {

namespace fs = std::filesystem;
using testing::tiny_config;

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("autorig_train_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

// Records reports; asks to stop after `stop_after` steps (0 = never).
class Recorder final : public TrainObserver {
 public:
  explicit Recorder(std::int64_t stop_after = 0) : stop_after_(stop_after) {}
  void on_step(const StepReport& r) override { steps.push_back(r); }
  void on_epoch(const EpochReport& r) override { epochs.push_back(r); }
  void on_checkpoint(const CheckpointReport& r) override { checkpoints.push_back(r); }
  void on_warning(const std::string& w) override { warnings.push_back(w); }
  bool stop_requested() override { return stop_after_ > 0 && static_cast<std::int64_t>(steps.size()) >= stop_after_; }
  std::vector<StepReport> steps;
  std::vector<EpochReport> epochs;
  std::vector<CheckpointReport> checkpoints;
  std::vector<std::string> warnings;

 private:
  std::int64_t stop_after_;
};

TrainResult train(const TrainConfig& c, const std::string& dir, TrainObserver* obs,
                  std::optional<std::string> resume = std::nullopt) {
  SingleProcessCommunicator comm;
  TrainEnvironment env;
  env.comm = &comm;
  env.observer = obs;
  env.output_dir = dir;
  env.resume_from = std::move(resume);
  double t = 1.7e9;
  env.clock = [&t] { return t += 0.25; };
  auto r = run_training(c, env);
  EXPECT_TRUE(r.ok()) << r.status();
  return r.ok() ? *r : TrainResult{};
}

std::vector<float> params_of(const std::string& path) {
  auto ck = nn::load_checkpoint(path);
  EXPECT_TRUE(ck.ok()) << ck.status();
  return ck.ok() ? ck->param_values : std::vector<float>{};
}

TEST(Trainer, SkeletonRunsValidatesAndKeepsCheckpoints) {
  const std::string dir = fresh_dir("skeleton");
  Recorder rec;
  const TrainConfig c = tiny_config();
  const TrainResult r = train(c, dir, &rec);
  EXPECT_EQ(r.outcome, TrainOutcome::kCompleted);
  EXPECT_EQ(r.epochs_done, 2);
  EXPECT_EQ(r.steps_done, 6);  // 6 synthetic characters, batch 2, 2 epochs
  ASSERT_EQ(rec.epochs.size(), 2u);
  for (const auto& e : rec.epochs) {
    ASSERT_TRUE(e.validation.contains("j2j"));
    ASSERT_TRUE(e.validation.contains("vertex_loss"));
    EXPECT_GT(e.validation.at("j2j"), 0);
    EXPECT_EQ(e.validation.at("characters"), 2);
    EXPECT_TRUE(std::isfinite(e.train.at("loss")));
  }
  EXPECT_TRUE(fs::exists(dir + "/last.ckpt"));
  EXPECT_TRUE(fs::exists(r.best_checkpoint));
  EXPECT_EQ(r.best_metrics.at("j2j"), std::min(rec.epochs[0].validation.at("j2j"), rec.epochs[1].validation.at("j2j")));
  // The learning rate follows the schedule: warm-up epoch 0 at lr, the last epoch at lr_end.
  EXPECT_DOUBLE_EQ(rec.epochs[0].train.at("lr"), c.optim.lr);
  EXPECT_DOUBLE_EQ(rec.epochs[1].train.at("lr"), c.optim.lr_end);
  // The checkpoint loads as a plain model checkpoint (model_config is a ModelConfig).
  auto ck = nn::load_checkpoint(dir + "/last.ckpt");
  ASSERT_TRUE(ck.ok()) << ck.status();
  models::ModelConfig mc;
  from_json(ck->model_config, mc);
  EXPECT_EQ(mc.model, "ptcnn-skeleton");
  EXPECT_EQ(ck->epoch, 2);
  EXPECT_EQ(ck->global_step, 6);
  EXPECT_FALSE(ck->optimizer.m.empty());

  // metrics.jsonl: one line per step, per epoch, per checkpoint.
  std::ifstream log(dir + "/metrics.jsonl");
  int steps = 0, epochs = 0, checkpoints = 0;
  for (std::string line; std::getline(log, line);) {
    const auto j = nlohmann::json::parse(line);
    const auto ev = j.at("event").get<std::string>();
    steps += ev == "step";
    epochs += ev == "epoch";
    checkpoints += ev == "checkpoint";
    if (ev == "step") {
      EXPECT_TRUE(j.at("values").contains("loss"));
    }
  }
  EXPECT_EQ(steps, 6);
  EXPECT_EQ(epochs, 2);
  EXPECT_EQ(checkpoints, static_cast<int>(rec.checkpoints.size()));
  fs::remove_all(dir);
}

TEST(Trainer, TensorBoardEventsDecodeWithValidCrcs) {
  const std::string dir = fresh_dir("events");
  TrainConfig c = tiny_config();
  c.epochs = 1;
  c.optim.warmup_epochs = 0;
  train(c, dir, nullptr);
  std::string path;
  for (const auto& f : fs::directory_iterator(dir))
    if (f.path().filename().string().starts_with("events.out.tfevents.")) path = f.path().string();
  ASSERT_FALSE(path.empty());
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  auto records = read_tfrecords(ss.str());
  ASSERT_TRUE(records.ok()) << records.status();
  ASSERT_EQ(records->size(), 1u + 3u + 1u);  // version, 3 steps, 1 epoch
  auto first = decode_event((*records)[0]);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->file_version, "brain.Event:2");
  auto step1 = decode_event((*records)[1]);
  ASSERT_TRUE(step1.ok());
  EXPECT_EQ(step1->step, 1);
  EXPECT_TRUE(step1->scalars.contains("train/loss"));
  EXPECT_TRUE(step1->scalars.contains("train/lr"));
  auto epoch = decode_event((*records)[4]);
  ASSERT_TRUE(epoch.ok());
  EXPECT_TRUE(epoch->scalars.contains("validation/j2j"));
  // A flipped byte is caught by the CRC.
  std::string bad = ss.str();
  bad[bad.size() - 6] ^= 1;
  EXPECT_FALSE(read_tfrecords(bad).ok());
  fs::remove_all(dir);
}

// Train 2 epochs straight == stop (mid-epoch or at an epoch's end), resume, finish.
TEST(Trainer, ResumeContinuesExactly) {
  TrainConfig c = tiny_config();
  c.augment.repose_probability = 0.5;
  c.augment.mirror_probability = 0.5;
  c.augment.rotate_probability = 0.5;
  c.augment.scale_probability = 0.5;
  c.loss.chamfer = 0.5;
  const std::string straight = fresh_dir("straight");
  const TrainResult a = train(c, straight, nullptr);
  const auto want = params_of(a.last_checkpoint);
  ASSERT_FALSE(want.empty());

  for (std::int64_t stop_after : {1, 3, 4}) {  // mid-epoch 0, the end of epoch 0, mid-epoch 1
    const std::string dir = fresh_dir("resume" + std::to_string(stop_after));
    Recorder rec(stop_after);
    const TrainResult first = train(c, dir, &rec);
    EXPECT_EQ(first.outcome, TrainOutcome::kStopped);
    EXPECT_EQ(first.steps_done, stop_after);
    const TrainResult second = train(c, dir, nullptr, first.last_checkpoint);
    EXPECT_EQ(second.outcome, TrainOutcome::kCompleted);
    EXPECT_EQ(second.steps_done, 6);
    EXPECT_EQ(params_of(second.last_checkpoint), want) << "stopped after " << stop_after;
    fs::remove_all(dir);
  }
  fs::remove_all(straight);
}

// Copies the checkpoint written at the end of epoch 0 (after validation) aside.
class KeepEpochCheckpoint final : public TrainObserver {
 public:
  explicit KeepEpochCheckpoint(std::string to) : to_(std::move(to)) {}
  void on_checkpoint(const CheckpointReport& r) override {
    if (r.epoch == 1 && r.step == 3 && !r.best) fs::copy_file(r.path, to_, fs::copy_options::overwrite_existing);
  }

 private:
  std::string to_;
};

TEST(Trainer, PeriodicCheckpointsAndResumeFromAnEpochCheckpoint) {
  TrainConfig c = tiny_config();
  c.epochs = 3;
  const std::string straight = fresh_dir("straight3");
  const TrainResult a = train(c, straight, nullptr);
  const auto want = params_of(a.last_checkpoint);
  // Writing a checkpoint every 2 steps does not change the run.
  TrainConfig periodic = c;
  periodic.checkpoint_every_steps = 2;
  const std::string dir = fresh_dir("periodic");
  const std::string kept = fresh_dir("epoch1") + ".ckpt";
  KeepEpochCheckpoint keep(kept);
  const TrainResult p = train(periodic, dir, &keep);
  EXPECT_EQ(params_of(p.last_checkpoint), want);
  ASSERT_TRUE(fs::exists(kept));
  // Resuming from the end of epoch 0 (in a fresh directory) finishes the same.
  const std::string dir2 = fresh_dir("from_epoch1");
  const TrainResult r = train(c, dir2, nullptr, kept);
  EXPECT_EQ(r.steps_done, 9);
  EXPECT_EQ(params_of(r.last_checkpoint), want);
  fs::remove_all(dir);
  fs::remove_all(dir2);
  fs::remove(kept);
  fs::remove_all(straight);
}

TEST(Trainer, SkinModeAlsoEvaluatesOnPredictedJoints) {
  // A skeleton checkpoint first.
  const std::string sdir = fresh_dir("skel_for_skin");
  TrainConfig sk = tiny_config();
  sk.epochs = 1;
  sk.optim.warmup_epochs = 0;
  const TrainResult s = train(sk, sdir, nullptr);

  TrainConfig c = tiny_config(TrainMode::kSkin);
  c.epochs = 1;
  c.optim.warmup_epochs = 0;
  c.skeleton_checkpoint = s.last_checkpoint;
  c.loss.skin_symmetry = 0.1;
  c.loss.vertex = 0.5;
  const std::string dir = fresh_dir("skin");
  Recorder rec;
  const TrainResult r = train(c, dir, &rec);
  ASSERT_EQ(rec.epochs.size(), 1u);
  const auto& v = rec.epochs[0].validation;
  for (const char* key : {"skin_l1", "vertex_loss", "j2j", "skin_l1_pred_joints", "vertex_loss_pred_joints"})
    EXPECT_TRUE(v.contains(key)) << key;
  EXPECT_TRUE(fs::exists(r.best_checkpoint));  // best by skin_l1
  EXPECT_EQ(r.best_metrics.at("skin_l1"), v.at("skin_l1"));
  EXPECT_GT(rec.epochs[0].train.at("vertex"), 0);
  fs::remove_all(dir);
  fs::remove_all(sdir);
}

TEST(Trainer, EndToEndTrainsBothNetworksAndResumes) {
  TrainConfig c = tiny_config(TrainMode::kEndToEnd);
  c.loss.vertex = 1.0;
  c.end_to_end.ramp_epochs = 2;
  c.end_to_end.gt_joints_epochs = 1;
  const std::string straight = fresh_dir("e2e");
  Recorder rec;
  const TrainResult a = train(c, straight, &rec);
  ASSERT_EQ(rec.epochs.size(), 2u);
  for (const char* key : {"j2j", "skin_l1", "vertex_loss"}) EXPECT_TRUE(rec.epochs[1].validation.contains(key)) << key;
  EXPECT_TRUE(fs::exists(straight + "/last.skin.ckpt"));
  const std::string dir = fresh_dir("e2e_resume");
  Recorder stop(4);
  const TrainResult first = train(c, dir, &stop);
  const TrainResult second = train(c, dir, nullptr, first.last_checkpoint);
  EXPECT_EQ(params_of(second.last_checkpoint), params_of(a.last_checkpoint));
  EXPECT_EQ(params_of(dir + "/last.skin.ckpt"), params_of(straight + "/last.skin.ckpt"));
  fs::remove_all(dir);
  fs::remove_all(straight);
}

TEST(Trainer, ResumeRejectsAnotherModesCheckpoint) {
  const std::string dir = fresh_dir("wrongmode");
  TrainConfig c = tiny_config();
  c.epochs = 1;
  c.optim.warmup_epochs = 0;
  const TrainResult a = train(c, dir, nullptr);
  TrainConfig e = tiny_config(TrainMode::kEndToEnd);
  SingleProcessCommunicator comm;
  TrainEnvironment env;
  env.comm = &comm;
  env.output_dir = dir + "/other";
  env.resume_from = a.last_checkpoint;
  const auto r = run_training(e, env);
  EXPECT_FALSE(r.ok());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::train
