// WatchJob: stored events after `after_sequence`, then live ones as the hub announces
// them, one write at a time; ends with OK once the job has ended and its last event is
// sent.  Events are always read back from the store after the last sequence sent, so a
// notification that arrives mid-write is never lost and the stream never has a gap.
// A stream older than max_watch_ms ends UNAVAILABLE, like one cut by a shutdown: the client
// resumes with after_sequence.
#pragma once

#include "autorig/v1/rig_service.grpc.pb.h"
#include "server/event_hub.h"
#include "server/service_context.h"

#include <deque>
#include <mutex>
#include <optional>
#include <string>

namespace autorig::server {

class WatchJobReactor final : public grpc::ServerWriteReactor<autorig::v1::JobEvent>, public JobSubscriber {
 public:
  // `peer`: the caller's peer_host() (event_hub.h), what the per-peer limit counts.
  WatchJobReactor(ServiceContext ctx, std::string job_id, std::string peer, std::uint64_t after_sequence);
  // Subscribes and sends the backlog; NOT_FOUND for an unknown job.
  void start();

  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;
  void on_job_changed() override { pump(); }
  void on_shutdown() override;

 private:
  void pump();
  void finish(const grpc::Status& status);

  ServiceContext ctx_;
  const std::string job_id_;
  const std::string peer_;
  std::mutex mu_;
  std::uint64_t last_sent_;
  std::deque<autorig::v1::JobEvent> buffer_;
  autorig::v1::JobEvent current_;
  bool writing_ = false;
  StreamTimer::Id max_age_timer_ = 0;
  bool finished_ = false;
  std::optional<grpc::Status> finish_after_write_;
  bool subscribed_ = false;
};

}  // namespace autorig::server
