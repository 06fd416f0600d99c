// Jobs on rig-server:
//   rigctl train --model M [--dataset PATH|ARTIFACT] [--epochs N] [--batch-size B] [--lr X]
//                [--seed S] [--checkpoint-every STEPS] [--config FILE.json]
//                [--idempotency-key K] [--detach]
//       SubmitJob of a training job (a local --dataset file is uploaded first), then a live
//       progress bar from WatchJob until it ends (--detach: print the job id and return).
//       Without --idempotency-key one is generated, so a retried submit is the same job.
//   rigctl watch JOB [--after SEQ]     follow a job's events (reconnects with the last sequence)
//   rigctl jobs [JOB] [--state S] [--limit N] [--all]   list jobs (newest first), or one job
//   rigctl cancel JOB
// `train` and `watch` exit 0 when the job succeeded, 8 when it failed or was cancelled.
#pragma once

#include <string>
#include <vector>

namespace autorig::client {

int run_train(const std::vector<std::string>& args);
int run_watch(const std::vector<std::string>& args);
int run_jobs(const std::vector<std::string>& args);
int run_cancel(const std::vector<std::string>& args);

}  // namespace autorig::client
