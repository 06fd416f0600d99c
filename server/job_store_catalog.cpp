// JobStore: artifacts, models and the serving pair.
#include "server/job_store.h"
#include "server/job_store_rows.h"

#include "server/status_macros.h"

#include <absl/strings/str_cat.h>

namespace autorig::server {
using rows::artifact_from_row;
using rows::kArtifactColumns;

absl::StatusOr<std::vector<v1::Artifact>> JobStore::job_artifacts(const std::string& job_id) {
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare(absl::StrCat("SELECT ", kArtifactColumns,
                                                " FROM artifacts WHERE job_id = ? ORDER BY created_ms, rowid")));
  q.bind(1, job_id);
  std::vector<v1::Artifact> artifacts;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    artifacts.push_back(artifact_from_row(q));
  }
  return artifacts;
}

absl::Status JobStore::add_artifact(v1::Artifact artifact) {
  std::lock_guard lock(mu_);
  if (artifact.created_unix_ms() == 0) artifact.set_created_unix_ms(unix_ms(clock_.now()));
  AR_ASSIGN_OR_RETURN(sqlite::Statement insert,
                      db_->prepare("INSERT INTO artifacts (id, kind, name, job_id, bytes, sha256, created_ms) VALUES "
                                   "(?, ?, ?, ?, ?, ?, ?)"));
  return insert.bind(1, artifact.id())
      .bind(2, artifact.kind())
      .bind(3, artifact.name())
      .bind(4, artifact.job_id())
      .bind(5, static_cast<std::int64_t>(artifact.bytes()))
      .bind(6, artifact.sha256())
      .bind(7, artifact.created_unix_ms())
      .run();
}

absl::StatusOr<v1::Artifact> JobStore::artifact(const std::string& artifact_id) {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare(absl::StrCat("SELECT ", kArtifactColumns, " FROM artifacts WHERE id = ?")));
  q.bind(1, artifact_id);
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return absl::NotFoundError(absl::StrCat("artifact '", artifact_id, "' not found"));
  return artifact_from_row(q);
}

absl::StatusOr<std::optional<v1::Artifact>> JobStore::find_artifact(const std::string& kind, const std::string& name,
                                                                    const std::string& sha256) {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q,
                      db_->prepare(absl::StrCat("SELECT ", kArtifactColumns,
                                                " FROM artifacts WHERE kind = ? AND name = ? AND sha256 = ? LIMIT 1")));
  q.bind(1, kind).bind(2, name).bind(3, sha256);
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return std::optional<v1::Artifact>();
  return std::optional<v1::Artifact>(artifact_from_row(q));
}

absl::Status JobStore::put_model(const v1::ModelInfo& model) {
  std::lock_guard lock(mu_);
  v1::ModelInfo stored = model;
  stored.clear_serving();  // derived from the serving table
  AR_ASSIGN_OR_RETURN(sqlite::Statement insert,
                      db_->prepare("INSERT OR REPLACE INTO models (id, info, created_ms) VALUES (?, ?, ?)"));
  return insert.bind(1, model.id()).bind_blob(2, stored.SerializeAsString()).bind(3, model.created_unix_ms()).run();
}

absl::StatusOr<std::vector<v1::ModelInfo>> JobStore::models() {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT info FROM models ORDER BY created_ms, id"));
  std::vector<v1::ModelInfo> models;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    v1::ModelInfo info;
    if (!info.ParseFromString(q.column_blob(0))) return absl::DataLossError("unreadable model row");
    models.push_back(std::move(info));
  }
  return models;
}

absl::StatusOr<std::optional<v1::ModelInfo>> JobStore::model(const std::string& model_id) {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT info FROM models WHERE id = ?"));
  q.bind(1, model_id);
  AR_ASSIGN_OR_RETURN(bool found, q.step());
  if (!found) return std::optional<v1::ModelInfo>();
  v1::ModelInfo info;
  if (!info.ParseFromString(q.column_blob(0))) return absl::DataLossError("unreadable model row");
  return std::optional<v1::ModelInfo>(std::move(info));
}

absl::StatusOr<std::pair<std::string, std::string>> JobStore::serving() {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(sqlite::Statement q, db_->prepare("SELECT kind, model_id FROM serving"));
  std::pair<std::string, std::string> ids;
  for (;;) {
    AR_ASSIGN_OR_RETURN(bool row, q.step());
    if (!row) break;
    (q.column_text(0) == "skeleton" ? ids.first : ids.second) = q.column_text(1);
  }
  return ids;
}

absl::Status JobStore::set_serving(const std::string& skeleton_model_id, const std::string& skin_model_id) {
  std::lock_guard lock(mu_);
  sqlite::Transaction tx(*db_);
  AR_RETURN_IF_ERROR(tx.begin());
  for (const auto& [kind, id] : {std::pair{"skeleton", &skeleton_model_id}, std::pair{"skin", &skin_model_id}}) {
    if (id->empty()) continue;
    AR_ASSIGN_OR_RETURN(sqlite::Statement upsert,
                        db_->prepare("INSERT OR REPLACE INTO serving (kind, model_id) VALUES (?, ?)"));
    AR_RETURN_IF_ERROR(upsert.bind(1, std::string_view(kind)).bind(2, *id).run());
  }
  return tx.commit();
}

}  // namespace autorig::server
