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
//   rigctl delete JOB                  an ended job, its events and artifacts (DeleteJob)
// `train` and `watch` exit 0 when the job succeeded, 8 when it failed or was cancelled.
#pragma once

#include "client/service_client.h"

#include <cstdint>
#include <string>
#include <vector>

namespace autorig::client {

// Follows a job to its end (events after `after`: a progress view, or JSON lines with
// `json`), prints the final job; the exit status of its terminal state (0, or 8).
int follow_job(ServiceClient& client, const std::string& job_id, std::uint64_t after, bool json,
               autorig::v1::Job* final_job = nullptr);

// "<prefix>" + 32 random hex digits: the key of a submit the user did not name.
std::string random_idempotency_key(const std::string& prefix);

// SubmitJob, retried while the server is UNAVAILABLE (up to 4 attempts): the idempotency key
// makes a retry of a submit that did reach the server return that same job.  Other errors
// throw CommandError through ServiceClient::check.
autorig::v1::SubmitJobResponse submit_job(ServiceClient& client, const autorig::v1::SubmitJobRequest& request);

int run_train(const std::vector<std::string>& args);
int run_watch(const std::vector<std::string>& args);
int run_jobs(const std::vector<std::string>& args);
int run_cancel(const std::vector<std::string>& args);
int run_delete(const std::vector<std::string>& args);

}  // namespace autorig::client
