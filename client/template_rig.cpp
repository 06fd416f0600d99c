#include "client/template_rig.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace autorig::client {

using nn::Index;
using nn::Mat;

TemplateSkeleton::TemplateSkeleton(const rig::JointMatrix& mean)
    : SkeletonModel<float>(models::ModelConfig{}), mean_(mean) {}

const Mat<float>& TemplateSkeleton::forward(const Mat<float>&, Index batch, nn::Mode) {
  out_.resize(3, batch * rig::kNumJoints);  // 3 × (B·J)
  for (Index b = 0; b < batch; ++b) out_.middleCols(b * rig::kNumJoints, rig::kNumJoints) = mean_;
  return out_;
}

void TemplateSkeleton::backward(const Mat<float>&) { throw std::logic_error("TemplateSkeleton has no backward"); }

NearestBoneSkin::NearestBoneSkin() : SkinModel<float>(models::ModelConfig{}) {}

const Mat<float>& NearestBoneSkin::forward(const Mat<float>& points, const Mat<float>& joints, Index batch,
                                           nn::Mode) {
  const Index J = rig::kNumJoints, N = points.cols() / batch;
  out_.setZero(J, points.cols());  // J × (B·N)
  for (Index b = 0; b < batch; ++b) {
    const auto jb = joints.middleCols(b * J, J);
    for (Index n = 0; n < N; ++n) {
      const Eigen::Vector3f p = points.col(b * N + n);
      float best = std::numeric_limits<float>::infinity();
      Index arg = 0;
      for (Index j = 0; j < J; ++j) {
        bool leaf = true;
        for (Index c = 0; c < J; ++c) {
          if (rig::kParents[static_cast<std::size_t>(c)] != j) continue;
          leaf = false;
          const Eigen::Vector3f a = jb.col(j), ab = jb.col(c) - a;
          const float t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12f), 0.0f, 1.0f);
          const float d = (a + t * ab - p).squaredNorm();
          if (d < best) best = d, arg = j;
        }
        if (leaf) {
          const float d = (jb.col(j) - p).squaredNorm();
          if (d < best) best = d, arg = j;
        }
      }
      out_(arg, b * N + n) = 1;
    }
  }
  return out_;
}

const Mat<float>& NearestBoneSkin::backward(const Mat<float>&) {
  throw std::logic_error("NearestBoneSkin has no backward");
}

}  // namespace autorig::client
