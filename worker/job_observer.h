// Rank 0's TrainObserver for a leased job: the trainer's reports become WorkerService calls.
//
//   on_step       → ReportJobEvents: MetricsEvent{scope "step"} + Progress
//   on_epoch      → ReportJobEvents: MetricsEvent{scope "epoch"} (+ {scope "validation"}) + Progress
//   on_checkpoint → UploadJobArtifact (kind "checkpoint", sha256, epoch/step/best/metrics);
//                   the server turns it into the job's CheckpointEvent
//   on_warning    → ReportJobEvents: a log event
//   stop_requested: the lease was cancelled or lost, or the pool is shutting down
// Progress.metrics keeps the latest value of every key: step and epoch training values as
// "train_<key>" (lr, step_seconds and samples_per_second as they are), validation values
// as "val_<key>".  After ABORTED or NOT_FOUND on any call the lease is marked lost and
// nothing more is sent.
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "core/train/trainer.h"
#include "worker/stop_flag.h"

#include <absl/status/statusor.h>

#include <string>
#include <vector>

namespace autorig::worker {

// The job-side WorkerService calls of one lease (the real one: worker_loop.cpp; tests fake it).
class JobSink {
 public:
  virtual ~JobSink() = default;
  virtual absl::Status report(const v1::ReportJobEventsRequest& request) = 0;
  virtual absl::StatusOr<v1::Artifact> upload(const v1::JobArtifactHeader& header, const std::string& path) = 0;
};

// What the heartbeat thread learned about the lease (LeaseMonitor; tests fake it).
class LeaseFlags {
 public:
  virtual ~LeaseFlags() = default;
  virtual bool cancel_requested() const = 0;
  virtual bool lost() const = 0;
  virtual void mark_lost() = 0;
};

// The pure mappings (no calls), for tests and the observer.
v1::MetricsEvent step_metrics(const train::StepReport& report);
std::vector<v1::MetricsEvent> epoch_metrics(const train::EpochReport& report);
void update_progress(const train::StepReport& report, v1::Progress& progress);
void update_progress(const train::EpochReport& report, v1::Progress& progress);

class JobObserver final : public train::TrainObserver {
 public:
  JobObserver(JobSink& sink, LeaseFlags& flags, const StopFlag& shutdown, std::string lease_id, std::string job_id,
              std::string model_name);

  void on_step(const train::StepReport& report) override;
  void on_epoch(const train::EpochReport& report) override;
  void on_checkpoint(const train::CheckpointReport& report) override;
  void on_warning(const std::string& message) override;
  bool stop_requested() override;

  const std::string& best_artifact_id() const { return best_artifact_; }
  const std::string& last_artifact_id() const { return last_artifact_; }
  const std::vector<std::string>& uploaded() const { return uploaded_; }
  const absl::Status& upload_error() const { return upload_error_; }
  const v1::Progress& progress() const { return progress_; }

 private:
  void send(v1::ReportJobEventsRequest request);
  bool check(const absl::Status& status, const char* what);

  JobSink& sink_;
  LeaseFlags& flags_;
  const StopFlag& shutdown_;
  std::string lease_id_, job_id_, model_name_;
  v1::Progress progress_;
  std::string best_artifact_, last_artifact_;
  std::vector<std::string> uploaded_;
  absl::Status upload_error_;
};

}  // namespace autorig::worker
