// How a predict batch is split over the ranks of a pool: contiguous shares, the first
// (count mod ranks) ranks one item larger, so shares differ by at most one item and
// gathering them in rank order restores the batch order.
#pragma once

#include <cstddef>

namespace autorig::worker {

struct Share {
  std::size_t begin = 0, end = 0;  // items [begin, end)
  std::size_t size() const { return end - begin; }
};

// ranks ≥ 1, 0 ≤ rank < ranks.
Share share_of(std::size_t count, int ranks, int rank);

}  // namespace autorig::worker
