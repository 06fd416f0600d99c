// Deleting what the server stores, on request and by policy:
//   delete_job / delete_artifact   the rows first (JobStore, one transaction), then the files
//   sweep()                        retention_age_ms, then retention_bytes (config.h)
//   collect_orphans()              at start: files in DATA/artifacts that no row records (a
//                                  crash between rename and insert, or between a row's
//                                  deletion and its file's)
//   admit_upload()                 the max_stored_bytes quota, before an upload's first byte
// A crash at any point leaves at worst an orphan file, never a row without its file.
// start() runs sweep() at once and then every retention_interval_ms on its own thread,
// until stop().
#pragma once

#include "server/artifact_files.h"
#include "server/clock.h"
#include "server/config.h"
#include "server/job_store.h"
#include "server/metrics.h"

#include <absl/status/statusor.h>

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

namespace autorig::server {

struct Removed {
  int jobs = 0;
  int artifacts = 0;
  std::uint64_t bytes = 0;
};

class Retention {
 public:
  Retention(JobStore& store, ArtifactFiles& files, const Clock& clock, const ServerConfig& config,
            ServerMetrics* metrics = nullptr);
  ~Retention();

  absl::StatusOr<Deletion> delete_job(const std::string& job_id);
  absl::StatusOr<Deletion> delete_artifact(const std::string& artifact_id);
  absl::StatusOr<Removed> sweep();
  absl::StatusOr<Removed> collect_orphans();
  // ResourceExhausted when `bytes` more would take the stored artifacts plus the uploads
  // in progress past max_stored_bytes.
  absl::Status admit_upload(std::uint64_t bytes);

  void start();
  void stop();

 private:
  // Removes the files of a committed deletion; a file that will not go is left to
  // collect_orphans (logged).
  void remove_files(const Deletion& deletion);
  absl::StatusOr<Deletion> delete_candidate(const RetentionCandidate& candidate);
  void record(const std::string& reason, const Removed& removed);

  JobStore& store_;
  ArtifactFiles& files_;
  const Clock& clock_;
  const ServerConfig& config_;
  ServerMetrics* metrics_;
  std::mutex mu_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace autorig::server
