"""PyTorch reference implementation of docs/models.md (the oracle for the C++ engine).

Run with Debian's interpreter, /usr/bin/python3 (torch 1.13, numpy), in float64.

Every module's attribute names give exactly the state_dict names documented in
docs/models.md, and the widths come from a config dict whose keys are the ModelConfig
field names (core/models/model_config.h).  Tensors here use PyTorch's usual layouts:
point features (B, C, N), point sets (B, N, 3), per-sample vectors (B, C).

Index computations (FPS, kNN) are done in numpy on float64 coordinates; they are not
differentiable and are fully deterministic (FPS starts at index 0, argmax takes the first
index on ties; kNN is a stable ascending sort, ties by lower index).
"""

import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

# Defaults of ModelConfig (core/models/model_config.h): the full-size networks.
DEFAULT_CONFIG = {
    "model": "ptcnn-skeleton",
    "num_joints": 22,
    "seed": 0,
    "embed": 128,
    "fuse": 1024,
    "hidden1": 512,
    "hidden2": 256,
    "feat": 256,
    "mlp_hidden": 512,
    "dropout": 0.5,
    "stem": 64,
    "local1": 128,
    "local2": 256,
    "npoint1": 512,
    "npoint2": 256,
    "nsample": 32,
    "heads": 8,
    "head_hidden": 512,
    "attn_dropout": 0.0,
    "skin_feat": 256,
    "skin_hidden": 512,
    "interp_k": 3,
}

# A model's position here seeds its fixture (make_fixtures.py): new models go at the end.
MODEL_NAMES = ("pct-baseline-skeleton", "ptcnn-skeleton", "ptcnn-noattn-skeleton",
               "pct-baseline-skin", "ptcnn-skin", "ptcnn-vote-skeleton", "ptcnn-bone-skin",
               "ptcnn-refine-skeleton")


def full_config(overrides):
    unknown = set(overrides) - set(DEFAULT_CONFIG)
    if unknown:
        raise ValueError(f"unknown config keys: {sorted(unknown)}")
    cfg = dict(DEFAULT_CONFIG)
    cfg.update(overrides)
    return cfg


def conv(cin, cout, bias):
    """Kernel-1 Conv1d (the same GEMM as Linear in the C++ engine)."""
    return nn.Conv1d(cin, cout, kernel_size=1, bias=bias)


# ----------------------------------------------------------------------------------------
# Sampling and grouping (no gradients through indices)


def farthest_point_sample(xyz, npoint):
    """xyz: (B, N, 3) tensor → (B, S) int64 indices.  Start at 0, first index on ties."""
    pts = xyz.detach().cpu().numpy().astype(np.float64)
    B, N, _ = pts.shape
    if npoint > N:
        raise ValueError(f"FPS: {npoint} samples from {N} points")
    out = np.zeros((B, npoint), dtype=np.int64)
    for b in range(B):
        dist = np.full(N, np.inf)
        farthest = 0
        for i in range(npoint):
            out[b, i] = farthest
            d = ((pts[b] - pts[b, farthest]) ** 2).sum(-1)
            dist = np.minimum(dist, d)
            farthest = int(np.argmax(dist))  # numpy: first maximal index
    return torch.from_numpy(out)


def knn(xyz, centres, k):
    """For each centre (B, S, 3) the k nearest points of xyz (B, N, 3): (B, S, k) int64,
    ascending squared distance, ties by lower index (stable sort)."""
    p = xyz.detach().cpu().numpy().astype(np.float64)
    c = centres.detach().cpu().numpy().astype(np.float64)
    # Direct differences, not |a|²+|b|²−2a·b: a centre's distance to itself is exactly 0.
    d = ((c[:, :, None, :] - p[:, None, :, :]) ** 2).sum(-1)  # (B, S, N)
    idx = np.argsort(d, axis=-1, kind="stable")[:, :, :k]
    return torch.from_numpy(np.ascontiguousarray(idx))


def gather_points(x, idx):
    """x: (B, N, D), idx: (B, ...) int64 → (B, ..., D)."""
    B = x.shape[0]
    flat = idx.reshape(B, -1)
    out = torch.gather(x, 1, flat.unsqueeze(-1).expand(-1, -1, x.shape[-1]))
    return out.reshape(*idx.shape, x.shape[-1])


def sample_and_group(npoint, nsample, xyz, feats):
    """xyz: (B, N, 3), feats: (B, N, D) →
    new_xyz (B, S, 3), grouped (B, S, K, 2D) = [f(neighbour) − f(centre), f(centre)]."""
    fps_idx = farthest_point_sample(xyz, npoint)  # (B, S)
    new_xyz = gather_points(xyz, fps_idx)  # (B, S, 3)
    idx = knn(xyz, new_xyz, nsample)  # (B, S, K)
    grouped = gather_points(feats, idx)  # (B, S, K, D)
    centre = gather_points(feats, fps_idx).unsqueeze(2)  # (B, S, 1, D)
    new_feats = torch.cat([grouped - centre, centre.expand(-1, -1, nsample, -1)], dim=-1)
    return new_xyz, new_feats


# ----------------------------------------------------------------------------------------
# Shared blocks


class SA_Layer(nn.Module):
    """The organizers' offset attention; x: (B, C, N), xyz: (B, 3, N) → (B, C, N)."""

    def __init__(self, channels):
        super().__init__()
        self.q_conv = conv(channels, channels // 4, bias=False)
        self.k_conv = conv(channels, channels // 4, bias=False)
        self.v_conv = conv(channels, channels, bias=True)
        self.trans_conv = conv(channels, channels, bias=True)
        self.after_norm = nn.BatchNorm1d(channels)
        self.xyz_proj = conv(3, channels, bias=False)

    def forward(self, x, xyz):
        h = x + self.xyz_proj(xyz)
        q = self.q_conv(h).permute(0, 2, 1)  # (B, N, C/4)
        k = self.k_conv(h)  # (B, C/4, N)
        v = self.v_conv(h)  # (B, C, N)
        energy = torch.bmm(q, k)  # (B, N, N): energy[i, j] = q_i · k_j
        attn = torch.softmax(energy, dim=-1)
        attn = attn / (1e-9 + attn.sum(dim=1, keepdim=True))  # columns over queries
        x_r = torch.bmm(v, attn)  # (B, C, N)
        return h + F.relu(self.after_norm(self.trans_conv(h - x_r)))


class Local_op(nn.Module):
    """grouped (B, S, K, D) → (B, out, S): two Conv+BN+ReLU, max over the K members."""

    def __init__(self, in_channels, out_channels):
        super().__init__()
        self.conv1 = conv(in_channels, out_channels, bias=False)
        self.conv2 = conv(out_channels, out_channels, bias=False)
        self.bn1 = nn.BatchNorm1d(out_channels)
        self.bn2 = nn.BatchNorm1d(out_channels)

    def forward(self, x):
        b, s, k, d = x.shape
        x = x.permute(0, 1, 3, 2).reshape(b * s, d, k)  # BN over all B·S·K columns
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = x.max(dim=2).values  # (B·S, out)
        return x.reshape(b, s, -1).permute(0, 2, 1)


class Point_Transformer_Last(nn.Module):
    """x: (B, C, S), xyz: (B, 3, S) → (B, 4C, S)."""

    def __init__(self, channels):
        super().__init__()
        self.conv1 = conv(channels, channels, bias=False)
        self.bn1 = nn.BatchNorm1d(channels)
        self.conv_pos = conv(3, channels, bias=False)
        self.sa1 = SA_Layer(channels)
        self.sa2 = SA_Layer(channels)
        self.sa3 = SA_Layer(channels)
        self.sa4 = SA_Layer(channels)

    def forward(self, x, xyz):
        h0 = F.relu(self.bn1(self.conv1(x))) + self.conv_pos(xyz)
        x1 = self.sa1(h0, xyz)
        x2 = self.sa2(x1, xyz)
        x3 = self.sa3(x2, xyz)
        x4 = self.sa4(x3, xyz)
        return torch.cat([x1, x2, x3, x4], dim=1)


class MultiheadAttention(nn.Module):
    """Report appendix 1.  query: (B, Nq, E), kv: (B, Nk, E) → (B, Nq, E)."""

    def __init__(self, embed_dim, num_heads, dropout):
        super().__init__()
        if embed_dim % num_heads != 0:
            raise ValueError("embed_dim must be divisible by num_heads")
        self.num_heads = num_heads
        self.head_dim = embed_dim // num_heads
        self.q_proj = nn.Linear(embed_dim, embed_dim)
        self.k_proj = nn.Linear(embed_dim, embed_dim)
        self.v_proj = nn.Linear(embed_dim, embed_dim)
        self.out_proj = nn.Linear(embed_dim, embed_dim)
        self.dropout = nn.Dropout(dropout)

    def _heads(self, x):  # (B, L, E) → (B, H, L, d); head h owns channels [h·d, (h+1)·d)
        b, l, _ = x.shape
        return x.reshape(b, l, self.num_heads, self.head_dim).permute(0, 2, 1, 3)

    def forward(self, query, kv):
        q = self._heads(self.q_proj(query))
        k = self._heads(self.k_proj(kv))
        v = self._heads(self.v_proj(kv))
        scores = torch.matmul(q, k.transpose(-1, -2)) * self.head_dim ** -0.5  # (B, H, Nq, Nk)
        probs = self.dropout(torch.softmax(scores, dim=-1))
        ctx = torch.matmul(probs, v)  # (B, H, Nq, d)
        b, _, nq, _ = ctx.shape
        ctx = ctx.permute(0, 2, 1, 3).reshape(b, nq, -1)
        return self.out_proj(ctx)


def point_mlp(encoder, x):
    """Applies a Linear/BN Sequential to (B, N, C) with BN statistics over all B·N rows."""
    b, n, c = x.shape
    return encoder(x.reshape(b * n, c)).reshape(b, n, -1)


class MLP(nn.Module):
    """The organizers' MLP: encoder = Linear BN ReLU Linear BN ReLU (names encoder.0/1/3/4)."""

    def __init__(self, in_dim, hidden, out_dim):
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Linear(in_dim, hidden), nn.BatchNorm1d(hidden), nn.ReLU(),
            nn.Linear(hidden, out_dim), nn.BatchNorm1d(out_dim), nn.ReLU())

    def forward(self, x):  # (B, N, in) → (B, N, out)
        return point_mlp(self.encoder, x)


def global_head_init(m, cfg):
    """The baseline's global head on a (B, fuse) vector, registered on the module m that owns
    the names: linear1 (no bias) bn6 ReLU dp1, linear2 bn7 ReLU dp2, linear3 → (B, feat)."""
    m.linear1 = nn.Linear(cfg["fuse"], cfg["hidden1"], bias=False)
    m.bn6 = nn.BatchNorm1d(cfg["hidden1"])
    m.dp1 = nn.Dropout(cfg["dropout"])
    m.linear2 = nn.Linear(cfg["hidden1"], cfg["hidden2"])
    m.bn7 = nn.BatchNorm1d(cfg["hidden2"])
    m.dp2 = nn.Dropout(cfg["dropout"])
    m.linear3 = nn.Linear(cfg["hidden2"], cfg["feat"])


def global_head(m, g):
    g = m.dp1(F.relu(m.bn6(m.linear1(g))))
    g = m.dp2(F.relu(m.bn7(m.linear2(g))))
    return m.linear3(g)


def skeleton_mlp(cfg):
    """mlp.0 Linear(feat→mlp_hidden), mlp.1 BN, ReLU, mlp.3 Linear(mlp_hidden→3J)."""
    return nn.Sequential(
        nn.Linear(cfg["feat"], cfg["mlp_hidden"]), nn.BatchNorm1d(cfg["mlp_hidden"]), nn.ReLU(),
        nn.Linear(cfg["mlp_hidden"], 3 * cfg["num_joints"]))


# ----------------------------------------------------------------------------------------
# pct-baseline


class Point_Transformer(nn.Module):
    """The organizers' encoder (prefix transformer. / pct.): points (B, N, 3) → (B, feat)."""

    def __init__(self, cfg):
        super().__init__()
        e = cfg["embed"]
        self.conv1 = conv(3, e, bias=False)
        self.conv2 = conv(e, e, bias=False)
        self.bn1 = nn.BatchNorm1d(e)
        self.bn2 = nn.BatchNorm1d(e)
        self.sa1 = SA_Layer(e)
        self.sa2 = SA_Layer(e)
        self.sa3 = SA_Layer(e)
        self.sa4 = SA_Layer(e)
        self.conv_fuse = nn.Sequential(conv(4 * e, cfg["fuse"], bias=False),
                                       nn.BatchNorm1d(cfg["fuse"]), nn.LeakyReLU(0.2))
        global_head_init(self, cfg)

    def forward(self, points):
        xyz = points.permute(0, 2, 1)  # (B, 3, N)
        x = F.relu(self.bn1(self.conv1(xyz)))
        x = F.relu(self.bn2(self.conv2(x)))
        x1 = self.sa1(x, xyz)
        x2 = self.sa2(x1, xyz)
        x3 = self.sa3(x2, xyz)
        x4 = self.sa4(x3, xyz)
        x = self.conv_fuse(torch.cat([x1, x2, x3, x4], dim=1))  # (B, fuse, N)
        g = x.max(dim=2).values  # (B, fuse)
        return global_head(self, g)


class PctBaselineSkeleton(nn.Module):
    kind = "skeleton"

    def __init__(self, cfg):
        super().__init__()
        self.num_joints = cfg["num_joints"]
        self.transformer = Point_Transformer(cfg)
        self.mlp = skeleton_mlp(cfg)

    def forward(self, points):  # (B, N, 3) → (B, J, 3)
        out = self.mlp(self.transformer(points))
        return out.reshape(points.shape[0], self.num_joints, 3)


def skin_softmax(v, j, d):
    """v: (B, N, d), j: (B, J, d) → (B, N, J), softmax over joints of j·v / √d."""
    return torch.softmax(torch.bmm(v, j.transpose(1, 2)) / math.sqrt(d), dim=-1)


class PctBaselineSkin(nn.Module):
    kind = "skin"

    def __init__(self, cfg):
        super().__init__()
        self.feat = cfg["feat"]
        self.pct = Point_Transformer(cfg)
        self.vertex_mlp = MLP(3 + cfg["feat"], cfg["mlp_hidden"], cfg["feat"])
        self.joint_mlp = MLP(3 + cfg["feat"], cfg["mlp_hidden"], cfg["feat"])

    def forward(self, points, joints):  # (B, N, 3), (B, J, 3) → (B, N, J)
        latent = F.relu(self.pct(points))  # (B, feat)
        n, nj = points.shape[1], joints.shape[1]
        v = self.vertex_mlp(torch.cat([points, latent.unsqueeze(1).expand(-1, n, -1)], dim=-1))
        j = self.joint_mlp(torch.cat([joints, latent.unsqueeze(1).expand(-1, nj, -1)], dim=-1))
        return skin_softmax(v, j, self.feat)


# ----------------------------------------------------------------------------------------
# PTCNN


class PtcnnBackbone(nn.Module):
    """points (B, N, 3) → F (B, fuse, S2), xyz₂ (B, S2, 3), f0 (B, stem, N)."""

    def __init__(self, cfg, global_head=False):
        super().__init__()
        self.cfg = cfg
        s, l1, l2 = cfg["stem"], cfg["local1"], cfg["local2"]
        self.conv1 = conv(3, s, bias=False)
        self.conv2 = conv(s, s, bias=False)
        self.bn1 = nn.BatchNorm1d(s)
        self.bn2 = nn.BatchNorm1d(s)
        self.gather_local_0 = Local_op(2 * s, l1)
        self.gather_local_1 = Local_op(2 * l1, l2)
        self.pt_last = Point_Transformer_Last(l2)
        self.conv_fuse = nn.Sequential(conv(5 * l2, cfg["fuse"], bias=False),
                                       nn.BatchNorm1d(cfg["fuse"]), nn.LeakyReLU(0.2))
        if global_head:
            global_head_init(self, cfg)

    def forward(self, points):
        cfg = self.cfg
        xyz = points.permute(0, 2, 1)  # (B, 3, N)
        f0 = F.relu(self.bn1(self.conv1(xyz)))
        f0 = F.relu(self.bn2(self.conv2(f0)))  # (B, stem, N)
        xyz1, g0 = sample_and_group(cfg["npoint1"], cfg["nsample"], points, f0.permute(0, 2, 1))
        feature_0 = self.gather_local_0(g0)  # (B, local1, S1)
        xyz2, g1 = sample_and_group(cfg["npoint2"], cfg["nsample"], xyz1,
                                    feature_0.permute(0, 2, 1))
        feature_1 = self.gather_local_1(g1)  # (B, local2, S2)
        x = self.pt_last(feature_1, xyz2.permute(0, 2, 1))  # (B, 4·local2, S2)
        fused = self.conv_fuse(torch.cat([x, feature_1], dim=1))  # (B, fuse, S2)
        return fused, xyz2, f0


class PtcnnSkeleton(nn.Module):
    kind = "skeleton"

    def __init__(self, cfg):
        super().__init__()
        self.backbone = PtcnnBackbone(cfg)
        self.joint_queries = nn.Parameter(torch.randn(1, cfg["num_joints"], cfg["fuse"]))
        self.attention = MultiheadAttention(cfg["fuse"], cfg["heads"], cfg["attn_dropout"])
        self.mlp_head = nn.Sequential(nn.Linear(cfg["fuse"], cfg["head_hidden"]), nn.ReLU(),
                                      nn.Linear(cfg["head_hidden"], 3))

    def forward(self, points):  # (B, N, 3) → (B, J, 3)
        fused, _, _ = self.backbone(points)
        b = points.shape[0]
        q = self.joint_queries.expand(b, -1, -1)  # (B, J, E)
        att = self.attention(q, fused.permute(0, 2, 1))  # keys: the S2 points
        return self.mlp_head(att)


class PtcnnNoattnSkeleton(nn.Module):
    kind = "skeleton"

    def __init__(self, cfg):
        super().__init__()
        self.num_joints = cfg["num_joints"]
        self.backbone = PtcnnBackbone(cfg, global_head=True)
        self.mlp = skeleton_mlp(cfg)

    def forward(self, points):
        fused, _, _ = self.backbone(points)
        g = global_head(self.backbone, fused.max(dim=2).values)  # (B, feat)
        return self.mlp(g).reshape(points.shape[0], self.num_joints, 3)


class PtcnnVoteSkeleton(nn.Module):
    """Every sampled point votes for every joint: itself plus an offset, weighed by a
    per-joint softmax over the sample's points (core/nn/joint_vote.h)."""
    kind = "skeleton"

    def __init__(self, cfg):
        super().__init__()
        j = cfg["num_joints"]
        self.backbone = PtcnnBackbone(cfg)
        self.vote_head = nn.Sequential(conv(cfg["fuse"], cfg["head_hidden"], bias=False),
                                       nn.BatchNorm1d(cfg["head_hidden"]), nn.ReLU(),
                                       conv(cfg["head_hidden"], 4 * j, bias=True))

    def forward(self, points):  # (B, N, 3) → (B, J, 3)
        fused, xyz2, _ = self.backbone(points)  # (B, fuse, S), (B, S, 3)
        return joint_vote(self.vote_head(fused), xyz2)


def joint_vote(votes, xyz, bias=None):
    """votes (B, 4J, S), xyz (B, S, 3), bias (B, J, S) or None → joints (B, J, 3)."""
    b, four_j, s = votes.shape
    j = four_j // 4
    logits = votes[:, :j, :] if bias is None else votes[:, :j, :] + bias
    w = torch.softmax(logits, dim=2)  # (B, J, S): over the points
    offsets = votes[:, j:, :].reshape(b, j, 3, s)  # (B, J, 3, S)
    proposals = xyz.permute(0, 2, 1).unsqueeze(1) + offsets  # (B, J, 3, S)
    return (proposals * w.unsqueeze(2)).sum(3)


REFINE_SIGMA = 0.1  # PtcnnVoteSkeleton::kRefineSigma


class PtcnnRefineSkeleton(PtcnnVoteSkeleton):
    """A second vote from the same hidden features, biased to the points near the first
    estimate: −|xyz_s − ĵ_j|² / (2σ²) on its logits."""

    def __init__(self, cfg):
        super().__init__(cfg)
        self.refine_head = nn.ModuleDict({"3": conv(cfg["head_hidden"], 4 * cfg["num_joints"], bias=True)})

    def forward(self, points):
        fused, xyz2, _ = self.backbone(points)
        h = self.vote_head[:3](fused)  # (B, head_hidden, S)
        coarse = joint_vote(self.vote_head[3](h), xyz2)  # (B, J, 3)
        locality = -((xyz2.unsqueeze(1) - coarse.unsqueeze(2)) ** 2).sum(-1) / (2 * REFINE_SIGMA ** 2)
        return joint_vote(self.refine_head["3"](h), xyz2, locality)


def interpolation_weights(points, sampled, k):
    """Inverse squared distance weights of each point (B, N, 3) over its k nearest sampled
    points (B, S, 3): idx (B, N, k), w (B, N, k) summing to 1.  Depends on xyz only."""
    idx = knn(sampled, points, k)
    p = points.detach().cpu().numpy()
    s = sampled.detach().cpu().numpy()
    nb = np.take_along_axis(s[:, None, :, :], idx.numpy()[..., None], axis=2)  # (B, N, k, 3)
    d2 = ((nb - p[:, :, None, :]) ** 2).sum(-1)
    w = 1.0 / (d2 + 1e-8)
    w = w / w.sum(-1, keepdims=True)
    return idx, torch.from_numpy(w).to(points.dtype)


class PtcnnSkin(nn.Module):
    kind = "skin"

    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        self.backbone = PtcnnBackbone(cfg)
        self.vertex_mlp = MLP(3 + cfg["stem"] + cfg["fuse"], cfg["skin_hidden"], cfg["skin_feat"])
        self.joint_mlp = MLP(3 + cfg["fuse"], cfg["skin_hidden"], cfg["skin_feat"])

    def features(self, points, joints):  # → V (B, N, d), J (B, J, d)
        fused, xyz2, f0 = self.backbone(points)  # (B, fuse, S2), (B, S2, 3), (B, stem, N)
        idx, w = interpolation_weights(points, xyz2, self.cfg["interp_k"])
        nbr = gather_points(fused.permute(0, 2, 1), idx)  # (B, N, k, fuse)
        interp = (nbr * w.unsqueeze(-1)).sum(2)  # (B, N, fuse)
        v = self.vertex_mlp(torch.cat([points, f0.permute(0, 2, 1), interp], dim=-1))
        g = fused.max(dim=2).values  # (B, fuse)
        nj = joints.shape[1]
        j = self.joint_mlp(torch.cat([joints, g.unsqueeze(1).expand(-1, nj, -1)], dim=-1))
        return v, j

    def forward(self, points, joints):
        return skin_softmax(*self.features(points, joints), self.cfg["skin_feat"])


# rig::kParents (core/rig/skeleton.h).
PARENTS = (-1, 0, 1, 2, 3, 4, 3, 6, 7, 8, 3, 10, 11, 12, 0, 14, 15, 16, 0, 18, 19, 20)


def bone_distances(points, joints):
    """Squared distance of every point (B, N, 3) to every joint's bones (B, J, 3): the
    segments to its children, the nearest one; a leaf, the joint itself → (B, N, J)."""
    out = []
    for j in range(joints.shape[1]):
        children = [c for c, p in enumerate(PARENTS) if p == j] or [j]
        a = joints[:, j:j + 1, :]  # (B, 1, 3)
        best = None
        for c in children:
            ab = joints[:, c:c + 1, :] - a
            len2 = (ab * ab).sum(-1, keepdim=True)  # (B, 1, 1)
            t = ((points - a) * ab).sum(-1, keepdim=True) / torch.where(len2 > 0, len2, torch.ones_like(len2))
            t = torch.where(len2 > 0, t.clamp(0.0, 1.0), torch.zeros_like(t))  # (B, N, 1)
            d = ((a + t * ab - points) ** 2).sum(-1)  # (B, N)
            best = d if best is None else torch.minimum(best, d)
        out.append(best)
    return torch.stack(out, dim=-1)


BONE_PRIOR_UNIT = 1e4  # PtcnnSkin::kBonePriorUnit


class PtcnnBoneSkin(PtcnnSkin):
    """ptcnn-skin with a bone-distance prior on the logits: softmax(Jᵀ V / √d − unit·θ·D)."""

    def __init__(self, cfg):
        super().__init__(cfg)
        self.bone_prior = nn.Module()
        self.bone_prior.scale = nn.Parameter(torch.zeros(1, 1))

    def forward(self, points, joints):
        v, j = self.features(points, joints)
        logits = torch.bmm(v, j.transpose(1, 2)) / math.sqrt(self.cfg["skin_feat"])
        logits = logits - BONE_PRIOR_UNIT * self.bone_prior.scale[0, 0] * bone_distances(points, joints)
        return torch.softmax(logits, dim=-1)


_REGISTRY = {
    "pct-baseline-skeleton": PctBaselineSkeleton,
    "pct-baseline-skin": PctBaselineSkin,
    "ptcnn-skeleton": PtcnnSkeleton,
    "ptcnn-noattn-skeleton": PtcnnNoattnSkeleton,
    "ptcnn-vote-skeleton": PtcnnVoteSkeleton,
    "ptcnn-refine-skeleton": PtcnnRefineSkeleton,
    "ptcnn-bone-skin": PtcnnBoneSkin,
    "ptcnn-skin": PtcnnSkin,
}


def make_model(cfg):
    """cfg: dict of ModelConfig fields (missing keys take the defaults) → float64 module."""
    cfg = full_config(cfg)
    if cfg["model"] not in _REGISTRY:
        raise ValueError(f"unknown model {cfg['model']!r}; known: {sorted(_REGISTRY)}")
    return _REGISTRY[cfg["model"]](cfg).double()
