// A Predict call between admission and its answer.  Shared by the gRPC reactor, the queue
// and the in-flight batch table; whoever calls complete() first answers the call, every
// later complete() is a no-op (cancel, deadline and the worker's result may race).
#pragma once

#include "autorig/v1/rig_service.pb.h"
#include "autorig/v1/worker_service.pb.h"
#include "server/clock.h"

#include <grpcpp/support/status.h>

#include <atomic>
#include <functional>
#include <string>
#include <utility>

namespace autorig::server {

struct PendingPredict {
  using Reply = std::function<void(const grpc::Status&, autorig::v1::PredictResponse&&)>;

  autorig::v1::PredictItem item;       // validated mesh, joints, options
  std::vector<std::string> warnings;   // from decoding
  TimePoint received{};                // server receive
  TimePoint enqueued{};                // decoded and queued
  TimePoint deadline{TimePoint::max()};
  TimePoint dispatched{};              // handed to a worker
  double decode_seconds = 0;
  Reply reply;

  bool done() const { return done_.load(std::memory_order_acquire); }
  // Answers the call once; false when it was already answered.
  bool complete(const grpc::Status& status, autorig::v1::PredictResponse&& response = {}) {
    if (done_.exchange(true, std::memory_order_acq_rel)) return false;
    if (reply) reply(status, std::move(response));
    return true;
  }

 private:
  std::atomic<bool> done_{false};
};

}  // namespace autorig::server
