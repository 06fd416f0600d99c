// Synchronized BatchNorm across data-parallel ranks: the hook through which a BatchNorm
// layer sums its per-channel statistics over every rank's shard of the global batch.
//
// core/nn knows only this interface; the trainer adapts its Communicator to it and sets
// it on a model's ParamStore (set_batch_stat_reducer).  Without a reducer (the default)
// BatchNorm uses the statistics of the columns it sees.  Every rank must run the same
// layers in the same order (the calls are collectives).
#pragma once

#include <span>

namespace autorig::nn {

class BatchStatReducer {
 public:
  virtual ~BatchStatReducer() = default;
  // Element-wise sum over ranks, in place; every rank gets the same result.
  virtual void allreduce_sum(std::span<double> values) = 0;
};

}  // namespace autorig::nn
