// The worker pools the server knows: registered pools and when each was last heard from
// (Register, PullWork, Heartbeat, CompletePredict).  A pool silent for the lease timeout is
// dropped; a pool unknown after a server restart is adopted on its next call.
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "server/clock.h"
#include "server/ids.h"

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace autorig::server {

struct WorkerInfo {
  std::string id;
  std::string hostname;
  std::string version;
  std::uint32_t ranks = 0;
  std::uint32_t threads_per_rank = 0;
  TimePoint last_seen{};
};

struct WorkerCounts {
  std::int64_t workers = 0;
  std::int64_t ranks = 0;
};

class WorkerRegistry {
 public:
  WorkerRegistry(const Clock& clock, IdGenerator& ids, Duration timeout);

  WorkerInfo add(const autorig::v1::RegisterRequest& request);
  // Marks the pool alive; adopts an unknown id (true when it was unknown).
  bool touch(const std::string& worker_id);
  // Removes pools silent for the timeout and returns their ids.
  std::vector<std::string> expire();
  WorkerCounts counts() const;

 private:
  const Clock& clock_;
  IdGenerator& ids_;
  Duration timeout_;
  mutable std::mutex mu_;
  std::map<std::string, WorkerInfo> workers_;
};

}  // namespace autorig::server
