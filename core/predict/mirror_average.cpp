#include "core/predict/mirror_average.h"

#include "core/rig/skeleton.h"

#include <stdexcept>
#include <string>

namespace autorig::predict {
namespace {

using nn::Index;

// [x; x mirrored]: 3 × (2·M) from 3 × M, the mirror negating row 0.
template <class T>
void with_mirror(const nn::Mat<T>& x, nn::Mat<T>& both) {
  const Index m = x.cols();
  both.resize(3, 2 * m);
  both.leftCols(m) = x;
  both.rightCols(m) = x;
  both.row(0).tail(m) *= T(-1);
}

// The mirror of joints 3 × (B·J) into out (3 × (B·J), not aliasing joints): joint j of the
// mirror image is joint mirror(j), x negated.
template <class T, class In, class Out>
void mirror_joints(const In& joints, Index batch, Out&& out) {
  const Index J = rig::kNumJoints;
  for (Index b = 0; b < batch; ++b)
    for (Index j = 0; j < J; ++j) {
      out.col(b * J + j) = joints.col(b * J + rig::kMirrorJoint[static_cast<std::size_t>(j)]);
      out(0, b * J + j) = -out(0, b * J + j);
    }
}

void check_joints(Index rows, Index cols, Index batch) {
  if (rows != 3 || cols != batch * rig::kNumJoints)
    throw std::invalid_argument("mirror average: the model must give 3 x B*" + std::to_string(rig::kNumJoints) +
                                " joints, not " + std::to_string(rows) + "x" + std::to_string(cols));
}

}  // namespace

template <class T>
const nn::Mat<T>& MirrorAveragedSkeleton<T>::forward(const nn::Mat<T>& points, Index batch, nn::Mode mode) {
  with_mirror(points, both_);
  const nn::Mat<T>& out = inner_->forward(both_, 2 * batch, mode);  // 3 × (2B·J)
  check_joints(out.rows(), out.cols(), 2 * batch);
  const Index half = batch * rig::kNumJoints;
  joints_.resize(3, half);
  mirror_joints<T>(out.rightCols(half), batch, joints_);
  joints_ = T(0.5) * (joints_ + out.leftCols(half));
  return joints_;
}

template <class T>
void MirrorAveragedSkeleton<T>::backward(const nn::Mat<T>&) {
  throw std::logic_error("MirrorAveragedSkeleton is inference only");
}

template <class T>
const nn::Mat<T>& MirrorAveragedSkin<T>::forward(const nn::Mat<T>& points, const nn::Mat<T>& joints,
                                                 Index batch, nn::Mode mode) {
  check_joints(joints.rows(), joints.cols(), batch);
  const Index J = rig::kNumJoints, half = points.cols();
  with_mirror(points, both_points_);
  both_joints_.resize(3, 2 * batch * J);
  both_joints_.leftCols(batch * J) = joints;
  mirror_joints<T>(joints, batch, both_joints_.rightCols(batch * J));
  const nn::Mat<T>& out = inner_->forward(both_points_, both_joints_, 2 * batch, mode);  // J × (2B·N)
  if (out.rows() != J || out.cols() != 2 * half)
    throw std::invalid_argument("mirror average: the skin model gave " + std::to_string(out.rows()) + "x" +
                                std::to_string(out.cols()) + " weights");
  skin_.resize(J, half);
  for (Index j = 0; j < J; ++j)
    skin_.row(j) = T(0.5) * (out.row(j).head(half) +
                             out.row(rig::kMirrorJoint[static_cast<std::size_t>(j)]).tail(half));
  return skin_;
}

template <class T>
const nn::Mat<T>& MirrorAveragedSkin<T>::backward(const nn::Mat<T>&) {
  throw std::logic_error("MirrorAveragedSkin is inference only");
}

template class MirrorAveragedSkeleton<float>;
template class MirrorAveragedSkeleton<double>;
template class MirrorAveragedSkin<float>;
template class MirrorAveragedSkin<double>;

}  // namespace autorig::predict
