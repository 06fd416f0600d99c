// Pairs work with the worker pools that long-poll for it (PullWork), on one thread:
//   * predict batches from the PredictQueue (dynamic batching, deadlines, full queue),
//   * job leases from the LeaseManager (for pulls with accept_jobs),
//   * empty answers for pulls whose wait_ms ran out,
// and sweeps lost leases and silent pools (whose in-flight batches go back to the queue).
// Every answer to gRPC is sent after the dispatcher's lock is released.
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "server/clock.h"
#include "server/config.h"
#include "server/ids.h"
#include "server/lease_manager.h"
#include "server/metrics.h"
#include "server/model_catalog.h"
#include "server/predict_queue.h"
#include "server/worker_registry.h"

#include <absl/status/status.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace autorig::server {

// A PullWork call waiting for work; complete() answers it once.
struct PendingPull {
  using Reply = std::function<void(autorig::v1::PullWorkResponse&&)>;
  std::string worker_id;
  bool accept_jobs = false;
  TimePoint deadline{};
  Reply reply;

  bool done() const { return done_.load(std::memory_order_acquire); }
  bool complete(autorig::v1::PullWorkResponse&& response) {
    if (done_.exchange(true, std::memory_order_acq_rel)) return false;
    if (reply) reply(std::move(response));
    return true;
  }
  // Takes the right to answer without a response (the call was cancelled).
  bool claim() { return !done_.exchange(true, std::memory_order_acq_rel); }

 private:
  std::atomic<bool> done_{false};
};

class WorkDispatcher {
 public:
  WorkDispatcher(const ServerConfig& config, const Clock& clock, IdGenerator& ids, LeaseManager& leases,
                 WorkerRegistry& workers, ModelCatalog& catalog, ServerMetrics* metrics);
  ~WorkDispatcher();

  void start();
  // Answers every waiting pull (empty) and queued predict (UNAVAILABLE) and joins the thread.
  void stop();

  // Queues an admitted predict (p->enqueued and p->deadline set); ResourceExhausted when
  // the queue is full, Unavailable while draining.
  absl::Status submit(std::shared_ptr<PendingPredict> p);
  void add_pull(std::shared_ptr<PendingPull> pull);
  // A worker's answer to a batch, possibly for part of its items (the rest stay in flight);
  // NotFound for an unknown (or fully expired) batch.
  absl::Status complete(const autorig::v1::CompletePredictRequest& request);
  // A job was queued or requeued: pulls that accept jobs may get it.
  void jobs_changed();

  // Refuse new predicts; wait until queued and in-flight predicts are answered or the
  // timeout passes; true when drained.
  bool drain(Duration timeout);
  std::size_t queued() const;
  std::size_t in_flight() const;

 private:
  struct InFlightBatch {
    std::string worker_id;
    std::vector<std::shared_ptr<PendingPredict>> items;  // not yet answered
    ServingModels models;
    std::uint32_t size = 0;  // items when dispatched
  };

  void run();
  // One pass under the lock; returns the gRPC answers to send after unlocking and the
  // time of the next event.
  TimePoint step(std::vector<std::function<void()>>& actions);
  bool assign_batch(const std::shared_ptr<PendingPull>& pull, TimePoint now,
                    std::vector<std::function<void()>>& actions);

  const ServerConfig& config_;
  const Clock& clock_;
  IdGenerator& ids_;
  LeaseManager& leases_;
  WorkerRegistry& workers_;
  ModelCatalog& catalog_;
  ServerMetrics* metrics_;

  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::condition_variable drained_;
  PredictQueue queue_;
  std::deque<std::shared_ptr<PendingPull>> pulls_;
  std::map<std::string, InFlightBatch> in_flight_;
  std::atomic<bool> jobs_maybe_queued_{true};  // checked against the store on the next pull
  std::atomic<bool> wake_pending_{false};
  bool draining_ = false;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace autorig::server
