// JobStore: leases, worker reports and the end of a job.
#include "server/job_store.h"

#include "core/models/model.h"
#include "server/status_macros.h"

#include <absl/strings/str_cat.h>

#include <stdexcept>

namespace autorig::server {
namespace {

v1::JobEvent state_event(v1::JobState state, int attempt, std::string message) {
  v1::JobEvent event;
  event.mutable_state()->set_state(state);
  event.mutable_state()->set_attempt(attempt);
  event.mutable_state()->set_message(std::move(message));
  return event;
}

}  // namespace

absl::StatusOr<LeaseInfo> JobStore::current_lease(const std::string& lease_id) {
  if (lease_id.empty()) return absl::InvalidArgumentError("lease_id is empty");
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare("SELECT id, lease_worker, cancel_requested FROM jobs WHERE lease_id = ? AND state = ?"));
  q.bind(1, lease_id).bind(2, static_cast<std::int64_t>(v1::JOB_STATE_RUNNING));
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return absl::AbortedError(absl::StrCat("lease ", lease_id, " is not current (lost, finished or unknown)"));
  return LeaseInfo{lease_id, q.column_text(0), q.column_text(1), q.column_int(2) != 0};
}

absl::StatusOr<LeaseInfo> JobStore::lease(const std::string& lease_id) {
  std::lock_guard lock(mu_);
  return current_lease(lease_id);
}

absl::StatusOr<std::vector<LeaseInfo>> JobStore::running_leases() {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare("SELECT lease_id, id, lease_worker, cancel_requested FROM jobs WHERE state = ? AND "
                                   "lease_id IS NOT NULL"));
  q.bind(1, static_cast<std::int64_t>(v1::JOB_STATE_RUNNING));
  std::vector<LeaseInfo> leases;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    leases.push_back(LeaseInfo{q.column_text(0), q.column_text(1), q.column_text(2), q.column_int(3) != 0});
  }
  return leases;
}

absl::StatusOr<std::optional<LeaseGrant>> JobStore::lease_next(const std::string& worker_id) {
  std::vector<std::string> changed;
  absl::StatusOr<std::optional<LeaseGrant>> result = [&]() -> absl::StatusOr<std::optional<LeaseGrant>> {
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(sqlite::Statement next,
                        db_->prepare("SELECT id FROM jobs WHERE state = ? ORDER BY created_ms, rowid LIMIT 1"));
    next.bind(1, static_cast<std::int64_t>(v1::JOB_STATE_QUEUED));
    AR_ASSIGN_OR_RETURN(bool found, next.step());
    if (!found) return std::optional<LeaseGrant>();
    const std::string job_id = next.column_text(0);
    LeaseGrant grant;
    grant.lease_id = ids_.next("lease", 2);
    grant.worker_id = worker_id;
    AR_ASSIGN_OR_RETURN(sqlite::Statement update,
                        db_->prepare("UPDATE jobs SET state = ?, attempt = attempt + 1, lease_id = ?, lease_worker = ?, "
                                     "cancel_requested = 0, updated_ms = ? WHERE id = ?"));
    AR_RETURN_IF_ERROR(update.bind(1, static_cast<std::int64_t>(v1::JOB_STATE_RUNNING))
                           .bind(2, grant.lease_id)
                           .bind(3, worker_id)
                           .bind(4, unix_ms(clock_.now()))
                           .bind(5, job_id)
                           .run());
    AR_ASSIGN_OR_RETURN(sqlite::Statement checkpoint,
                        db_->prepare("SELECT id FROM artifacts WHERE job_id = ? AND kind = 'checkpoint' ORDER BY "
                                     "created_ms DESC, rowid DESC LIMIT 1"));
    checkpoint.bind(1, job_id);
    AR_ASSIGN_OR_RETURN(bool has_checkpoint, checkpoint.step());
    if (has_checkpoint) grant.resume_checkpoint_artifact_id = checkpoint.column_text(0);
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(job_id));
    std::string message = absl::StrCat("leased to worker ", worker_id);
    if (has_checkpoint) absl::StrAppend(&message, ", resuming from checkpoint ", grant.resume_checkpoint_artifact_id);
    AR_RETURN_IF_ERROR(append_event(job_id, state_event(v1::JOB_STATE_RUNNING, job->attempt(), message)).status());
    AR_RETURN_IF_ERROR(tx.commit());
    AR_ASSIGN_OR_RETURN(job, load_job(job_id));
    grant.job = std::move(*job);
    changed.push_back(job_id);
    return std::optional<LeaseGrant>(std::move(grant));
  }();
  if (result.ok()) notify(changed);
  return result;
}

absl::StatusOr<v1::Job> JobStore::lose_lease(const std::string& lease_id, const std::string& reason) {
  std::vector<std::string> changed;
  absl::StatusOr<v1::Job> result = [&]() -> absl::StatusOr<v1::Job> {
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(LeaseInfo lease, current_lease(lease_id));
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(lease.job_id));
    v1::JobState next = v1::JOB_STATE_QUEUED;
    std::string error, message;
    if (lease.cancel_requested) {
      next = v1::JOB_STATE_CANCELLED;
      message = absl::StrCat("cancelled; the lease was lost: ", reason);
    } else if (job->attempt() >= job->max_attempts()) {
      next = v1::JOB_STATE_FAILED;
      error = absl::StrCat("lease lost on attempt ", job->attempt(), " of ", job->max_attempts(), ": ", reason);
      message = error;
    } else {
      message = absl::StrCat("requeued after attempt ", job->attempt(), ": ", reason);
    }
    AR_RETURN_IF_ERROR(set_state(lease.job_id, next, error, true));
    AR_RETURN_IF_ERROR(append_event(lease.job_id, state_event(next, job->attempt(), message)).status());
    AR_RETURN_IF_ERROR(tx.commit());
    changed.push_back(lease.job_id);
    AR_ASSIGN_OR_RETURN(job, load_job(lease.job_id));
    return std::move(*job);
  }();
  if (result.ok()) notify(changed);
  return result;
}

absl::Status JobStore::report(const v1::ReportJobEventsRequest& request) {
  std::vector<std::string> changed;
  absl::Status result = [&]() -> absl::Status {
    std::lock_guard lock(mu_);
    for (const v1::JobEvent& event : request.events()) {
      if (event.kind_case() != v1::JobEvent::kMetrics && event.kind_case() != v1::JobEvent::kLog)
        return absl::InvalidArgumentError(
            "ReportJobEvents takes metrics and log events; state changes and results go through FinishJob, "
            "checkpoints through UploadJobArtifact");
    }
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(LeaseInfo lease, current_lease(request.lease_id()));
    for (const v1::JobEvent& event : request.events()) AR_RETURN_IF_ERROR(append_event(lease.job_id, event).status());
    if (request.has_progress()) {
      AR_ASSIGN_OR_RETURN(sqlite::Statement update,
                          db_->prepare("UPDATE jobs SET progress = ?, updated_ms = ? WHERE id = ?"));
      AR_RETURN_IF_ERROR(update.bind_blob(1, request.progress().SerializeAsString())
                             .bind(2, unix_ms(clock_.now()))
                             .bind(3, lease.job_id)
                             .run());
    }
    AR_RETURN_IF_ERROR(tx.commit());
    changed.push_back(lease.job_id);
    return absl::OkStatus();
  }();
  if (result.ok()) notify(changed);
  return result;
}

absl::StatusOr<v1::Artifact> JobStore::add_job_artifact(const v1::JobArtifactHeader& header, v1::Artifact artifact) {
  std::vector<std::string> changed;
  absl::StatusOr<v1::Artifact> result = [&]() -> absl::StatusOr<v1::Artifact> {
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(LeaseInfo lease, current_lease(header.lease_id()));
    artifact.set_job_id(lease.job_id);
    artifact.set_created_unix_ms(unix_ms(clock_.now()));
    AR_ASSIGN_OR_RETURN(sqlite::Statement insert,
                        db_->prepare("INSERT INTO artifacts (id, kind, name, job_id, bytes, sha256, created_ms) VALUES "
                                     "(?, ?, ?, ?, ?, ?, ?)"));
    AR_RETURN_IF_ERROR(insert.bind(1, artifact.id())
                           .bind(2, artifact.kind())
                           .bind(3, artifact.name())
                           .bind(4, artifact.job_id())
                           .bind(5, static_cast<std::int64_t>(artifact.bytes()))
                           .bind(6, artifact.sha256())
                           .bind(7, artifact.created_unix_ms())
                           .run());
    if (artifact.kind() == "checkpoint") {
      v1::JobEvent event;
      v1::CheckpointEvent* checkpoint = event.mutable_checkpoint();
      *checkpoint->mutable_artifact() = artifact;
      checkpoint->set_epoch(header.epoch());
      checkpoint->set_step(header.step());
      checkpoint->set_best(header.best());
      checkpoint->mutable_metrics()->insert(header.metrics().begin(), header.metrics().end());
      AR_RETURN_IF_ERROR(append_event(lease.job_id, std::move(event)).status());
    }
    AR_RETURN_IF_ERROR(tx.commit());
    changed.push_back(lease.job_id);
    return artifact;
  }();
  if (result.ok()) notify(changed);
  return result;
}

absl::StatusOr<v1::Job> JobStore::finish(const v1::FinishJobRequest& request) {
  std::vector<std::string> changed;
  absl::StatusOr<v1::Job> result = [&]() -> absl::StatusOr<v1::Job> {
    if (!is_terminal(request.state()))
      return absl::InvalidArgumentError("FinishJob.state must be SUCCEEDED, FAILED or CANCELLED");
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(LeaseInfo lease, current_lease(request.lease_id()));
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(lease.job_id));
    auto own_artifact = [&](const std::string& id) -> absl::StatusOr<v1::Artifact> {
      for (const v1::Artifact& a : job->artifacts())
        if (a.id() == id) return a;
      return absl::InvalidArgumentError(absl::StrCat("artifact '", id, "' is not an artifact of job ", job->id()));
    };
    v1::JobEvent result_event;
    for (const std::string& id : request.artifact_ids()) {
      AR_ASSIGN_OR_RETURN(v1::Artifact a, own_artifact(id));
      *result_event.mutable_result()->add_artifacts() = std::move(a);
    }
    const bool registers_model = request.state() == v1::JOB_STATE_SUCCEEDED && !request.model_name().empty();
    if (registers_model) {
      std::string kind;
      try {
        kind = models::model_kind(request.model_name()) == models::ModelKind::kSkeleton ? "skeleton" : "skin";
      } catch (const std::invalid_argument& e) {
        return absl::InvalidArgumentError(absl::StrCat("FinishJob.model_name: ", e.what()));
      }
      AR_ASSIGN_OR_RETURN(v1::Artifact checkpoint, own_artifact(request.model_artifact_id()));
      if (checkpoint.kind() != "checkpoint")
        return absl::InvalidArgumentError("FinishJob.model_artifact_id must name a checkpoint artifact");
      v1::ModelInfo model;
      model.set_id(absl::StrCat(job->id(), ":", request.model_name()));
      model.set_model(request.model_name());
      model.set_kind(kind);
      model.set_artifact_id(checkpoint.id());
      model.mutable_metrics()->insert(request.metrics().begin(), request.metrics().end());
      model.set_created_unix_ms(unix_ms(clock_.now()));
      AR_ASSIGN_OR_RETURN(sqlite::Statement insert,
                          db_->prepare("INSERT OR REPLACE INTO models (id, info, created_ms) VALUES (?, ?, ?)"));
      AR_RETURN_IF_ERROR(insert.bind(1, model.id()).bind_blob(2, model.SerializeAsString()).bind(3, model.created_unix_ms()).run());
      result_event.mutable_result()->set_model_id(model.id());
    }
    if (result_event.has_result()) AR_RETURN_IF_ERROR(append_event(job->id(), std::move(result_event)).status());
    std::string message = request.state() == v1::JOB_STATE_FAILED ? request.error() : "finished by the worker";
    AR_RETURN_IF_ERROR(set_state(job->id(), request.state(), request.state() == v1::JOB_STATE_FAILED ? request.error() : "",
                                 true));
    AR_RETURN_IF_ERROR(append_event(job->id(), state_event(request.state(), job->attempt(), message)).status());
    AR_RETURN_IF_ERROR(tx.commit());
    changed.push_back(job->id());
    AR_ASSIGN_OR_RETURN(job, load_job(job->id()));
    return std::move(*job);
  }();
  if (result.ok()) notify(changed);
  return result;
}

}  // namespace autorig::server
