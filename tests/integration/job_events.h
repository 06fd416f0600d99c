// Helpers of the job tests: submit a small training job, read its events until a condition,
// follow it to the end.
#pragma once

#include "client/service_client.h"

#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace autorig::itest {

// A training job on the server's default data, small enough for two ranks on two cores:
// `steps` steps an epoch, a checkpoint every `checkpoint_every` steps.
autorig::v1::SubmitJobRequest small_training_job(const std::string& key, int epochs, int steps,
                                                 int checkpoint_every = 0);

std::string submit(client::ServiceClient& c, const autorig::v1::SubmitJobRequest& request);

// Events after `after` until `done(event)` is true (inclusive) or `timeout`; the stream is
// then dropped.  Fails the test on a non-OK status other than the deadline.
std::vector<autorig::v1::JobEvent> read_events_until(
    client::ServiceClient& c, const std::string& job, std::uint64_t after,
    const std::function<bool(const autorig::v1::JobEvent&)>& done, std::chrono::seconds timeout);

// Every event to the job's end (client::watch_job, reconnecting) and the final job.
std::vector<autorig::v1::JobEvent> follow_to_end(client::ServiceClient& c, const std::string& job,
                                                 autorig::v1::Job* final_job = nullptr, std::uint64_t after = 0);

autorig::v1::Job get_job(client::ServiceClient& c, const std::string& job);

bool is_state(const autorig::v1::JobEvent& e, autorig::v1::JobState s);

// Sequences are after+1, after+2, … without gaps or repeats.
::testing::AssertionResult contiguous(const std::vector<autorig::v1::JobEvent>& events, std::uint64_t after = 0);

}  // namespace autorig::itest
