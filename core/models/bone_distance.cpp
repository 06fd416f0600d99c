#include "core/models/bone_distance.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace autorig::models {

using nn::Index;

// Plain 3-vectors: Eigen's fixed-size ones mixed with dynamic column blocks trip GCC 12's
// -Warray-bounds under AVX-512 (a false positive), and these loops are scalar anyway.
template <class T>
struct V3 {
  T x, y, z;
  V3 operator-(const V3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  V3 operator+(const V3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  V3 operator*(T s) const { return {x * s, y * s, z * s}; }
  T dot(const V3& o) const { return x * o.x + y * o.y + z * o.z; }
};

template <class T>
V3<T> column(const nn::Mat<T>& m, Index c) {
  return {m(0, c), m(1, c), m(2, c)};
}

template <class T>
BoneDistance<T>::BoneDistance(std::span<const int> parents) : bones_(parents.size()) {
  for (std::size_t j = 1; j < parents.size(); ++j) {
    const int p = parents[j];
    if (p < 0 || static_cast<std::size_t>(p) >= j) throw std::invalid_argument("BoneDistance: parents must precede");
    bones_[static_cast<std::size_t>(p)].push_back(static_cast<int>(j));
  }
  for (std::size_t j = 0; j < bones_.size(); ++j)
    if (bones_[j].empty()) bones_[j].push_back(static_cast<int>(j));
}

template <class T>
const nn::Mat<T>& BoneDistance<T>::forward(const nn::Mat<T>& points, const nn::Mat<T>& joints, Index batch) {
  const Index J = static_cast<Index>(bones_.size());
  if (batch <= 0 || points.rows() != 3 || joints.rows() != 3 || joints.cols() != batch * J ||
      points.cols() % batch != 0)
    throw std::invalid_argument("BoneDistance: points 3x" + std::to_string(points.cols()) + " and joints 3x" +
                                std::to_string(joints.cols()) + " do not fit batch " + std::to_string(batch) +
                                " with " + std::to_string(J) + " joints");
  points_ = &points;
  joints_ = &joints;
  batch_ = batch;
  const Index N = points.cols() / batch;
  d_.resize(J, points.cols());
  t_.resize(J, points.cols());
  nearest_.assign(static_cast<std::size_t>(J * points.cols()), 0);
  for (Index b = 0; b < batch; ++b)
    for (Index j = 0; j < J; ++j) {
      const V3<T> a = column(joints, b * J + j);
      for (Index n = 0; n < N; ++n) {
        const Index col = b * N + n;
        const V3<T> p = column(points, col);
        T best = std::numeric_limits<T>::infinity(), best_t = 0;
        int arg = 0;
        for (int c : bones_[static_cast<std::size_t>(j)]) {
          const V3<T> ab = column(joints, b * J + c) - a;
          const T len2 = ab.dot(ab);
          const T t = len2 > T(0) ? std::clamp((p - a).dot(ab) / len2, T(0), T(1)) : T(0);
          const V3<T> q = a + ab * t - p;
          const T d = q.dot(q);
          if (d < best) best = d, best_t = t, arg = c;
        }
        d_(j, col) = best;
        t_(j, col) = best_t;
        nearest_[static_cast<std::size_t>(col * J + j)] = arg;
      }
    }
  return d_;
}

template <class T>
const nn::Mat<T>& BoneDistance<T>::backward(const nn::Mat<T>& dd) {
  const Index J = static_cast<Index>(bones_.size());
  if (points_ == nullptr || dd.rows() != J || dd.cols() != points_->cols())
    throw std::invalid_argument("BoneDistance::backward: dD must be J x B*N after a forward");
  const Index N = points_->cols() / batch_;
  djoints_.setZero(3, batch_ * J);
  // With q = a + t (e − a) the nearest point, d = |q − p|² and ∂d/∂t = 0 where t is free
  // (and t is constant where clamped), so ∂d/∂a = 2 (q − p)(1 − t), ∂d/∂e = 2 (q − p) t.
  for (Index b = 0; b < batch_; ++b)
    for (Index n = 0; n < N; ++n) {
      const Index col = b * N + n;
      const V3<T> p = column(*points_, col);
      for (Index j = 0; j < J; ++j) {
        const T g = dd(j, col);
        if (g == T(0)) continue;
        const int c = nearest_[static_cast<std::size_t>(col * J + j)];
        const T t = t_(j, col);
        const V3<T> a = column(*joints_, b * J + j);
        const V3<T> r = (a + (column(*joints_, b * J + c) - a) * t - p) * (T(2) * g);
        for (const auto& [joint, share] : {std::pair{b * J + j, T(1) - t}, std::pair{b * J + c, t}}) {
          djoints_(0, joint) += share * r.x;
          djoints_(1, joint) += share * r.y;
          djoints_(2, joint) += share * r.z;
        }
      }
    }
  return djoints_;
}

template class BoneDistance<float>;
template class BoneDistance<double>;

}  // namespace autorig::models
