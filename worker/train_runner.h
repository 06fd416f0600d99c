// The training path of every rank (Command kTrain), and rank 0's handling of a JobLease.
//
// Rank 0, on a lease (nothing is broadcast until the job is ready to run):
//   1. fetches the dataset artifact and unpacks it under <cache>/datasets/<sha256>
//      (empty dataset_id: the --default-data directory), fetches the resume checkpoint,
//      builds and validates the trainer JSON; a failure here is FinishJob(FAILED);
//   2. broadcasts kTrain with the plan (JSON: job, lease, config, dataset key, resume);
// then every rank, collectively:
//   3. stages the dataset: a rank without <cache>/datasets/<sha256>/.complete (another host,
//      another cache dir) says so, and rank 0 broadcasts the archive once to those that need it;
//   4. agrees: each rank's staging error is gathered, rank 0 broadcasts the verdict;
//   5. runs train::run_training with the MpiCommunicator and the rank's thread pool
//      (rank 0 with the JobObserver);
//   6. agrees on the outcome, and rank 0 finishes the job:
//        completed          → FinishJob(SUCCEEDED, model_name, model_artifact_id = best
//                             checkpoint, or the last one without validation)
//        stopped, cancelled → FinishJob(CANCELLED)
//        stopped, shutdown  → nothing: the lease runs out and the job resumes elsewhere
//                             from the checkpoint just uploaded
//        lease lost         → nothing (a newer attempt owns the job)
//        error              → FinishJob(FAILED, error)
#pragma once

#include "core/mesh/asset.h"
#include "core/nn/thread_pool.h"
#include "core/train/communicator.h"
#include "worker/artifact_client.h"
#include "worker/job_observer.h"
#include "worker/lease_monitor.h"
#include "worker/train_job.h"

#include <nlohmann/json.hpp>

#include <string>

namespace autorig::worker {

struct TrainRunnerOptions {
  std::string cache_dir;     // datasets/, jobs/ under it
  std::string default_data;  // the server's default data: a directory on every rank
  UnpackLimits unpack;
  mesh::ImportLimits import;  // how the dataset's files are read (train::TrainEnvironment::import)
};

// Rank 0's connection for a job: artifacts, the job calls, the lease flags, shutdown.
struct JobContext {
  ArtifactClient* artifacts = nullptr;
  JobSink* sink = nullptr;
  LeaseMonitor* lease = nullptr;
  const StopFlag* shutdown = nullptr;
  std::function<absl::Status(const v1::FinishJobRequest&)> finish;
};

// Every rank's error, gathered; rank 0 broadcasts the first ("rank r: …") to all, "" = ok.
std::string agree_on_error(train::Communicator& comm, const std::string& my_error);

class TrainRunner {
 public:
  TrainRunner(train::Communicator& comm, nn::ThreadPool* pool, TrainRunnerOptions options)
      : comm_(comm), pool_(pool), options_(std::move(options)) {}

  // Rank 0: the whole lease, through FinishJob (or silence, see above).
  void run_lease(const v1::JobLease& lease, JobContext& context);
  // Ranks > 0: after a kTrain command.
  void follow(const std::string& plan_json);

 private:
  struct Outcome {
    std::string error;  // agreed
    train::TrainResult result;
  };
  // Steps 3–6 on every rank; `archive` is rank 0's dataset file (empty for a directory).
  Outcome collective(const nlohmann::json& plan, const std::string& archive, train::TrainObserver* observer);
  std::string stage_dataset(const nlohmann::json& plan, const std::string& archive, std::string* data_dir);

  train::Communicator& comm_;
  nn::ThreadPool* pool_;
  TrainRunnerOptions options_;
};

}  // namespace autorig::worker
