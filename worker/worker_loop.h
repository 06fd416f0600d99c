// The two loops of a pool.
//
// Rank 0 (Coordinator): Register, start the heartbeat thread, then long-poll PullWork
// (accept_jobs = true: a job runs on this thread, so no pull is outstanding while it runs)
// and hand each piece of work to all ranks as a Command.  A job lease runs on this thread:
// a train job in TrainRunner, a batch-prediction job in run_batch_predict (its chunks through
// compute_batch, like predict batches).  While a training job runs the pool takes no predict
// batches: every rank is inside the trainer's collectives, and a
// batch would have to wait for a step boundary on all of them (docs/worker.md).  The server
// therefore sends batches to other pools meanwhile, or queues them.
// Server unavailable → retried with exponential backoff (100 ms … 5 s); NOT_FOUND or
// FAILED_PRECONDITION on PullWork (the server forgot the pool) → Register again.
// stop (SIGTERM) → the outstanding PullWork is cancelled, the current batch completes or the
// current job stops at its next step, then kStop is broadcast and run() returns.
//
// Ranks > 0 (follow_commands): wait in the command broadcast and run what comes.
#pragma once

#include "core/train/communicator.h"
#include "worker/artifact_client.h"
#include "worker/batch_predict_job.h"
#include "worker/command.h"
#include "worker/lease_monitor.h"
#include "worker/model_cache.h"
#include "worker/predict_runner.h"
#include "worker/server_link.h"
#include "worker/train_runner.h"

#include <mutex>

namespace autorig::worker {

struct CoordinatorOptions {
  v1::RegisterRequest registration;  // hostname, ranks, threads_per_rank, version
  std::chrono::milliseconds pull_wait{20'000};
  std::chrono::milliseconds heartbeat_override{0};  // 0 = the server's interval
  std::chrono::milliseconds stall_timeout{600'000};  // a job silent this long gives its lease up (0 = never)
  BatchPredictOptions batch;  // cache_dir, limits; max_batch_size comes from Register
};

class Coordinator {
 public:
  Coordinator(train::Communicator& comm, ServerLink& link, PredictRunner& predict, TrainRunner& train,
              ModelResolver& resolver, ArtifactClient& artifacts, const StopFlag& stop, CoordinatorOptions options);

  // Returns the process exit code: 0 after a requested stop, 2 when the server refuses the
  // pool for good (UNAUTHENTICATED, INVALID_ARGUMENT on Register).
  int run();
  // From the signal thread, after stop.request(): ends the outstanding long poll.
  void cancel_pull();

 private:
  absl::Status register_pool();
  void serve_batch(const v1::PredictBatch& batch);
  // Load the batch's models on every rank if needed, broadcast kPredict, rig: rank 0 gets
  // every item's result (an error per item when the models cannot be had).  Predict batches
  // and the chunks of a batch-prediction job both come through here.
  v1::CompletePredictRequest compute_batch(const v1::PredictBatch& batch);
  void run_batch_job(const v1::JobLease& lease, JobContext& ctx);
  void broadcast(CommandKind kind, std::string payload);

  train::Communicator& comm_;
  ServerLink& link_;
  PredictRunner& predict_;
  TrainRunner& train_;
  ModelResolver& resolver_;
  ArtifactClient& artifacts_;
  const StopFlag& stop_;
  CoordinatorOptions options_;
  std::string worker_id_;
  std::uint64_t server_max_message_bytes_ = 0;  // from Register; 0 = our link's own limit
  std::unique_ptr<LeaseMonitor> monitor_;
  std::mutex pull_mu_;
  grpc::ClientContext* pull_context_ = nullptr;
};

void follow_commands(train::Communicator& comm, PredictRunner& predict, TrainRunner& train);

}  // namespace autorig::worker
