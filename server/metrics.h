// The Prometheus series of rig-server (docs/server.md lists them), on one registry that
// server.cpp exposes over HTTP (prometheus::Exposer).  All names: autorig_ prefix, base
// units, _total counters.  Thread-safe.
#pragma once

#include "autorig/v1/rig_service.pb.h"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace autorig::server {

class ServerMetrics {
 public:
  ServerMetrics();

  std::shared_ptr<prometheus::Registry> registry() const { return registry_; }

  // One finished RPC: method "autorig.v1.RigService/Predict", code "OK", "INVALID_ARGUMENT", …
  void rpc_finished(const std::string& method, const std::string& code, double seconds);

  void queue_depth(std::int64_t depth);
  void queue_wait(double seconds);
  void batch_dispatched(std::size_t size);
  void workers(std::int64_t workers, std::int64_t ranks);
  void jobs_by_state(const std::map<int, std::int64_t>& counts);
  void job_progress(const std::string& job_id, const autorig::v1::Progress& progress);
  void job_stopped(const std::string& job_id);  // removes the job's progress series
  void checkpoint_written();
  void uploaded(std::uint64_t bytes);
  void downloaded(std::uint64_t bytes);
  void lease_lost();
  // Deleted by "request" (DeleteJob / DeleteArtifact), "retention" or "orphan" (at start).
  void deleted(const std::string& reason, int jobs, int artifacts, std::uint64_t bytes);
  void stored_bytes(std::uint64_t bytes);

 private:
  struct JobSeries {
    prometheus::Gauge* epoch = nullptr;
    prometheus::Gauge* step = nullptr;
    prometheus::Gauge* progress = nullptr;
    std::map<std::string, prometheus::Gauge*> metrics;
  };

  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Counter>& requests_;
  prometheus::Family<prometheus::Histogram>& latency_;
  prometheus::Gauge& queue_depth_;
  prometheus::Histogram& queue_wait_;
  prometheus::Histogram& batch_size_;
  prometheus::Gauge& workers_;
  prometheus::Gauge& ranks_;
  prometheus::Family<prometheus::Gauge>& jobs_;
  prometheus::Family<prometheus::Gauge>& job_epoch_;
  prometheus::Family<prometheus::Gauge>& job_step_;
  prometheus::Family<prometheus::Gauge>& job_progress_;
  prometheus::Family<prometheus::Gauge>& job_metric_;
  prometheus::Counter& checkpoints_;
  prometheus::Counter& uploaded_;
  prometheus::Counter& downloaded_;
  prometheus::Counter& leases_lost_;
  prometheus::Family<prometheus::Counter>& deleted_jobs_;
  prometheus::Family<prometheus::Counter>& deleted_artifacts_;
  prometheus::Family<prometheus::Counter>& deleted_bytes_;
  prometheus::Gauge& stored_bytes_;

  std::mutex mu_;
  std::map<std::string, JobSeries> job_series_;
};

}  // namespace autorig::server
