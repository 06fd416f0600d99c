#include "core/nn/grouping.h"

#include "core/nn/thread_pool.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace autorig::nn {

namespace {

// dist(i) = ‖xyz_i − c‖² over a cloud stored by coordinate (N × 3), summed as Eigen's
// squaredNorm does ((dx² + dy²) + dz²), so the values are the same bits.
template <class T>
auto squared_distances(const Eigen::Matrix<T, Eigen::Dynamic, 3>& soa, const T* c) {
  return ((soa.col(0).array() - c[0]).square() + (soa.col(1).array() - c[1]).square()) +
         (soa.col(2).array() - c[2]).square();
}

}  // namespace

template <class T>
void farthest_point_sample(const Eigen::Ref<const Mat<T>>& xyz, Index count, IndexVec& out,
                           Index start, SearchScratch<T>* scratch) {
  const Index n = xyz.cols();
  if (count <= 0 || count > n || start < 0 || start >= n)
    throw std::invalid_argument("farthest_point_sample: cannot pick " + std::to_string(count) +
                                " of " + std::to_string(n) + " points");
  out.resize(static_cast<std::size_t>(count));
  SearchScratch<T> local;
  SearchScratch<T>& work = scratch ? *scratch : local;
  Vec<T>& dist = work.dist;
  work.soa = xyz.transpose();
  dist.setConstant(n, std::numeric_limits<T>::infinity());
  Index farthest = start;
  for (Index i = 0; i < count; ++i) {
    out[static_cast<std::size_t>(i)] = farthest;
    const Eigen::Matrix<T, 3, 1> c = xyz.col(farthest);
    dist = dist.array().min(squared_distances(work.soa, c.data()));
    dist.maxCoeff(&farthest);  // Eigen returns the first maximum
  }
}

template <class T>
void knn(const Eigen::Ref<const Mat<T>>& xyz, const Eigen::Ref<const Mat<T>>& centres, Index k,
         IndexVec& out, SearchScratch<T>* scratch) {
  const Index n = xyz.cols(), s = centres.cols();
  if (k <= 0 || k > n)
    throw std::invalid_argument("knn: k = " + std::to_string(k) + " with " + std::to_string(n) +
                                " points");
  out.resize(static_cast<std::size_t>(s * k));
  SearchScratch<T> local;
  SearchScratch<T>& work = scratch ? *scratch : local;
  IndexVec& order = work.order;
  Vec<T>& d = work.dist;
  work.soa = xyz.transpose();
  order.resize(static_cast<std::size_t>(n));
  // k disjoint sets of n / k points each (point i in set i mod k) hold a point no farther
  // than their minimum, so at least k points lie within t = the largest set minimum: the
  // k nearest are among the points with d ≤ t (ties at the k-th distance included),
  // usually a few more than k.
  const Index per_set = n / k;
  const auto closer = [&d](Index a, Index b) { return d(a) < d(b) || (d(a) == d(b) && a < b); };
  for (Index c = 0; c < s; ++c) {
    const Eigen::Matrix<T, 3, 1> centre = centres.col(c);
    d = squared_distances(work.soa, centre.data());
    const T t = d.head(per_set * k).reshaped(k, per_set).rowwise().minCoeff().maxCoeff();
    Index* candidates = order.data();
    Index found = 0;
    for (Index i = 0; i < n; ++i) {  // branch-free: write always, advance on a hit
      candidates[found] = i;
      found += d(i) <= t;
    }
    if (found < k) {  // only with NaN distances: rank them all
      std::iota(candidates, candidates + n, Index{0});
      found = n;
    }
    // The same k points, in the same order, as sorting all N by (distance, index).
    std::partial_sort(candidates, candidates + k, candidates + found, closer);
    std::copy(order.begin(), order.begin() + k, out.begin() + c * k);
  }
}

template <class T>
void SampleAndGroup<T>::sample(const Mat<T>& xyz, Index batch, ThreadPool* pool) {
  if (batch <= 0 || xyz.rows() != 3 || xyz.cols() % batch != 0)
    throw std::invalid_argument("sample_and_group: inconsistent shapes");
  const Index n = xyz.cols() / batch, s = npoint_, k = nsample_;
  in_cols_ = xyz.cols();
  centre_.resize(static_cast<std::size_t>(batch * s));
  neighbour_.resize(static_cast<std::size_t>(batch * s * k));
  new_xyz_.resize(3, batch * s);
  const int threads = pool ? static_cast<int>(std::min<Index>(pool->threads(), batch)) : 1;
  if (search_.size() < static_cast<std::size_t>(threads)) search_.resize(static_cast<std::size_t>(threads));
  // Task t searches samples t, t + threads, …: each writes only its samples' slices.
  auto search = [&](int task) {
    SearchScratch<T>& work = search_[static_cast<std::size_t>(task)];
    IndexVec& picks = work.picks;
    for (Index b = task; b < batch; b += threads) {
      const auto cloud = xyz.middleCols(b * n, n);
      farthest_point_sample<T>(cloud, s, picks, 0, &work);
      for (Index i = 0; i < s; ++i) {
        const Index col = b * n + picks[static_cast<std::size_t>(i)];
        centre_[static_cast<std::size_t>(b * s + i)] = col;
        new_xyz_.col(b * s + i) = xyz.col(col);
      }
      knn<T>(cloud, new_xyz_.middleCols(b * s, s), k, picks, &work);
      for (Index i = 0; i < s * k; ++i)
        neighbour_[static_cast<std::size_t>(b * s * k + i)] = b * n + picks[static_cast<std::size_t>(i)];
    }
  };
  if (threads > 1) pool->run(threads, [&](int task) { search(task); });
  else search(0);
}

template <class T>
const Mat<T>& SampleAndGroup<T>::forward(const Mat<T>& xyz, const Mat<T>& feats, Index batch) {
  if (feats.cols() != xyz.cols()) throw std::invalid_argument("sample_and_group: inconsistent shapes");
  sample(xyz, batch);
  const Index d = feats.rows(), s = npoint_, k = nsample_;
  grouped_.resize(2 * d, batch * s * k);
  for (Index g = 0; g < batch * s; ++g) {
    const auto centre = feats.col(centre_[static_cast<std::size_t>(g)]);
    for (Index j = 0; j < k; ++j) {
      const Index col = g * k + j;
      grouped_.col(col).head(d) = feats.col(neighbour_[static_cast<std::size_t>(col)]) - centre;
      grouped_.col(col).tail(d) = centre;
    }
  }
  return grouped_;
}

template <class T>
const Mat<T>& SampleAndGroup<T>::backward(const Mat<T>& dgrouped) {
  const Index d = dgrouped.rows() / 2, k = nsample_;
  dfeats_.setZero(d, in_cols_);
  const Index groups = static_cast<Index>(centre_.size());
  for (Index g = 0; g < groups; ++g) {
    auto dcentre = dfeats_.col(centre_[static_cast<std::size_t>(g)]);
    for (Index j = 0; j < k; ++j) {
      const Index col = g * k + j;
      const auto dg = dgrouped.col(col);
      dfeats_.col(neighbour_[static_cast<std::size_t>(col)]) += dg.head(d);
      dcentre += dg.tail(d) - dg.head(d);
    }
  }
  return dfeats_;
}

#define AUTORIG_INSTANTIATE(T)                                                                 \
  template void farthest_point_sample<T>(const Eigen::Ref<const Mat<T>>&, Index, IndexVec&, Index, \
                                         SearchScratch<T>*);                                    \
  template void knn<T>(const Eigen::Ref<const Mat<T>>&, const Eigen::Ref<const Mat<T>>&, Index,   \
                       IndexVec&, SearchScratch<T>*);                                          \
  template class SampleAndGroup<T>;
AUTORIG_INSTANTIATE(float)
AUTORIG_INSTANTIATE(double)
#undef AUTORIG_INSTANTIATE

}  // namespace autorig::nn
