#include "server/metrics.h"

#include <prometheus/counter.h>

#include <algorithm>

namespace autorig::server {
namespace pm = prometheus;
namespace {

pm::Histogram::BucketBoundaries latency_buckets() {
  return {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60};
}

pm::Histogram::BucketBoundaries batch_buckets() { return {1, 2, 4, 8, 16, 32, 64, 128}; }

}  // namespace

ServerMetrics::ServerMetrics()
    : registry_(std::make_shared<pm::Registry>()),
      requests_(pm::BuildCounter()
                    .Name("autorig_grpc_requests_total")
                    .Help("gRPC calls finished, by method and status code")
                    .Register(*registry_)),
      latency_(pm::BuildHistogram()
                   .Name("autorig_grpc_request_duration_seconds")
                   .Help("gRPC call latency from receipt to status, by method")
                   .Register(*registry_)),
      queue_depth_(pm::BuildGauge()
                       .Name("autorig_predict_queue_depth")
                       .Help("Predict requests waiting for a batch")
                       .Register(*registry_)
                       .Add({})),
      queue_wait_(pm::BuildHistogram()
                      .Name("autorig_predict_queue_wait_seconds")
                      .Help("time a Predict request waited from admission to dispatch")
                      .Register(*registry_)
                      .Add({}, latency_buckets())),
      batch_size_(pm::BuildHistogram()
                      .Name("autorig_predict_batch_size")
                      .Help("requests per dispatched predict batch")
                      .Register(*registry_)
                      .Add({}, batch_buckets())),
      workers_(pm::BuildGauge()
                   .Name("autorig_workers_connected")
                   .Help("worker pools heard from within the lease timeout")
                   .Register(*registry_)
                   .Add({})),
      ranks_(pm::BuildGauge()
                 .Name("autorig_worker_ranks_connected")
                 .Help("MPI ranks of the connected worker pools")
                 .Register(*registry_)
                 .Add({})),
      jobs_(pm::BuildGauge().Name("autorig_jobs").Help("jobs by state").Register(*registry_)),
      job_epoch_(pm::BuildGauge().Name("autorig_job_epoch").Help("current epoch of a running job").Register(*registry_)),
      job_step_(pm::BuildGauge().Name("autorig_job_step").Help("current global step of a running job").Register(*registry_)),
      job_progress_(pm::BuildGauge()
                        .Name("autorig_job_progress_ratio")
                        .Help("step / steps of a running job (0..1)")
                        .Register(*registry_)),
      job_metric_(pm::BuildGauge()
                      .Name("autorig_job_metric")
                      .Help("latest training metric of a running job, by name")
                      .Register(*registry_)),
      checkpoints_(pm::BuildCounter()
                       .Name("autorig_checkpoints_written_total")
                       .Help("checkpoint artifacts stored")
                       .Register(*registry_)
                       .Add({})),
      uploaded_(pm::BuildCounter()
                    .Name("autorig_uploaded_bytes_total")
                    .Help("bytes received in dataset and job artifact uploads")
                    .Register(*registry_)
                    .Add({})),
      downloaded_(pm::BuildCounter()
                      .Name("autorig_downloaded_bytes_total")
                      .Help("artifact bytes sent by DownloadArtifact and FetchArtifact")
                      .Register(*registry_)
                      .Add({})),
      leases_lost_(pm::BuildCounter()
                       .Name("autorig_job_leases_lost_total")
                       .Help("job leases lost to missing heartbeats")
                       .Register(*registry_)
                       .Add({})),
      deleted_jobs_(pm::BuildCounter()
                        .Name("autorig_deleted_jobs_total")
                        .Help("jobs deleted, by reason (request, retention)")
                        .Register(*registry_)),
      deleted_artifacts_(pm::BuildCounter()
                             .Name("autorig_deleted_artifacts_total")
                             .Help("artifact files deleted, by reason (request, retention, orphan)")
                             .Register(*registry_)),
      deleted_bytes_(pm::BuildCounter()
                         .Name("autorig_deleted_artifact_bytes_total")
                         .Help("bytes of the artifact files deleted, by reason")
                         .Register(*registry_)),
      stored_bytes_(pm::BuildGauge()
                        .Name("autorig_stored_artifact_bytes")
                        .Help("bytes of all recorded artifacts, after the last retention run")
                        .Register(*registry_)
                        .Add({})) {
  for (int state = autorig::v1::JOB_STATE_QUEUED; state <= autorig::v1::JOB_STATE_CANCELLED; ++state)
    jobs_.Add({{"state", autorig::v1::JobState_Name(static_cast<autorig::v1::JobState>(state))}}).Set(0);
}

void ServerMetrics::rpc_finished(const std::string& method, const std::string& code, double seconds) {
  requests_.Add({{"method", method}, {"code", code}}).Increment();
  latency_.Add({{"method", method}}, latency_buckets()).Observe(seconds);
}

void ServerMetrics::queue_depth(std::int64_t depth) { queue_depth_.Set(static_cast<double>(depth)); }
void ServerMetrics::queue_wait(double seconds) { queue_wait_.Observe(seconds); }
void ServerMetrics::batch_dispatched(std::size_t size) { batch_size_.Observe(static_cast<double>(size)); }

void ServerMetrics::workers(std::int64_t workers, std::int64_t ranks) {
  workers_.Set(static_cast<double>(workers));
  ranks_.Set(static_cast<double>(ranks));
}

void ServerMetrics::jobs_by_state(const std::map<int, std::int64_t>& counts) {
  for (int state = autorig::v1::JOB_STATE_QUEUED; state <= autorig::v1::JOB_STATE_CANCELLED; ++state) {
    const auto it = counts.find(state);
    jobs_.Add({{"state", autorig::v1::JobState_Name(static_cast<autorig::v1::JobState>(state))}})
        .Set(it == counts.end() ? 0.0 : static_cast<double>(it->second));
  }
}

void ServerMetrics::job_progress(const std::string& job_id, const autorig::v1::Progress& progress) {
  std::lock_guard lock(mu_);
  JobSeries& s = job_series_[job_id];
  const pm::Labels labels{{"job_id", job_id}};
  if (s.epoch == nullptr) {
    s.epoch = &job_epoch_.Add(labels);
    s.step = &job_step_.Add(labels);
    s.progress = &job_progress_.Add(labels);
  }
  s.epoch->Set(static_cast<double>(progress.epoch()));
  s.step->Set(static_cast<double>(progress.step()));
  s.progress->Set(progress.steps() > 0 ? std::clamp(static_cast<double>(progress.step()) / progress.steps(), 0.0, 1.0)
                                       : 0.0);
  for (const auto& [name, value] : progress.metrics()) {
    pm::Gauge*& g = s.metrics[name];
    if (g == nullptr) g = &job_metric_.Add({{"job_id", job_id}, {"name", name}});
    g->Set(value);
  }
}

void ServerMetrics::job_stopped(const std::string& job_id) {
  std::lock_guard lock(mu_);
  auto it = job_series_.find(job_id);
  if (it == job_series_.end()) return;
  JobSeries& s = it->second;
  job_epoch_.Remove(s.epoch);
  job_step_.Remove(s.step);
  job_progress_.Remove(s.progress);
  for (auto& [name, g] : s.metrics) job_metric_.Remove(g);
  job_series_.erase(it);
}

void ServerMetrics::checkpoint_written() { checkpoints_.Increment(); }
void ServerMetrics::uploaded(std::uint64_t bytes) { uploaded_.Increment(static_cast<double>(bytes)); }
void ServerMetrics::downloaded(std::uint64_t bytes) { downloaded_.Increment(static_cast<double>(bytes)); }
void ServerMetrics::lease_lost() { leases_lost_.Increment(); }

void ServerMetrics::deleted(const std::string& reason, int jobs, int artifacts, std::uint64_t bytes) {
  const pm::Labels labels{{"reason", reason}};
  deleted_jobs_.Add(labels).Increment(jobs);
  deleted_artifacts_.Add(labels).Increment(artifacts);
  deleted_bytes_.Add(labels).Increment(static_cast<double>(bytes));
}

void ServerMetrics::stored_bytes(std::uint64_t bytes) { stored_bytes_.Set(static_cast<double>(bytes)); }

}  // namespace autorig::server
