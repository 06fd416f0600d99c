// JobStore: opening, schema, jobs and events.  Leases: job_store_leases.cpp; artifacts and
// models: job_store_catalog.cpp.
#include "server/job_store.h"

#include "server/status_macros.h"

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_split.h>
#include <google/protobuf/util/message_differencer.h>

namespace autorig::server {
namespace {

constexpr int kSchemaVersion = 1;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS jobs (
  id TEXT PRIMARY KEY,
  kind INTEGER NOT NULL,
  state INTEGER NOT NULL,
  spec BLOB NOT NULL,
  idempotency_key TEXT NOT NULL UNIQUE,
  attempt INTEGER NOT NULL DEFAULT 0,
  max_attempts INTEGER NOT NULL,
  created_ms INTEGER NOT NULL,
  updated_ms INTEGER NOT NULL,
  error TEXT NOT NULL DEFAULT '',
  progress BLOB NOT NULL DEFAULT x'',
  last_sequence INTEGER NOT NULL DEFAULT 0,
  lease_id TEXT UNIQUE,
  lease_worker TEXT,
  cancel_requested INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, created_ms);
CREATE INDEX IF NOT EXISTS jobs_by_created ON jobs(created_ms, id);
CREATE TABLE IF NOT EXISTS events (
  job_id TEXT NOT NULL REFERENCES jobs(id),
  sequence INTEGER NOT NULL,
  time_ms INTEGER NOT NULL,
  event BLOB NOT NULL,
  PRIMARY KEY (job_id, sequence)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS artifacts (
  id TEXT PRIMARY KEY,
  kind TEXT NOT NULL,
  name TEXT NOT NULL,
  job_id TEXT NOT NULL DEFAULT '',
  bytes INTEGER NOT NULL,
  sha256 TEXT NOT NULL,
  created_ms INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS artifacts_by_job ON artifacts(job_id, kind, created_ms);
CREATE TABLE IF NOT EXISTS models (
  id TEXT PRIMARY KEY,
  info BLOB NOT NULL,
  created_ms INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS serving (
  kind TEXT PRIMARY KEY,
  model_id TEXT NOT NULL
);
)sql";

constexpr const char* kJobColumns =
    "id, kind, state, spec, idempotency_key, attempt, max_attempts, created_ms, updated_ms, error, progress, "
    "last_sequence";

v1::Job job_from_row(const sqlite::Statement& row) {
  v1::Job job;
  job.set_id(row.column_text(0));
  job.set_kind(static_cast<v1::JobKind>(row.column_int(1)));
  job.set_state(static_cast<v1::JobState>(row.column_int(2)));
  job.mutable_spec()->ParseFromString(row.column_blob(3));
  job.set_idempotency_key(row.column_text(4));
  job.set_attempt(static_cast<int>(row.column_int(5)));
  job.set_max_attempts(static_cast<int>(row.column_int(6)));
  job.set_created_unix_ms(row.column_int(7));
  job.set_updated_unix_ms(row.column_int(8));
  job.set_error(row.column_text(9));
  const std::string progress = row.column_blob(10);
  if (!progress.empty()) job.mutable_progress()->ParseFromString(progress);
  job.set_last_sequence(static_cast<std::uint64_t>(row.column_int(11)));
  return job;
}

v1::JobKind kind_of(const v1::JobSpec& spec) {
  switch (spec.kind_case()) {
    case v1::JobSpec::kTrain: return v1::JOB_KIND_TRAIN;
    case v1::JobSpec::kBatchPredict: return v1::JOB_KIND_BATCH_PREDICT;
    default: return v1::JOB_KIND_UNSPECIFIED;
  }
}

}  // namespace

bool is_terminal(v1::JobState state) {
  return state == v1::JOB_STATE_SUCCEEDED || state == v1::JOB_STATE_FAILED || state == v1::JOB_STATE_CANCELLED;
}

JobStore::JobStore(std::unique_ptr<sqlite::Database> db, const Clock& clock, IdGenerator& ids)
    : db_(std::move(db)), clock_(clock), ids_(ids) {}

absl::StatusOr<std::unique_ptr<JobStore>> JobStore::open(const std::filesystem::path& db_path, const Clock& clock,
                                                         IdGenerator& ids) {
  AR_ASSIGN_OR_RETURN(auto db, sqlite::Database::open(db_path.string()));
  std::unique_ptr<JobStore> store(new JobStore(std::move(db), clock, ids));
  AR_RETURN_IF_ERROR(store->create_schema());
  return store;
}

absl::Status JobStore::create_schema() {
  AR_RETURN_IF_ERROR(db_->exec("PRAGMA journal_mode=WAL"));
  AR_RETURN_IF_ERROR(db_->exec("PRAGMA synchronous=FULL"));
  AR_RETURN_IF_ERROR(db_->exec("PRAGMA foreign_keys=ON"));
  AR_ASSIGN_OR_RETURN(sqlite::Statement version, db_->prepare("PRAGMA user_version"));
  AR_ASSIGN_OR_RETURN(bool has_row, version.step());
  const std::int64_t current = has_row ? version.column_int(0) : 0;
  if (current > kSchemaVersion)
    return absl::FailedPreconditionError(
        absl::StrCat("database schema version ", current, " is newer than this server's (", kSchemaVersion, ")"));
  AR_RETURN_IF_ERROR(db_->exec(kSchema));
  return db_->exec(absl::StrCat("PRAGMA user_version=", kSchemaVersion));
}

void JobStore::set_listener(ChangeListener listener) { listener_ = std::move(listener); }

void JobStore::notify(const std::vector<std::string>& job_ids) {
  if (!listener_) return;
  for (const std::string& id : job_ids) listener_(id);
}

absl::StatusOr<std::optional<v1::Job>> JobStore::load_job(const std::string& job_id) {
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare(absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE id = ?")));
  q.bind(1, job_id);
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return std::optional<v1::Job>();
  v1::Job job = job_from_row(q);
  AR_ASSIGN_OR_RETURN(std::vector<v1::Artifact> artifacts, job_artifacts(job_id));
  for (auto& a : artifacts) *job.add_artifacts() = std::move(a);
  return std::optional<v1::Job>(std::move(job));
}

absl::StatusOr<v1::JobEvent> JobStore::append_event(const std::string& job_id, v1::JobEvent event) {
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT last_sequence FROM jobs WHERE id = ?"));
  q.bind(1, job_id);
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  const std::int64_t sequence = q.column_int(0) + 1;
  const std::int64_t now = unix_ms(clock_.now());
  event.set_job_id(job_id);
  event.set_sequence(static_cast<std::uint64_t>(sequence));
  event.set_time_unix_ms(now);
  AR_ASSIGN_OR_RETURN(sqlite::Statement insert,
                      db_->prepare("INSERT INTO events (job_id, sequence, time_ms, event) VALUES (?, ?, ?, ?)"));
  AR_RETURN_IF_ERROR(insert.bind(1, job_id).bind(2, sequence).bind(3, now).bind_blob(4, event.SerializeAsString()).run());
  AR_ASSIGN_OR_RETURN(sqlite::Statement update,
                      db_->prepare("UPDATE jobs SET last_sequence = ?, updated_ms = ? WHERE id = ?"));
  AR_RETURN_IF_ERROR(update.bind(1, sequence).bind(2, now).bind(3, job_id).run());
  return event;
}

absl::Status JobStore::set_state(const std::string& job_id, v1::JobState state, const std::string& error,
                                 bool clear_lease) {
  AR_ASSIGN_OR_RETURN(
      sqlite::Statement update,
      db_->prepare(clear_lease ? "UPDATE jobs SET state = ?, error = ?, updated_ms = ?, lease_id = NULL, "
                                 "lease_worker = NULL WHERE id = ?"
                               : "UPDATE jobs SET state = ?, error = ?, updated_ms = ? WHERE id = ?"));
  return update.bind(1, static_cast<std::int64_t>(state)).bind(2, error).bind(3, unix_ms(clock_.now())).bind(4, job_id).run();
}

namespace {

// A stored spec against a retried request (JobStore::submit).
bool same_request(const v1::JobSpec& stored, const v1::JobSpec& spec, const v1::JobSpec* requested) {
  using google::protobuf::util::MessageDifferencer;
  if (MessageDifferencer::Equals(stored, spec)) return true;
  if (requested == nullptr || !requested->has_batch_predict() || !stored.has_batch_predict()) return false;
  v1::JobSpec completed_by_server = stored;
  v1::BatchPredictJobSpec& b = *completed_by_server.mutable_batch_predict();
  if (requested->batch_predict().skeleton_model_id().empty()) b.clear_skeleton_model_id();
  if (requested->batch_predict().skin_model_id().empty()) b.clear_skin_model_id();
  return MessageDifferencer::Equals(completed_by_server, *requested);
}

}  // namespace

absl::StatusOr<SubmitResult> JobStore::submit(const std::string& idempotency_key, const v1::JobSpec& spec,
                                              int max_attempts, const v1::JobSpec* requested) {
  std::vector<std::string> changed;
  absl::StatusOr<SubmitResult> result = [&]() -> absl::StatusOr<SubmitResult> {
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(sqlite::Statement existing, db_->prepare("SELECT id FROM jobs WHERE idempotency_key = ?"));
    existing.bind(1, idempotency_key);
    AR_ASSIGN_OR_RETURN(bool found, existing.step());
    if (found) {
      AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(existing.column_text(0)));
      if (!job) return absl::InternalError("idempotency key names a missing job");
      if (!same_request(job->spec(), spec, requested))
        return absl::AlreadyExistsError(absl::StrCat("idempotency key '", idempotency_key, "' was used for job ",
                                                     job->id(), " with a different spec"));
      return SubmitResult{std::move(*job), false};
    }
    // Checked again here, under the lock: retention may have removed it since validation.
    if (const std::string dataset = dataset_of(spec); !dataset.empty()) {
      AR_ASSIGN_OR_RETURN(sqlite::Statement artifact, db_->prepare("SELECT 1 FROM artifacts WHERE id = ?"));
      artifact.bind(1, dataset);
      AR_ASSIGN_OR_RETURN(bool exists, artifact.step());
      if (!exists) return absl::NotFoundError(absl::StrCat("dataset '", dataset, "' was deleted"));
    }
    const std::string job_id = ids_.next("job");
    const std::int64_t now = unix_ms(clock_.now());
    AR_ASSIGN_OR_RETURN(sqlite::Statement insert,
                        db_->prepare("INSERT INTO jobs (id, kind, state, spec, idempotency_key, max_attempts, "
                                     "created_ms, updated_ms) VALUES (?, ?, ?, ?, ?, ?, ?, ?)"));
    AR_RETURN_IF_ERROR(insert.bind(1, job_id)
                           .bind(2, static_cast<std::int64_t>(kind_of(spec)))
                           .bind(3, static_cast<std::int64_t>(v1::JOB_STATE_QUEUED))
                           .bind_blob(4, spec.SerializeAsString())
                           .bind(5, idempotency_key)
                           .bind(6, static_cast<std::int64_t>(max_attempts))
                           .bind(7, now)
                           .bind(8, now)
                           .run());
    v1::JobEvent event;
    event.mutable_state()->set_state(v1::JOB_STATE_QUEUED);
    event.mutable_state()->set_message("accepted");
    AR_RETURN_IF_ERROR(append_event(job_id, std::move(event)).status());
    AR_RETURN_IF_ERROR(tx.commit());
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(job_id));
    changed.push_back(job_id);
    return SubmitResult{std::move(*job), true};
  }();
  if (result.ok()) notify(changed);
  return result;
}

absl::StatusOr<v1::Job> JobStore::get(const std::string& job_id) {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(job_id));
  if (!job) return absl::NotFoundError(absl::StrCat("job '", job_id, "' not found"));
  return std::move(*job);
}

absl::StatusOr<v1::ListJobsResponse> JobStore::list(v1::JobState state, int limit, const std::string& page_token,
                                                     std::size_t max_bytes, bool summary) {
  std::int64_t after_ms = 0;
  std::string after_id;
  if (!page_token.empty()) {
    std::vector<std::string> parts = absl::StrSplit(page_token, absl::MaxSplits('/', 1));
    if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], &after_ms))
      return absl::InvalidArgumentError("page_token: not a token from ListJobs");
    after_id = parts[1];
  }
  std::lock_guard lock(mu_);
  std::string sql = absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE 1");
  if (state != v1::JOB_STATE_UNSPECIFIED) sql += " AND state = ?1";
  if (!page_token.empty()) sql += " AND (created_ms, id) < (?2, ?3)";
  sql += " ORDER BY created_ms DESC, id DESC LIMIT ?4";
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare(sql));
  if (state != v1::JOB_STATE_UNSPECIFIED) q.bind(1, static_cast<std::int64_t>(state));
  if (!page_token.empty()) q.bind(2, after_ms).bind(3, after_id);
  q.bind(4, static_cast<std::int64_t>(limit) + 1);
  v1::ListJobsResponse response;
  std::size_t bytes = 0;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    v1::Job job = job_from_row(q);
    if (summary) {
      if (job.spec().has_train()) job.mutable_spec()->mutable_train()->clear_config_json();
    } else {
      AR_ASSIGN_OR_RETURN(std::vector<v1::Artifact> artifacts, job_artifacts(job.id()));
      for (auto& a : artifacts) *job.add_artifacts() = std::move(a);
    }
    const std::size_t size = job.ByteSizeLong();
    if (response.jobs_size() == limit || (response.jobs_size() > 0 && bytes + size > max_bytes)) {
      const v1::Job& last = response.jobs(response.jobs_size() - 1);
      response.set_next_page_token(absl::StrCat(last.created_unix_ms(), "/", last.id()));
      break;
    }
    bytes += size;
    *response.add_jobs() = std::move(job);
  }
  return response;
}

absl::StatusOr<v1::Job> JobStore::cancel(const std::string& job_id, const std::string& reason) {
  std::vector<std::string> changed;
  absl::StatusOr<v1::Job> result = [&]() -> absl::StatusOr<v1::Job> {
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(job_id));
    if (!job) return absl::NotFoundError(absl::StrCat("job '", job_id, "' not found"));
    if (job->state() == v1::JOB_STATE_QUEUED) {
      AR_RETURN_IF_ERROR(set_state(job_id, v1::JOB_STATE_CANCELLED, "", true));
      v1::JobEvent event;
      event.mutable_state()->set_state(v1::JOB_STATE_CANCELLED);
      event.mutable_state()->set_attempt(job->attempt());
      event.mutable_state()->set_message(reason);
      AR_RETURN_IF_ERROR(append_event(job_id, std::move(event)).status());
    } else if (job->state() == v1::JOB_STATE_RUNNING) {
      AR_ASSIGN_OR_RETURN(sqlite::Statement flag,
                          db_->prepare("UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND cancel_requested = 0"));
      AR_RETURN_IF_ERROR(flag.bind(1, job_id).run());
      if (db_->changes() > 0) {
        v1::JobEvent event;
        event.set_log(absl::StrCat("cancel requested: ", reason));
        AR_RETURN_IF_ERROR(append_event(job_id, std::move(event)).status());
      }
    } else {
      return std::move(*job);  // already ended: nothing to do
    }
    AR_RETURN_IF_ERROR(tx.commit());
    changed.push_back(job_id);
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> updated, load_job(job_id));
    return std::move(*updated);
  }();
  if (result.ok()) notify(changed);
  return result;
}

absl::StatusOr<std::vector<v1::JobEvent>> JobStore::events_after(const std::string& job_id,
                                                                 std::uint64_t after_sequence, int limit) {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare("SELECT event FROM events WHERE job_id = ? AND sequence > ? ORDER BY sequence "
                                   "LIMIT ?"));
  q.bind(1, job_id).bind(2, static_cast<std::int64_t>(after_sequence)).bind(3, static_cast<std::int64_t>(limit));
  std::vector<v1::JobEvent> events;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    v1::JobEvent event;
    if (!event.ParseFromString(q.column_blob(0))) return absl::DataLossError("unreadable event row");
    events.push_back(std::move(event));
  }
  return events;
}

absl::StatusOr<std::map<int, std::int64_t>> JobStore::count_by_state() {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state"));
  std::map<int, std::int64_t> counts;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    counts[static_cast<int>(q.column_int(0))] = q.column_int(1);
  }
  return counts;
}

}  // namespace autorig::server
