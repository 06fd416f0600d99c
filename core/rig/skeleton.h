// The 22-joint humanoid skeleton (the VRM humanoid bone set; DESIGN.md "The skeleton").
//
// Joint order, parents (−1 = root) and the left/right pairs are fixed: networks emit
// joints in this order (3 × (B·J), column b·J + j) and skin weights with one row per
// joint (J × (B·N)).  Every joint's parent comes before it (parents[j] < j), so a
// forward pass in index order visits parents first.  The mirror axis is x.
#pragma once

#include <array>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace autorig::rig {

inline constexpr int kNumJoints = 22;
inline constexpr int kRootJoint = 0;

// Joint indices by name, in kJointNames' order.
enum Joint : int {
  kHips, kSpine, kChest, kUpperChest, kNeck, kHead,
  kLShoulder, kLUpperArm, kLLowerArm, kLHand, kRShoulder, kRUpperArm, kRLowerArm, kRHand,
  kLUpperLeg, kLLowerLeg, kLFoot, kLToe, kRUpperLeg, kRLowerLeg, kRFoot, kRToe,
};

inline constexpr std::array<std::string_view, kNumJoints> kJointNames = {
    "hips",        "spine",       "chest",       "upper_chest", "neck",       "head",
    "l_shoulder",  "l_upper_arm", "l_lower_arm", "l_hand",      "r_shoulder", "r_upper_arm",
    "r_lower_arm", "r_hand",      "l_upper_leg", "l_lower_leg", "l_foot",     "l_toe_base",
    "r_upper_leg", "r_lower_leg", "r_foot",      "r_toe_base",
};

inline constexpr std::array<int, kNumJoints> kParents = {
    -1, 0,  1,  2,  3, 4,  // hips spine chest upper_chest neck head
    3,  6,  7,  8,         // left arm
    3,  10, 11, 12,        // right arm
    0,  14, 15, 16,        // left leg
    0,  18, 19, 20,        // right leg
};

// (left, right) twins.
// clang-format off
inline constexpr std::array<std::pair<int, int>, 8> kSymmetricPairs = {{
    {6, 10}, {7, 11}, {8, 12}, {9, 13}, {14, 18}, {15, 19}, {16, 20}, {17, 21},
}};
// clang-format on

// Joints on the mirror plane (their own mirror): hips, spine, chest, upper_chest, neck, head.
inline constexpr std::array<int, 6> kCenterJoints = {0, 1, 2, 3, 4, 5};

namespace detail {
constexpr std::array<int, kNumJoints> make_mirror() {
  std::array<int, kNumJoints> m{};
  for (int j = 0; j < kNumJoints; ++j) m[j] = j;
  for (const auto& [l, r] : kSymmetricPairs) {
    m[l] = r;
    m[r] = l;
  }
  return m;
}
}  // namespace detail

// The left/right permutation: mirror_joint(l_hand) = r_hand, centre joints map to themselves.
inline constexpr std::array<int, kNumJoints> kMirrorJoint = detail::make_mirror();

constexpr int mirror_joint(int j) {
  if (j < 0 || j >= kNumJoints) throw std::out_of_range("rig::mirror_joint: joint out of range");
  return kMirrorJoint[static_cast<std::size_t>(j)];
}

// The invariants the rest of the code relies on, checked at compile time.
namespace detail {
constexpr bool parents_precede() {
  if (kParents[0] != -1) return false;
  for (int j = 1; j < kNumJoints; ++j)
    if (kParents[j] < 0 || kParents[j] >= j) return false;
  return true;
}
constexpr bool mirror_is_involution_preserving_parents() {
  for (int j = 0; j < kNumJoints; ++j) {
    if (kMirrorJoint[kMirrorJoint[j]] != j) return false;
    const int p = kParents[j];
    const int mp = kParents[kMirrorJoint[j]];
    if ((p < 0) != (mp < 0)) return false;
    if (p >= 0 && kMirrorJoint[p] != mp) return false;
  }
  return true;
}
}  // namespace detail
static_assert(detail::parents_precede(), "every parent must precede its child");
static_assert(detail::mirror_is_involution_preserving_parents(),
              "mirror_joint must be an involution that maps parents to parents");

}  // namespace autorig::rig
