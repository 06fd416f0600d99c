// The per-layer FLOP table of docs/models.md (counting rules in flops.h).
#include "bench/flops.h"

#include <stdexcept>

namespace autorig::bench {
namespace {

enum class Grad { kInput, kRawInput, kInterp };

class Counter {
 public:
  // out × in weight applied to `cols` columns.
  void gemm(const std::string& layer, double out, double in, double cols, Grad g = Grad::kInput) {
    add(layer, 2.0 * out * in * cols, g);
  }
  void add(const std::string& layer, double fwd, Grad g = Grad::kInput) {
    const double factor = g == Grad::kInput ? 3.0 : 2.0;
    terms_.push_back({layer, fwd, factor * fwd});
  }
  std::vector<FlopTerm> take() { return std::move(terms_); }

 private:
  std::vector<FlopTerm> terms_;
};

// SA_Layer(C) on B samples of n points each; its xyz input is raw coordinates.
void sa_layer(Counter& c, const std::string& p, double ch, double n, double batch) {
  const double cols = n * batch;
  c.gemm(p + ".xyz_proj", ch, 3, cols, Grad::kRawInput);
  c.gemm(p + ".q_conv", ch / 4, ch, cols);
  c.gemm(p + ".k_conv", ch / 4, ch, cols);
  c.gemm(p + ".v_conv", ch, ch, cols);
  c.add(p + ".energy(q^T k)", 2.0 * n * n * (ch / 4) * batch);
  c.add(p + ".x_r(v A)", 2.0 * ch * n * n * batch);
  c.gemm(p + ".trans_conv", ch, ch, cols);
}

// The organizers' Point_Transformer up to the latent (prefix transformer./pct.).
void pct_encoder(Counter& c, const std::string& p, const models::ModelConfig& m, double b,
                 double n) {
  const double e = m.embed;
  c.gemm(p + ".conv1", e, 3, b * n, Grad::kRawInput);
  c.gemm(p + ".conv2", e, e, b * n);
  for (int i = 1; i <= 4; ++i) sa_layer(c, p + ".sa" + std::to_string(i), e, n, b);
  c.gemm(p + ".conv_fuse.0", m.fuse, 4 * e, b * n);
  c.gemm(p + ".linear1", m.hidden1, m.fuse, b);
  c.gemm(p + ".linear2", m.hidden2, m.hidden1, b);
  c.gemm(p + ".linear3", m.feat, m.hidden2, b);
}

void skeleton_mlp(Counter& c, const models::ModelConfig& m, double b) {
  c.gemm("mlp.0", m.mlp_hidden, m.feat, b);
  c.gemm("mlp.3", 3.0 * m.num_joints, m.mlp_hidden, b);
}

// MLP encoder: Linear(in→hidden) BN ReLU Linear(hidden→out) BN ReLU over `cols` columns.
void mlp_encoder(Counter& c, const std::string& p, double in, double hidden, double out,
                 double cols) {
  c.gemm(p + ".encoder.0", hidden, in, cols);
  c.gemm(p + ".encoder.3", out, hidden, cols);
}

void ptcnn_backbone(Counter& c, const models::ModelConfig& m, double b, double n) {
  const double s = m.stem, l1 = m.local1, l2 = m.local2, k = m.nsample;
  const double g0 = b * m.npoint1 * k, g1 = b * m.npoint2 * k, s2 = b * m.npoint2;
  c.gemm("backbone.conv1", s, 3, b * n, Grad::kRawInput);
  c.gemm("backbone.conv2", s, s, b * n);
  c.gemm("backbone.gather_local_0.conv1", l1, 2 * s, g0);
  c.gemm("backbone.gather_local_0.conv2", l1, l1, g0);
  c.gemm("backbone.gather_local_1.conv1", l2, 2 * l1, g1);
  c.gemm("backbone.gather_local_1.conv2", l2, l2, g1);
  c.gemm("backbone.pt_last.conv1", l2, l2, s2);
  c.gemm("backbone.pt_last.conv_pos", l2, 3, s2, Grad::kRawInput);
  for (int i = 1; i <= 4; ++i)
    sa_layer(c, "backbone.pt_last.sa" + std::to_string(i), l2, m.npoint2, b);
  c.gemm("backbone.conv_fuse.0", m.fuse, 5 * l2, s2);
}

}  // namespace

std::vector<FlopTerm> flop_terms(const models::ModelConfig& m, long batch, long points) {
  Counter c;
  const auto b = static_cast<double>(batch), n = static_cast<double>(points);
  const double j = m.num_joints;
  if (m.model == "pct-baseline-skeleton") {
    pct_encoder(c, "transformer", m, b, n);
    skeleton_mlp(c, m, b);
  } else if (m.model == "pct-baseline-skin") {
    pct_encoder(c, "pct", m, b, n);
    mlp_encoder(c, "vertex_mlp", 3 + m.feat, m.mlp_hidden, m.feat, b * n);
    mlp_encoder(c, "joint_mlp", 3 + m.feat, m.mlp_hidden, m.feat, b * j);
    c.add("similarity(J^T V)", 2.0 * j * m.feat * n * b);
  } else if (m.model == "ptcnn-skeleton") {
    ptcnn_backbone(c, m, b, n);
    const double e = m.fuse, keys = m.npoint2;
    c.gemm("attention.q_proj", e, e, b * j);
    c.gemm("attention.k_proj", e, e, b * keys);
    c.gemm("attention.v_proj", e, e, b * keys);
    c.add("attention.scores", 2.0 * j * keys * e * b);  // summed over heads: d·H = E
    c.add("attention.context", 2.0 * j * keys * e * b);
    c.gemm("attention.out_proj", e, e, b * j);
    c.gemm("mlp_head.0", m.head_hidden, e, b * j);
    c.gemm("mlp_head.2", 3, m.head_hidden, b * j);
  } else if (m.model == "ptcnn-noattn-skeleton") {
    ptcnn_backbone(c, m, b, n);
    c.gemm("backbone.linear1", m.hidden1, m.fuse, b);
    c.gemm("backbone.linear2", m.hidden2, m.hidden1, b);
    c.gemm("backbone.linear3", m.feat, m.hidden2, b);
    skeleton_mlp(c, m, b);
  } else if (m.model == "ptcnn-vote-skeleton" || m.model == "ptcnn-refine-skeleton") {
    ptcnn_backbone(c, m, b, n);
    const double s = m.npoint2;
    c.gemm("vote_head.0", m.head_hidden, m.fuse, b * s);
    c.gemm("vote_head.3", 4.0 * j, m.head_hidden, b * s);
    c.add("vote(softmax, weighted sum)", 8.0 * j * s * b);
    if (m.model == "ptcnn-refine-skeleton") {
      c.gemm("refine_head.3", 4.0 * j, m.head_hidden, b * s);
      c.add("refine vote(locality, softmax, weighted sum)", 16.0 * j * s * b);
    }
  } else if (m.model == "ptcnn-skin" || m.model == "ptcnn-bone-skin") {
    ptcnn_backbone(c, m, b, n);
    c.add("interpolation(k=" + std::to_string(m.interp_k) + ")",
          2.0 * m.interp_k * m.fuse * n * b, Grad::kInterp);
    mlp_encoder(c, "vertex_mlp", 3.0 + m.stem + m.fuse, m.skin_hidden, m.skin_feat, b * n);
    mlp_encoder(c, "joint_mlp", 3.0 + m.fuse, m.skin_hidden, m.skin_feat, b * j);
    c.add("similarity(J^T V)", 2.0 * j * m.skin_feat * n * b);
    if (m.model == "ptcnn-bone-skin") c.add("bone_distance (~1.5 segments a joint)", 1.5 * 20.0 * j * n * b);
  } else {
    throw std::invalid_argument("flop_terms: unknown model \"" + m.model + "\"");
  }
  return c.take();
}

double total_flops(const std::vector<FlopTerm>& terms, bool train) {
  double sum = 0;
  for (const auto& t : terms) sum += train ? t.train : t.forward;
  return sum;
}

}  // namespace autorig::bench
