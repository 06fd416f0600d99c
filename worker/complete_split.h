// A batch's answer cut to the server's message limit.  The server takes a batch's results
// in several CompletePredict calls (each item once), so a batch whose answers together
// exceed the limit goes in parts; an item whose answer alone exceeds it (a 1M-vertex mesh
// with skin_top_k 22, a large return_glb) gets RESOURCE_EXHAUSTED with the reason instead,
// and the rest of the batch is still delivered.  Without this one oversized answer failed
// the whole batch: the call was refused, retried, and every request in it timed out.
#pragma once

#include "autorig/v1/worker_service.pb.h"

#include <cstdint>
#include <vector>

namespace autorig::worker {

// Each part keeps the worker and batch ids; compute_seconds rides on the first.  Every part
// serializes to at most `max_bytes` (which must leave room for the ids: ≥ 1 KiB).
std::vector<autorig::v1::CompletePredictRequest> split_complete_predict(
    const autorig::v1::CompletePredictRequest& request, std::uint64_t max_bytes);

}  // namespace autorig::worker
