#include "core/mesh/bind_pose.h"

namespace autorig::mesh {

Matrix3Xf bind_pose_positions(const Matrix3Xf& local, const BindInfluences& inf,
                              const std::vector<Eigen::Matrix4d>& matrices, const Eigen::Matrix4d& fallback,
                              std::int64_t* unweighted) {
  const Eigen::Index n = local.cols();
  Matrix3Xf out(3, n);
  std::int64_t count = 0;
  for (Eigen::Index v = 0; v < n; ++v) {
    const Eigen::Vector4d p(local(0, v), local(1, v), local(2, v), 1.0);
    Eigen::Vector4d acc = Eigen::Vector4d::Zero();
    double sum = 0.0;
    for (std::int64_t e = inf.offsets[static_cast<std::size_t>(v)]; e < inf.offsets[static_cast<std::size_t>(v) + 1]; ++e) {
      const double w = inf.weights[static_cast<std::size_t>(e)];
      if (!(w > 0.0)) continue;
      acc += w * (matrices[static_cast<std::size_t>(inf.slots[static_cast<std::size_t>(e)])] * p);
      sum += w;
    }
    if (sum > 0.0) {
      out.col(v) = (acc.head<3>() / sum).cast<float>();
    } else {
      out.col(v) = (fallback * p).head<3>().cast<float>();
      ++count;
    }
  }
  if (unweighted) *unweighted = count;
  return out;
}

Matrix3Xf transform_positions(const Matrix3Xf& local, const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = m.topRightCorner<3, 1>();
  return ((r * local.cast<double>()).colwise() + t).cast<float>();
}

}  // namespace autorig::mesh
