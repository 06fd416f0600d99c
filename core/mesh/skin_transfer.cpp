#include "core/mesh/skin_transfer.h"

#include "core/nn/grouping.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

namespace autorig::mesh {

MatrixXf transfer_skin(const Matrix3Xf& points, const MatrixXf& point_skin,
                       const Matrix3Xf& vertices, const SkinTransferOptions& options) {
  const Eigen::Index N = points.cols(), V = vertices.cols(), J = point_skin.rows();
  if (N == 0) throw std::invalid_argument("transfer_skin: no sampled points");
  if (point_skin.cols() != N)
    throw std::invalid_argument("transfer_skin: point skin has " +
                                std::to_string(point_skin.cols()) + " columns for " +
                                std::to_string(N) + " points");
  if (options.k < 1) throw std::invalid_argument("transfer_skin: k must be >= 1");
  if (options.max_influences < 0) throw std::invalid_argument("transfer_skin: max_influences must be >= 0");
  if (!(options.min_weight >= 0 && options.min_weight < 1))
    throw std::invalid_argument("transfer_skin: min_weight must be in [0, 1)");
  const Eigen::Index k = std::min<Eigen::Index>(options.k, N);

  MatrixXf out(J, V);
  if (V == 0) return out;
  nn::IndexVec nearest;  // V·k, ascending distance per vertex
  nn::knn<float>(points, vertices, k, nearest);
  Eigen::VectorXd w(k);
  for (Eigen::Index v = 0; v < V; ++v) {
    const nn::Index* idx = nearest.data() + v * k;
    const Eigen::Vector3d x = vertices.col(v).cast<double>();
    if (options.snap_coincident && points.col(idx[0]) == vertices.col(v)) {
      out.col(v) = point_skin.col(idx[0]);
      continue;
    }
    for (Eigen::Index i = 0; i < k; ++i)
      w(i) = 1.0 / ((points.col(idx[i]).cast<double>() - x).norm() + options.eps);
    w /= w.sum();
    Eigen::VectorXd s = Eigen::VectorXd::Zero(J);
    for (Eigen::Index i = 0; i < k; ++i) s += w(i) * point_skin.col(idx[i]).cast<double>();
    out.col(v) = s.cast<float>();
  }
  if (options.max_influences > 0 || options.min_weight > 0) prune_skin(out, options.max_influences, options.min_weight);
  return out;
}

void prune_skin(MatrixXf& skin, int max_influences, double min_weight) {
  const Eigen::Index J = skin.rows();
  const Eigen::Index keep = max_influences > 0 ? std::min<Eigen::Index>(max_influences, J) : J;
  std::vector<Eigen::Index> order(static_cast<std::size_t>(J));
  for (Eigen::Index v = 0; v < skin.cols(); ++v) {
    auto col = skin.col(v);
    for (Eigen::Index j = 0; j < J; ++j) order[static_cast<std::size_t>(j)] = j;
    std::partial_sort(order.begin(), order.begin() + keep, order.end(),
                      [&](Eigen::Index a, Eigen::Index b) { return col(a) > col(b); });
    const float total = col.sum();
    for (Eigen::Index r = 0; r < J; ++r) {
      const Eigen::Index j = order[static_cast<std::size_t>(r)];
      if (r >= keep || (r > 0 && col(j) < min_weight * total)) col(j) = 0;
    }
    const float kept = col.sum();
    if (kept > 0) col *= total / kept;
  }
}

}  // namespace autorig::mesh
