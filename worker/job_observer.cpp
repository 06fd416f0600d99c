#include "worker/status_text.h"
#include "worker/job_observer.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

#include <filesystem>

namespace autorig::worker {
namespace {

bool is_rate(const std::string& key) {
  return key == "lr" || key == "step_seconds" || key == "samples_per_second";
}

std::string train_key(const std::string& key) { return is_rate(key) ? key : "train_" + key; }

}  // namespace

v1::MetricsEvent step_metrics(const train::StepReport& report) {
  v1::MetricsEvent m;
  m.set_scope("step");
  m.set_epoch(report.epoch);
  m.set_step(report.step);
  m.mutable_values()->insert(report.values.begin(), report.values.end());
  return m;
}

std::vector<v1::MetricsEvent> epoch_metrics(const train::EpochReport& report) {
  std::vector<v1::MetricsEvent> out(1);
  out[0].set_scope("epoch");
  out[0].set_epoch(report.epoch);
  out[0].set_step(report.step);
  out[0].mutable_values()->insert(report.train.begin(), report.train.end());
  (*out[0].mutable_values())["epoch_seconds"] = report.seconds;
  if (!report.validation.empty()) {
    v1::MetricsEvent& v = out.emplace_back();
    v.set_scope("validation");
    v.set_epoch(report.epoch);
    v.set_step(report.step);
    v.mutable_values()->insert(report.validation.begin(), report.validation.end());
  }
  return out;
}

void update_progress(const train::StepReport& report, v1::Progress& progress) {
  progress.set_epoch(report.epoch);
  progress.set_epochs(report.epochs);
  progress.set_step(report.step);
  progress.set_steps(report.steps);
  for (const auto& [k, v] : report.values) (*progress.mutable_metrics())[train_key(k)] = v;
}

void update_progress(const train::EpochReport& report, v1::Progress& progress) {
  // The epoch is done: progress counts it (epochs are 0-based in reports).
  progress.set_epoch(report.epoch + 1);
  progress.set_epochs(report.epochs);
  progress.set_step(report.step);
  for (const auto& [k, v] : report.train) (*progress.mutable_metrics())[train_key(k)] = v;
  for (const auto& [k, v] : report.validation) (*progress.mutable_metrics())["val_" + k] = v;
}

JobObserver::JobObserver(JobSink& sink, LeaseFlags& flags, const StopFlag& shutdown, std::string lease_id,
                         std::string job_id, std::string model_name)
    : sink_(sink), flags_(flags), shutdown_(shutdown), lease_id_(std::move(lease_id)), job_id_(std::move(job_id)),
      model_name_(std::move(model_name)) {}

bool JobObserver::check(const absl::Status& status, const char* what) {
  if (status.ok()) return true;
  if (status.code() == absl::StatusCode::kAborted || status.code() == absl::StatusCode::kNotFound) {
    if (!flags_.lost())
      spdlog::warn("event=lease_lost job={} lease={} call={} error=\"{}\"", job_id_, lease_id_, what, status_text(status));
    flags_.mark_lost();
  } else {
    spdlog::warn("event=job_call_failed job={} lease={} call={} code={} error=\"{}\"", job_id_, lease_id_, what,
                 static_cast<int>(status.code()), status_text(status));
  }
  return false;
}

void JobObserver::send(v1::ReportJobEventsRequest request) {
  if (flags_.lost()) return;
  request.set_lease_id(lease_id_);
  check(sink_.report(request), "ReportJobEvents");
}

void JobObserver::on_step(const train::StepReport& report) {
  update_progress(report, progress_);
  v1::ReportJobEventsRequest request;
  *request.add_events()->mutable_metrics() = step_metrics(report);
  *request.mutable_progress() = progress_;
  send(std::move(request));
}

void JobObserver::on_epoch(const train::EpochReport& report) {
  update_progress(report, progress_);
  v1::ReportJobEventsRequest request;
  for (v1::MetricsEvent& m : epoch_metrics(report)) *request.add_events()->mutable_metrics() = std::move(m);
  *request.mutable_progress() = progress_;
  spdlog::info("event=epoch_done job={} lease={} epoch={} step={} seconds={:.2f}", job_id_, lease_id_, report.epoch,
               report.step, report.seconds);
  send(std::move(request));
}

void JobObserver::on_checkpoint(const train::CheckpointReport& report) {
  if (flags_.lost()) return;
  v1::JobArtifactHeader header;
  header.set_lease_id(lease_id_);
  header.set_kind("checkpoint");
  // The trainer rewrites best.ckpt / last.ckpt; the artifact's name says which state it is.
  const std::string stem = std::filesystem::path(report.path).stem().string();
  header.set_name(absl::StrCat(model_name_, "-", stem, "-e", report.epoch, "-s", report.step, ".ckpt"));
  header.set_epoch(report.epoch);
  header.set_step(report.step);
  header.set_best(report.best);
  header.mutable_metrics()->insert(report.metrics.begin(), report.metrics.end());
  absl::StatusOr<v1::Artifact> artifact = sink_.upload(header, report.path);
  if (!check(artifact.status(), "UploadJobArtifact")) {
    if (!flags_.lost()) upload_error_ = artifact.status();
    return;
  }
  uploaded_.push_back(artifact->id());
  last_artifact_ = artifact->id();
  if (report.best) best_artifact_ = artifact->id();
}

void JobObserver::on_warning(const std::string& message) {
  spdlog::warn("event=train_warning job={} lease={} message=\"{}\"", job_id_, lease_id_, message);
  v1::ReportJobEventsRequest request;
  request.add_events()->set_log(message);
  send(std::move(request));
}

bool JobObserver::stop_requested() {
  return flags_.lost() || flags_.cancel_requested() || shutdown_.requested();
}

}  // namespace autorig::worker
