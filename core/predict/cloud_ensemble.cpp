#include "core/predict/cloud_ensemble.h"

#include "core/rig/skeleton.h"

#include <stdexcept>
#include <string>

namespace autorig::predict {
namespace {

using nn::Index;

int checked_clouds(int clouds) {
  if (clouds < 1) throw std::invalid_argument("cloud ensemble: clouds must be at least 1, not " + std::to_string(clouds));
  return clouds;
}

void check_shape(const char* what, Index rows, Index cols, Index want_rows, Index want_cols) {
  if (rows != want_rows || cols != want_cols)
    throw std::invalid_argument(std::string("cloud ensemble: ") + what + " is " + std::to_string(rows) + "x" +
                                std::to_string(cols) + ", want " + std::to_string(want_rows) + "x" +
                                std::to_string(want_cols));
}

}  // namespace

template <class T>
CloudEnsembleSkeleton<T>::CloudEnsembleSkeleton(models::SkeletonModel<T>& inner, int clouds)
    : models::SkeletonModel<T>(inner.config()), inner_(&inner), clouds_(checked_clouds(clouds)) {}

template <class T>
const nn::Mat<T>& CloudEnsembleSkeleton<T>::forward(const nn::Mat<T>& points, Index batch, nn::Mode mode) {
  const Index J = rig::kNumJoints, K = clouds_;
  const nn::Mat<T>& out = inner_->forward(points, K * batch, mode);  // 3 × (B·K·J)
  check_shape("the skeleton model's joints", out.rows(), out.cols(), 3, batch * K * J);
  joints_.setZero(3, batch * J);
  for (Index b = 0; b < batch; ++b)
    for (Index k = 0; k < K; ++k) joints_.middleCols(b * J, J) += out.middleCols((b * K + k) * J, J);
  joints_ *= T(1) / static_cast<T>(K);
  return joints_;
}

template <class T>
void CloudEnsembleSkeleton<T>::backward(const nn::Mat<T>&) {
  throw std::logic_error("CloudEnsembleSkeleton is inference only");
}

template <class T>
CloudEnsembleSkin<T>::CloudEnsembleSkin(models::SkinModel<T>& inner, int clouds)
    : models::SkinModel<T>(inner.config()), inner_(&inner), clouds_(checked_clouds(clouds)) {}

template <class T>
const nn::Mat<T>& CloudEnsembleSkin<T>::forward(const nn::Mat<T>& points, const nn::Mat<T>& joints,
                                                Index batch, nn::Mode mode) {
  const Index J = rig::kNumJoints, K = clouds_;
  check_shape("the joints", joints.rows(), joints.cols(), 3, batch * J);
  joints_.resize(3, batch * K * J);
  for (Index b = 0; b < batch; ++b)
    for (Index k = 0; k < K; ++k) joints_.middleCols((b * K + k) * J, J) = joints.middleCols(b * J, J);
  const nn::Mat<T>& out = inner_->forward(points, joints_, K * batch, mode);  // J × (B·K·N)
  check_shape("the skin model's weights", out.rows(), out.cols(), J, points.cols());
  return out;
}

template <class T>
const nn::Mat<T>& CloudEnsembleSkin<T>::backward(const nn::Mat<T>&) {
  throw std::logic_error("CloudEnsembleSkin is inference only");
}

template class CloudEnsembleSkeleton<float>;
template class CloudEnsembleSkeleton<double>;
template class CloudEnsembleSkin<float>;
template class CloudEnsembleSkin<double>;

}  // namespace autorig::predict
