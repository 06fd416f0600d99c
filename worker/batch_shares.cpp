#include "worker/batch_shares.h"

#include <algorithm>

namespace autorig::worker {

Share share_of(std::size_t count, int ranks, int rank) {
  const auto n = static_cast<std::size_t>(std::max(ranks, 1));
  const auto r = static_cast<std::size_t>(std::clamp(rank, 0, static_cast<int>(n) - 1));
  const std::size_t base = count / n, extra = count % n;
  const std::size_t begin = r * base + std::min(r, extra);
  return {begin, begin + base + (r < extra ? 1 : 0)};
}

}  // namespace autorig::worker
