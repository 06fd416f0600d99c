// JobStore: deleting jobs and artifacts, and what the retention policy may take.  Rows go
// first, in one transaction; the files after (retention.h), so a crash in between leaves
// only orphan files, which the next start removes.
#include "server/job_store.h"
#include "server/job_store_rows.h"
#include "server/status_macros.h"

#include <absl/strings/str_cat.h>

#include <algorithm>
#include <map>

namespace autorig::server {

std::string dataset_of(const v1::JobSpec& spec) {
  if (spec.has_train()) return spec.train().dataset_id();
  if (spec.has_batch_predict()) return spec.batch_predict().dataset_id();
  return "";
}

namespace {

// SQL lists of the stored states.
const std::string kEndedStates = absl::StrCat("(", v1::JOB_STATE_SUCCEEDED, ", ", v1::JOB_STATE_FAILED, ", ",
                                              v1::JOB_STATE_CANCELLED, ")");
const std::string kActiveStates = absl::StrCat("(", v1::JOB_STATE_QUEUED, ", ", v1::JOB_STATE_RUNNING, ")");

// What may not be deleted, read once per deletion or retention query: the models'
// checkpoints, and the queued or running jobs with the datasets they read.
struct Holders {
  std::map<std::string, std::string> model_of;    // artifact id → model id
  std::map<std::string, std::string> active;      // job id → state name
  std::map<std::string, std::string> reader_of;   // dataset id → job id
  // Why `a` may not be deleted; "" when it may.
  std::string of(const v1::Artifact& a) const {
    if (auto m = model_of.find(a.id()); m != model_of.end()) return absl::StrCat("model '", m->second, "' uses it");
    if (auto j = active.find(a.job_id()); j != active.end())
      return absl::StrCat("job ", j->first, ", which produced it, is ", j->second);
    if (auto r = reader_of.find(a.id()); r != reader_of.end())
      return absl::StrCat("job ", r->second, " (", active.at(r->second), ") reads it");
    return "";
  }
};

absl::StatusOr<Holders> read_holders(sqlite::Database& db) {
  Holders h;
  AR_ASSIGN_OR_RETURN(sqlite::Statement models, db.prepare("SELECT id, info FROM models"));
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, models.step());
    if (!row) break;
    v1::ModelInfo info;
    if (!info.ParseFromString(models.column_blob(1))) return absl::DataLossError("unreadable model row");
    if (!info.artifact_id().empty()) h.model_of[info.artifact_id()] = models.column_text(0);
  }
  AR_ASSIGN_OR_RETURN(sqlite::Statement active,
                      db.prepare(absl::StrCat("SELECT id, state, spec FROM jobs WHERE state IN ", kActiveStates)));
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, active.step());
    if (!row) break;
    const std::string job_id = active.column_text(0);
    h.active[job_id] = v1::JobState_Name(static_cast<v1::JobState>(active.column_int(1)));
    v1::JobSpec spec;
    if (!spec.ParseFromString(active.column_blob(2))) return absl::DataLossError("unreadable job spec");
    if (const std::string dataset = dataset_of(spec); !dataset.empty()) h.reader_of[dataset] = job_id;
  }
  return h;
}

}  // namespace

std::uint64_t Deletion::bytes() const {
  std::uint64_t total = 0;
  for (const v1::Artifact& a : deleted) total += a.bytes();
  return total;
}


absl::Status JobStore::delete_artifact_row(const std::string& artifact_id) {
  AR_ASSIGN_OR_RETURN(sqlite::Statement del, db_->prepare("DELETE FROM artifacts WHERE id = ?"));
  return del.bind(1, artifact_id).run();
}

absl::StatusOr<Deletion> JobStore::delete_job(const std::string& job_id) {
  absl::StatusOr<Deletion> result = [&]() -> absl::StatusOr<Deletion> {
    std::lock_guard lock(mu_);
    sqlite::Transaction tx(*db_);
    AR_RETURN_IF_ERROR(tx.begin());
    AR_ASSIGN_OR_RETURN(std::optional<v1::Job> job, load_job(job_id));
    if (!job) return absl::NotFoundError(absl::StrCat("job '", job_id, "' not found"));
    if (!is_terminal(job->state()))
      return absl::FailedPreconditionError(absl::StrCat("job ", job_id, " is ", v1::JobState_Name(job->state()),
                                                        ": cancel it (CancelJob) and delete it once it has ended"));
    AR_ASSIGN_OR_RETURN(const Holders holders, read_holders(*db_));
    AR_ASSIGN_OR_RETURN(std::vector<v1::Artifact> artifacts, job_artifacts(job_id));
    Deletion deletion;
    for (v1::Artifact& a : artifacts) {
      if (holders.model_of.count(a.id()) != 0) {
        deletion.kept.push_back(a.id());
        continue;
      }
      AR_RETURN_IF_ERROR(delete_artifact_row(a.id()));
      deletion.deleted.push_back(std::move(a));
    }
    AR_ASSIGN_OR_RETURN(sqlite::Statement events, db_->prepare("DELETE FROM events WHERE job_id = ?"));
    AR_RETURN_IF_ERROR(events.bind(1, job_id).run());
    AR_ASSIGN_OR_RETURN(sqlite::Statement row, db_->prepare("DELETE FROM jobs WHERE id = ?"));
    AR_RETURN_IF_ERROR(row.bind(1, job_id).run());
    AR_RETURN_IF_ERROR(tx.commit());
    return deletion;
  }();
  if (result.ok()) notify({job_id});
  return result;
}

absl::StatusOr<Deletion> JobStore::delete_artifact(const std::string& artifact_id) {
  std::lock_guard lock(mu_);
  sqlite::Transaction tx(*db_);
  AR_RETURN_IF_ERROR(tx.begin());
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare(absl::StrCat("SELECT ", rows::kArtifactColumns, " FROM artifacts WHERE id = ?")));
  q.bind(1, artifact_id);
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return absl::NotFoundError(absl::StrCat("artifact '", artifact_id, "' not found"));
  v1::Artifact artifact = rows::artifact_from_row(q);
  AR_ASSIGN_OR_RETURN(const Holders holders, read_holders(*db_));
  if (const std::string holder = holders.of(artifact); !holder.empty())
    return absl::FailedPreconditionError(absl::StrCat("artifact ", artifact_id, " is in use: ", holder));
  AR_RETURN_IF_ERROR(delete_artifact_row(artifact_id));
  AR_RETURN_IF_ERROR(tx.commit());
  Deletion deletion;
  deletion.deleted.push_back(std::move(artifact));
  return deletion;
}

absl::StatusOr<std::vector<RetentionCandidate>> JobStore::retention_candidates(std::int64_t before_ms, int limit) {
  std::lock_guard lock(mu_);
  std::vector<RetentionCandidate> candidates;
  AR_ASSIGN_OR_RETURN(sqlite::Statement jobs,
                      db_->prepare(absl::StrCat("SELECT id, updated_ms FROM jobs WHERE state IN ", kEndedStates,
                                                " AND updated_ms < ? ORDER BY updated_ms, id LIMIT ?")));
  jobs.bind(1, before_ms).bind(2, static_cast<std::int64_t>(limit));
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, jobs.step());
    if (!row) break;
    candidates.push_back({jobs.column_text(0), true, jobs.column_int(1)});
  }
  // Loose: uploads, and a deleted job's leftovers.  Models' checkpoints are filtered below,
  // so the query reads as many more rows as there are models.
  AR_ASSIGN_OR_RETURN(const Holders holders, read_holders(*db_));
  AR_ASSIGN_OR_RETURN(
      sqlite::Statement loose,
      db_->prepare(absl::StrCat("SELECT ", rows::kArtifactColumns,
                                " FROM artifacts WHERE created_ms < ? AND (job_id = '' OR job_id NOT IN "
                                "(SELECT id FROM jobs)) ORDER BY created_ms, id LIMIT ?")));
  loose.bind(1, before_ms).bind(2, static_cast<std::int64_t>(limit + holders.model_of.size()));
  std::vector<v1::Artifact> artifacts;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, loose.step());
    if (!row) break;
    artifacts.push_back(rows::artifact_from_row(loose));
  }
  for (const v1::Artifact& a : artifacts)
    if (holders.of(a).empty()) candidates.push_back({a.id(), false, a.created_unix_ms()});
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const RetentionCandidate& a, const RetentionCandidate& b) { return a.time_ms < b.time_ms; });
  if (candidates.size() > static_cast<std::size_t>(limit)) candidates.resize(static_cast<std::size_t>(limit));
  return candidates;
}

absl::StatusOr<std::uint64_t> JobStore::stored_bytes() {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT COALESCE(SUM(bytes), 0) FROM artifacts"));
  AR_ASSIGN_OR_RETURN(bool row, q.step());
  return row ? static_cast<std::uint64_t>(q.column_int(0)) : 0;
}

absl::StatusOr<std::vector<std::string>> JobStore::artifact_ids() {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT id FROM artifacts"));
  std::vector<std::string> ids;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    ids.push_back(q.column_text(0));
  }
  return ids;
}

}  // namespace autorig::server
