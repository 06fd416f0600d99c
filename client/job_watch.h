// Following a job: WatchJob with reconnection, and how its events are shown.
#pragma once

#include "client/service_client.h"

#include <cstdint>
#include <functional>
#include <string>

namespace autorig::client {

struct WatchOptions {
  std::uint64_t after_sequence = 0;  // events with a larger sequence are delivered
  // A broken stream (UNAVAILABLE, a reset, the server restarting) is reopened after the last
  // sequence seen, with backoff, for at most this long without any progress.
  double reconnect_for_seconds = 120;
};

struct WatchOutcome {
  autorig::v1::Job job;             // GetJob after the stream ended: a terminal state
  std::uint64_t last_sequence = 0;  // of the last event delivered
  int reconnects = 0;
  std::uint64_t gaps = 0;           // sequences missing between delivered events (0 by contract)
};

// Delivers every event of `job_id` after options.after_sequence, in order and exactly once
// across reconnects, until the job reaches a terminal state.  Throws RpcError for a
// non-retryable status (NOT_FOUND, UNAUTHENTICATED, …) or when reconnecting gives up.
WatchOutcome watch_job(ServiceClient& client, const std::string& job_id, const WatchOptions& options,
                       const std::function<void(const autorig::v1::JobEvent&)>& on_event);

// "queued", "running", "succeeded", … and back ("" / unknown → UNSPECIFIED, false).
std::string state_name(autorig::v1::JobState state);
bool parse_state(const std::string& name, autorig::v1::JobState* state);
bool terminal(autorig::v1::JobState state);

// Proto → one line of JSON with the proto's field names.
std::string to_json_line(const google::protobuf::Message& message);

// Human view of a job's events: state changes, epochs, checkpoints and results as lines on
// stdout; step metrics as a progress bar redrawn on stderr when it is a terminal.
class ProgressView {
 public:
  explicit ProgressView(const autorig::v1::Job& job);
  void on_event(const autorig::v1::JobEvent& event);
  void finish();  // ends a progress bar line

 private:
  void draw_bar(std::int64_t epoch, std::int64_t step, const google::protobuf::Map<std::string, double>& values);
  void clear_bar();
  std::int64_t epochs_ = 0, steps_ = 0;
  bool tty_ = false, bar_shown_ = false;
};

}  // namespace autorig::client
