#include "core/predict/section_centring.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <sstream>
#include <stdexcept>

namespace autorig::predict {
namespace {

// The joint's only child in the 22-joint skeleton, or −1 (an end, or a branching joint).
int only_child(int j) {
  int child = -1;
  for (int k = 0; k < rig::kNumJoints; ++k) {
    if (rig::kParents[static_cast<std::size_t>(k)] != j) continue;
    if (child >= 0) return -1;
    child = k;
  }
  return child;
}

// The bone's direction at joint j: the mean of the bone into it and the bone out of it (the
// bone into it alone at an end); zero if undefined.
Eigen::Vector3f axis_at(const Eigen::Ref<const Eigen::Matrix3Xf>& joints, int j) {
  const int p = rig::kParents[static_cast<std::size_t>(j)];
  if (p < 0) return Eigen::Vector3f::Zero();
  Eigen::Vector3f d = (joints.col(j) - joints.col(p)).normalized();
  if (const int c = only_child(j); c >= 0) d = (d + (joints.col(c) - joints.col(j)).normalized()).normalized();
  return d.allFinite() ? d : Eigen::Vector3f::Zero();
}

}  // namespace

std::vector<int> parse_section_joints(const std::string& list) {
  std::vector<int> out;
  std::stringstream in(list);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty()) continue;
    const auto it = std::find(rig::kJointNames.begin(), rig::kJointNames.end(), name);
    if (it == rig::kJointNames.end()) throw std::invalid_argument("section centring: unknown joint '" + name + "'");
    const int j = static_cast<int>(it - rig::kJointNames.begin());
    if (j == rig::kRootJoint) throw std::invalid_argument("section centring: the root has no bone to centre across");
    if (std::find(out.begin(), out.end(), j) == out.end()) out.push_back(j);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void centre_joints_in_sections(const mesh::Matrix3Xf& vertices, const mesh::Matrix3Xi& faces,
                               Eigen::Ref<Eigen::Matrix3Xf> joints, const SectionCentringOptions& options) {
  Eigen::VectorXf height(vertices.cols());  // each vertex's signed distance to the cutting plane
  for (const int j : options.joints) {
    const Eigen::Vector3f d = axis_at(joints, j);
    if (d.isZero()) continue;
    const int p = rig::kParents[static_cast<std::size_t>(j)];
    const float r = static_cast<float>(options.radius_fraction) * (joints.col(j) - joints.col(p)).norm();
    Eigen::Vector3f x = joints.col(j);
    for (int it = 0; it < options.iterations; ++it) {
      height.noalias() = (vertices.colwise() - x).transpose() * d;
      // The length-weighted mean of the cut's segment midpoints within r of x.
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      double length = 0;
      int segments = 0;
      for (Eigen::Index f = 0; f < faces.cols(); ++f) {
        Eigen::Vector3f ends[2];
        int n = 0;
        for (int e = 0; e < 3 && n < 2; ++e) {  // the edges that cross the plane
          const int a = faces(e, f), b = faces((e + 1) % 3, f);
          const float ha = height[a], hb = height[b];
          if ((ha < 0) == (hb < 0)) continue;
          ends[n++] = vertices.col(a) + (ha / (ha - hb)) * (vertices.col(b) - vertices.col(a));
        }
        if (n < 2) continue;
        const Eigen::Vector3f mid = 0.5f * (ends[0] + ends[1]);
        if ((mid - x).squaredNorm() >= r * r) continue;
        const float len = (ends[1] - ends[0]).norm();
        sum += static_cast<double>(len) * (mid - x).cast<double>();
        length += len;
        ++segments;
      }
      if (segments < options.min_segments || length <= 0) break;
      x += (sum / length).cast<float>();  // in the plane: every midpoint is
    }
    joints.col(j) = x;
  }
}

}  // namespace autorig::predict
