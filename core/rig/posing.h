// Posing a character rigged with the 22-joint StandardRig: forward kinematics, the
// competition's random poses, linear blend skinning and re-posing as augmentation.
//
// A thin layer over core/rig/lbs.h (the conventions and the differentiable LBS live there;
// docs/losses.md): the competition's Asset.apply_matrix_basis with matrix_local = pure
// translations to the joints.  The competition draws float32 rotation matrices and poses in
// float64; so do these functions (rotations are float, the arithmetic is double, results
// float).
//
// Layouts: joints 3 × 22, rotations 3 × (3·22) (R_i at columns [3i, 3i+3)), vertices 3 × V,
// skin 22 × V.
#pragma once

#include "core/mesh/asset.h"
#include "core/nn/rng.h"
#include "core/nn/tensor.h"
#include "core/rig/lbs.h"
#include "core/rig/standard_rig.h"

#include <span>

namespace autorig::rig {

using JointMatrix = Eigen::Matrix<float, 3, kNumJoints>;

// 3 × (3·joints), every R_i = I.
nn::Mat<float> identity_pose(nn::Index joints = kNumJoints);

// The competition's Asset.get_random_matrix_basis(angle_deg): axis-angle per joint
// (U[0,1)³ − 0.5) · 2 · angle_deg · π/180, then Rodrigues, as float32 matrices.
nn::Mat<float> random_pose_degrees(double angle_deg, nn::Rng& rng, nn::Index joints = kNumJoints);

// Per-joint uniform scales in place of rotations: joint i's part (its subtree, and the
// vertices skinned to it) scaled by scales[i] about joint i.  The LBS is affine in its
// basis matrices, so skin_vertices and posed_joints take this like a pose: proportions
// change while the skin still fits.  scales: kNumJoints values > 0 → 3 × (3·22).
nn::Mat<float> part_scale_pose(std::span<const float> scales);

// Forward kinematics: the global rotations, posed joints and skinning transforms of the
// rig's joints under `rotations` (3 × 66).  Throws std::invalid_argument on bad shapes.
PoseTransforms<double> forward_kinematics(const JointMatrix& joints,
                                          const nn::Mat<float>& rotations);

// The posed joint positions (3 × 22), the competition's new `asset.joints`.
JointMatrix posed_joints(const JointMatrix& joints, const nn::Mat<float>& rotations);

// LBS with weight-sum normalization, equal to the competition's linear_blend_skinning
// (v' = Σ_i S_iv A_i [v; 1] / (Σ_i S_iv + 1e-8)): rest 3 × V, skin 22 × V → posed 3 × V.
mesh::Matrix3Xf skin_vertices(const mesh::Matrix3Xf& rest,
                              const Eigen::Ref<const mesh::MatrixXf>& skin,
                              const JointMatrix& joints, const nn::Mat<float>& rotations);

// Re-posing a rigged character (augmentation): the mesh is deformed by the rig's skin and
// joints, the joints move to their posed positions; the skin is unchanged, so the result
// is again a character in its (new) bind pose.  The source bones of the asset (bones,
// skin, skins) describe the old bind pose, so they are cleared, with a warning in
// asset.warnings.  Requires rig.skin to be 22 × asset.vertex_count().
void repose(mesh::RiggedAsset& asset, StandardRig& rig, const nn::Mat<float>& rotations);

}  // namespace autorig::rig
