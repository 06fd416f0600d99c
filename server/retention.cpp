#include "server/retention.h"

#include "server/log_format.h"
#include "server/status_macros.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

#include <limits>
#include <optional>
#include <set>

namespace autorig::server {
namespace {

constexpr int kCandidatesPerQuery = 256;

}  // namespace

Retention::Retention(JobStore& store, ArtifactFiles& files, const Clock& clock, const ServerConfig& config,
                     ServerMetrics* metrics)
    : store_(store), files_(files), clock_(clock), config_(config), metrics_(metrics) {}

Retention::~Retention() { stop(); }

void Retention::remove_files(const Deletion& deletion) {
  for (const autorig::v1::Artifact& a : deletion.deleted) {
    if (absl::Status s = files_.remove(a.id()); !s.ok())
      spdlog::warn("event=artifact_file_kept artifact={} error=\"{}\"", a.id(), s.message());
  }
}

void Retention::record(const std::string& reason, const Removed& removed) {
  if (metrics_ == nullptr) return;
  metrics_->deleted(reason, removed.jobs, removed.artifacts, removed.bytes);
  if (absl::StatusOr<std::uint64_t> stored = store_.stored_bytes(); stored.ok()) metrics_->stored_bytes(*stored);
}

absl::StatusOr<Deletion> Retention::delete_job(const std::string& job_id) {
  AR_ASSIGN_OR_RETURN(Deletion deletion, store_.delete_job(job_id));
  remove_files(deletion);
  spdlog::info("event=job_deleted job={} artifacts={} kept={} bytes={}", job_id, deletion.deleted.size(),
               deletion.kept.size(), deletion.bytes());
  record("request", {1, static_cast<int>(deletion.deleted.size()), deletion.bytes()});
  return deletion;
}

absl::StatusOr<Deletion> Retention::delete_artifact(const std::string& artifact_id) {
  AR_ASSIGN_OR_RETURN(Deletion deletion, store_.delete_artifact(artifact_id));
  remove_files(deletion);
  spdlog::info("event=artifact_deleted artifact={} bytes={}", artifact_id, deletion.bytes());
  record("request", {0, 1, deletion.bytes()});
  return deletion;
}

absl::StatusOr<Deletion> Retention::delete_candidate(const RetentionCandidate& candidate) {
  absl::StatusOr<Deletion> deletion =
      candidate.is_job ? store_.delete_job(candidate.id) : store_.delete_artifact(candidate.id);
  if (deletion.ok()) remove_files(*deletion);
  return deletion;
}

absl::StatusOr<Removed> Retention::sweep() {
  Removed removed;
  // The bytes freed; nullopt when the candidate would not go.
  auto take = [&](const RetentionCandidate& c) -> std::optional<std::uint64_t> {
    absl::StatusOr<Deletion> d = delete_candidate(c);
    if (!d.ok()) {  // it became active or held since it was listed: keep it
      spdlog::info("event=retention_skipped id={} error=\"{}\"", c.id, d.status().message());
      return std::nullopt;
    }
    removed.jobs += c.is_job ? 1 : 0;
    removed.artifacts += static_cast<int>(d->deleted.size());
    removed.bytes += d->bytes();
    return d->bytes();
  };
  if (config_.retention_age_ms > 0) {
    const std::int64_t before = unix_ms(clock_.now()) - config_.retention_age_ms;
    for (;;) {
      AR_ASSIGN_OR_RETURN(std::vector<RetentionCandidate> old, store_.retention_candidates(before, kCandidatesPerQuery));
      const int taken_before = removed.jobs + removed.artifacts;
      for (const RetentionCandidate& c : old) take(c);
      if (static_cast<int>(old.size()) < kCandidatesPerQuery || removed.jobs + removed.artifacts == taken_before) break;
    }
  }
  if (config_.retention_bytes > 0) {
    AR_ASSIGN_OR_RETURN(std::uint64_t stored, store_.stored_bytes());
    const auto limit = static_cast<std::uint64_t>(config_.retention_bytes);
    // Deleted candidates leave the list by themselves; one that would not go stays in it, so
    // it is remembered and the next query reads that many more.
    std::set<std::string> kept;
    while (stored > limit) {
      AR_ASSIGN_OR_RETURN(std::vector<RetentionCandidate> oldest,
                          store_.retention_candidates(std::numeric_limits<std::int64_t>::max(),
                                                      kCandidatesPerQuery + static_cast<int>(kept.size())));
      bool progressed = false;
      for (const RetentionCandidate& c : oldest) {
        if (stored <= limit) break;
        if (kept.count(c.id) != 0) continue;
        progressed = true;
        if (const std::optional<std::uint64_t> freed = take(c); freed)
          stored -= std::min(stored, *freed);
        else
          kept.insert(c.id);
      }
      if (!progressed) break;  // what is left is held by models or active jobs
    }
  }
  if (removed.jobs + removed.artifacts > 0)
    spdlog::info("event=retention_done jobs={} artifacts={} bytes={}", removed.jobs, removed.artifacts, removed.bytes);
  record("retention", removed);
  return removed;
}

absl::StatusOr<Removed> Retention::collect_orphans() {
  AR_ASSIGN_OR_RETURN(std::vector<std::string> recorded, store_.artifact_ids());
  const std::set<std::string> known(recorded.begin(), recorded.end());
  AR_ASSIGN_OR_RETURN(std::vector<std::string> on_disk, files_.stored_ids());
  Removed removed;
  for (const std::string& id : on_disk) {
    if (known.count(id) != 0) continue;
    std::error_code ec;
    const std::uintmax_t bytes = std::filesystem::file_size(files_.path_of(id), ec);
    if (absl::Status s = files_.remove(id); !s.ok()) {
      spdlog::warn("event=orphan_kept artifact={} error=\"{}\"", id, s.message());
      continue;
    }
    ++removed.artifacts;
    removed.bytes += ec ? 0 : bytes;
  }
  const std::set<std::string> present(on_disk.begin(), on_disk.end());
  for (const std::string& id : recorded)
    if (present.count(id) == 0) spdlog::error("event=artifact_file_missing artifact={}", id);
  spdlog::info("event=orphans_collected artifacts={} bytes={}", removed.artifacts, removed.bytes);
  record("orphan", removed);
  return removed;
}

absl::Status Retention::admit_upload(std::uint64_t bytes) {
  if (config_.max_stored_bytes <= 0) return absl::OkStatus();
  AR_ASSIGN_OR_RETURN(std::uint64_t stored, store_.stored_bytes());
  const std::uint64_t reserved = files_.reserved_bytes();
  const auto quota = static_cast<std::uint64_t>(config_.max_stored_bytes);
  if (stored + reserved + bytes > quota)
    return absl::ResourceExhaustedError(absl::StrCat(
        "storing ", bytes, " more bytes would pass the quota of ", quota, " (max_stored_bytes): ", stored,
        " stored, ", reserved, " in uploads in progress; delete jobs or artifacts (DeleteJob, DeleteArtifact)"));
  return absl::OkStatus();
}

void Retention::start() {
  std::lock_guard lock(mu_);
  if (thread_.joinable()) return;
  stopping_ = false;
  thread_ = std::thread([this] {
    std::unique_lock held(mu_);
    while (!stopping_) {
      held.unlock();
      if (absl::StatusOr<Removed> r = sweep(); !r.ok())
        spdlog::error("event=retention_failed error=\"{}\"", r.status().message());
      held.lock();
      wake_.wait_for(held, std::chrono::milliseconds(config_.retention_interval_ms), [this] { return stopping_; });
    }
  });
}

void Retention::stop() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

}  // namespace autorig::server
