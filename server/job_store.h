// The durable state of rig-server in one SQLite file (DATA/autorig.db, WAL journal):
//
//   jobs       one row per job: spec, state, attempt, progress, the current lease (id, worker),
//              cancel flag, last event sequence; idempotency_key UNIQUE is the idempotency table
//   events     (job_id, sequence) → serialized JobEvent; sequences 1, 2, 3, … without gaps,
//              each appended in the same transaction as the state it describes
//   artifacts  metadata and sha256 of the files in DATA/artifacts (artifact_files.h)
//   models     trained and builtin models (ListModels); serving: the Predict pair
//
// synchronous=FULL: an acknowledged SubmitJob or event survives power loss, not only a
// process crash; the write rate is low (heartbeats do not write, leases expire in memory).
//
// Job state machine (docs/server.md):
//   QUEUED → RUNNING (lease_next, attempt + 1) → SUCCEEDED | FAILED | CANCELLED (finish)
//   RUNNING → QUEUED (lose_lease while attempt < max_attempts) | FAILED (attempt = max)
//           | CANCELLED (lose_lease after a cancel request)
//   QUEUED → CANCELLED (cancel)
// Every call that names a lease answers ABORTED and changes nothing when the lease is not
// the job's current one (fencing).  Thread-safe; the change listener runs after commit,
// outside the store's lock.
#pragma once

#include "autorig/v1/rig_service.pb.h"
#include "autorig/v1/worker_service.pb.h"
#include "server/clock.h"
#include "server/ids.h"
#include "server/sqlite.h"

#include <absl/status/statusor.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace autorig::server {

namespace v1 = ::autorig::v1;

struct SubmitResult {
  v1::Job job;
  bool created = false;
};

struct LeaseGrant {
  std::string lease_id;
  std::string worker_id;
  v1::Job job;  // state RUNNING, attempt already incremented
  std::string resume_checkpoint_artifact_id;
};

// What a deletion removed from the store; the caller removes the files (retention.h).
struct Deletion {
  std::vector<autorig::v1::Artifact> deleted;  // rows gone: remove their files
  std::vector<std::string> kept;               // a job's checkpoints that registered models use
  std::uint64_t bytes() const;
};

// A candidate for retention: an ended job or a loose artifact, with the time that ages it.
struct RetentionCandidate {
  std::string id;
  bool is_job = false;
  std::int64_t time_ms = 0;  // a job's last change; an artifact's creation
};

struct LeaseInfo {
  std::string lease_id;
  std::string job_id;
  std::string worker_id;
  bool cancel_requested = false;
};

class JobStore {
 public:
  using ChangeListener = std::function<void(const std::string& job_id)>;

  static absl::StatusOr<std::unique_ptr<JobStore>> open(const std::filesystem::path& db_path, const Clock& clock,
                                                        IdGenerator& ids);
  // Called with the id of every job whose row or events changed, after the commit.
  void set_listener(ChangeListener listener);

  // --- jobs (RigService)
  // Same key + same spec → the existing job (created = false); same key, other spec →
  // AlreadyExists.  The spec is validated by the caller (job_spec.h).  `requested`, when
  // given, is the spec as the client sent it before the server completed it into `spec` (a
  // batch job's models pinned): a retry also matches when the stored spec, with the model
  // ids the request left empty cleared, equals it — so a retry after SetServingModel still
  // finds its job.
  absl::StatusOr<SubmitResult> submit(const std::string& idempotency_key, const v1::JobSpec& spec, int max_attempts,
                                      const v1::JobSpec* requested = nullptr);
  absl::StatusOr<v1::Job> get(const std::string& job_id);
  // Newest first; `page_token` is the previous response's next_page_token.  A page also
  // ends before its jobs (specs, artifacts) weigh more than `max_bytes` (at least one job):
  // a spec's config_json may be megabytes, and 1000 of them must not be built at once.
  // `summary`: without train.config_json and artifacts (v1::JOB_VIEW_SUMMARY), so a page of
  // 1000 costs its rows, not their specs, and no artifact query.
  absl::StatusOr<v1::ListJobsResponse> list(v1::JobState state, int limit, const std::string& page_token,
                                            std::size_t max_bytes = 16u << 20, bool summary = false);
  // QUEUED → CANCELLED now; RUNNING → cancel flag (delivered by heartbeats); ended → unchanged.
  absl::StatusOr<v1::Job> cancel(const std::string& job_id, const std::string& reason);
  absl::StatusOr<std::vector<v1::JobEvent>> events_after(const std::string& job_id, std::uint64_t after_sequence,
                                                         int limit);
  absl::StatusOr<std::map<int, std::int64_t>> count_by_state();

  // --- leases (WorkerService)
  // The oldest QUEUED job, now RUNNING under a new lease; nullopt when none is queued.
  absl::StatusOr<std::optional<LeaseGrant>> lease_next(const std::string& worker_id);
  // The job of a current lease; Aborted otherwise.
  absl::StatusOr<LeaseInfo> lease(const std::string& lease_id);
  absl::StatusOr<std::vector<LeaseInfo>> running_leases();
  // The lease is gone (timeout, the pool said so): requeue, fail or cancel (see above).
  absl::StatusOr<v1::Job> lose_lease(const std::string& lease_id, const std::string& reason);
  // Metrics and log events (job_id, sequence and time set here) and the new progress.
  // State and result events go through finish(): InvalidArgument here.
  absl::Status report(const v1::ReportJobEventsRequest& request);
  // Records an uploaded job artifact (file already in place) and, for a checkpoint, a
  // CheckpointEvent.  `artifact` has id, name, kind, bytes, sha256.
  absl::StatusOr<v1::Artifact> add_job_artifact(const v1::JobArtifactHeader& header, v1::Artifact artifact);
  // Ends the job; a SUCCEEDED training job with model_name + model_artifact_id registers
  // the model "<job id>:<model name>".
  absl::StatusOr<v1::Job> finish(const v1::FinishJobRequest& request);

  // --- artifacts
  absl::Status add_artifact(v1::Artifact artifact);  // created_unix_ms set here when 0
  absl::StatusOr<v1::Artifact> artifact(const std::string& artifact_id);
  absl::StatusOr<std::optional<v1::Artifact>> find_artifact(const std::string& kind, const std::string& name,
                                                            const std::string& sha256);

  // --- deletion and retention (job_store_retention.cpp)
  // An ended job with its events and the artifacts it produced that no model uses;
  // FailedPrecondition for a queued or running job.
  absl::StatusOr<Deletion> delete_job(const std::string& job_id);
  // FailedPrecondition while a model uses the artifact, a queued or running job reads it
  // (dataset_id) or produced it.
  absl::StatusOr<Deletion> delete_artifact(const std::string& artifact_id);
  // Ended jobs and loose artifacts (no job row of their own, no model, no queued or running
  // job reading them) older than `before_ms`, oldest first, at most `limit`.
  absl::StatusOr<std::vector<RetentionCandidate>> retention_candidates(std::int64_t before_ms, int limit);
  // The bytes of every recorded artifact.
  absl::StatusOr<std::uint64_t> stored_bytes();
  absl::StatusOr<std::vector<std::string>> artifact_ids();

  // --- models
  absl::Status put_model(const v1::ModelInfo& model);  // insert or replace
  absl::StatusOr<std::vector<v1::ModelInfo>> models();
  absl::StatusOr<std::optional<v1::ModelInfo>> model(const std::string& model_id);
  // (skeleton id, skin id); empty strings when never set.
  absl::StatusOr<std::pair<std::string, std::string>> serving();
  absl::Status set_serving(const std::string& skeleton_model_id, const std::string& skin_model_id);

 private:
  JobStore(std::unique_ptr<sqlite::Database> db, const Clock& clock, IdGenerator& ids);
  absl::Status create_schema();

  // All below run with mu_ held.
  absl::StatusOr<std::optional<v1::Job>> load_job(const std::string& job_id);
  absl::StatusOr<v1::JobEvent> append_event(const std::string& job_id, v1::JobEvent event);
  absl::Status set_state(const std::string& job_id, v1::JobState state, const std::string& error,
                         bool clear_lease);
  absl::StatusOr<LeaseInfo> current_lease(const std::string& lease_id);
  absl::StatusOr<std::vector<v1::Artifact>> job_artifacts(const std::string& job_id);
  absl::Status delete_artifact_row(const std::string& artifact_id);
  void notify(const std::vector<std::string>& job_ids);

  std::mutex mu_;
  std::unique_ptr<sqlite::Database> db_;
  const Clock& clock_;
  IdGenerator& ids_;
  ChangeListener listener_;
};

bool is_terminal(v1::JobState state);
// The dataset artifact a spec reads ("" for none).
std::string dataset_of(const v1::JobSpec& spec);

}  // namespace autorig::server
