// Skin for every original vertex from the skin at sampled points, as the baseline does
// after predicting on a sampled cloud (predict_skin: cKDTree.query(k=3), then
//   w_i = 1 / (d_i + 1e-6),  w /= Σ w,  skin_v = Σ_i w_i · skin(nearest_i)
// with d the Euclidean distances of the k nearest sampled points).
//
// Layouts: points 3 × N, point skin J × N, vertices 3 × V → skin J × V.
#pragma once

#include "core/mesh/asset.h"

#include <Eigen/Core>

namespace autorig::mesh {

struct SkinTransferOptions {
  int k = 3;          // neighbours (min(k, N) when the cloud is smaller)
  double eps = 1e-6;  // the baseline's guard in 1 / (d + eps)
  // Off (the baseline): a vertex that coincides with a sampled point still mixes in its
  // other neighbours, with relative weight ≈ eps · Σ 1/d_i (1e-5 to 1e-4 for a 1024-point
  // cloud in the normalized cube).  On: a vertex at distance exactly 0 takes that point's skin.
  bool snap_coincident = false;
  // Pruning after the transfer (0 = off): a network's softmax leaves small weights on every
  // joint, which move a vertex with bones it does not belong to.  Keep the `max_influences`
  // largest weights of each vertex, drop those below `min_weight`, renormalize (the largest
  // always stays).
  int max_influences = 0;
  double min_weight = 0;
};

// Throws std::invalid_argument on bad shapes, an empty cloud, k < 1, max_influences < 0 or
// min_weight outside [0, 1).
MatrixXf transfer_skin(const Matrix3Xf& points, const MatrixXf& point_skin,
                       const Matrix3Xf& vertices, const SkinTransferOptions& options = {});

// The pruning of SkinTransferOptions on a skin J × V, in place: each column keeps its
// max_influences (0 = all) largest weights that are at least min_weight of its sum (the
// largest always), rescaled to the column's original sum.
void prune_skin(MatrixXf& skin, int max_influences, double min_weight);

}  // namespace autorig::mesh
