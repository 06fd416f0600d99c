// Joints moved to the middle of the limb they sit in, measured on the mesh itself.
//
// A network that sees 1024 sampled points places a wrist to within the spacing of those
// points; the mesh knows better.  For each chosen joint, the mesh cut by the plane across the
// bone through the joint (perpendicular to the bone's axis), within a radius of the joint, is
// a ring around the limb, and the joint belongs at the ring's length-weighted centroid: the
// joint moves across the bone to it and keeps its position along the bone (which the ring
// cannot tell).  The cut is exact per triangle, so a low-poly mesh with long faces rings as
// well as a dense one.  Iterated, because the plane is placed from the estimate.  A cut with
// too few segments (the estimate outside the body, a hole) leaves the joint where it was.
//
// Which joints: those whose rig convention is the limb's middle, measured in
// docs/experiments.md ("section centring"): the wrists.  Riggers put knees, ankles and
// elbows off the middle, and necks and heads behind it.
//
//   vertices 3 × V, faces 3 × F (normalized like the joints), joints 3 × 22
#pragma once

#include "core/mesh/asset.h"
#include "core/rig/skeleton.h"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace autorig::predict {

struct SectionCentringOptions {
  std::vector<int> joints;        // rig::Joint indices; empty: off
  double radius_fraction = 0.3;   // the ring's radius: this fraction of the bone into the joint
  int iterations = 3;
  int min_segments = 6;           // a cut with fewer leaves the joint where it is
};

// The joints named by a comma-separated list of kJointNames ("l_hand,r_hand,neck").  Throws
// std::invalid_argument naming an unknown one.
std::vector<int> parse_section_joints(const std::string& list);

// Re-centres options.joints of `joints` (3 × 22) in place.  Joints are visited in index order
// and each bone axis comes from the joints as they are when it is visited.
void centre_joints_in_sections(const mesh::Matrix3Xf& vertices, const mesh::Matrix3Xi& faces,
                               Eigen::Ref<Eigen::Matrix3Xf> joints, const SectionCentringOptions& options);

}  // namespace autorig::predict
