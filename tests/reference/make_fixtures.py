"""Writes the parity fixtures under tests/fixtures/ from the oracle (oracle.py).

    /usr/bin/python3 tests/reference/make_fixtures.py          (what `make fixtures` runs)

Layout and memory rules: tests/reference/README.md.  Every .npy is float64 and its flat
C-order memory equals the C++ engine's column-major memory of the same tensor.
Deterministic: fixed seeds, one torch thread; rerunning rewrites identical files.
"""

import argparse
import json
import os
import shutil
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import oracle  # noqa: E402

# The reduced widths of every model fixture (ModelConfig field names).
REDUCED = {
    "num_joints": 22,
    "seed": 0,
    "embed": 16,
    "fuse": 64,
    "hidden1": 32,
    "hidden2": 16,
    "feat": 16,
    "mlp_hidden": 32,
    "dropout": 0.0,
    "stem": 8,
    "local1": 16,
    "local2": 32,
    "npoint1": 32,
    "npoint2": 16,
    "nsample": 8,
    "heads": 4,
    "head_hidden": 32,
    "attn_dropout": 0.0,
    "skin_feat": 16,
    "skin_hidden": 32,
    "interp_k": 3,
}
BATCH = 2
POINTS = 64


def cpp_layout(name, t):
    """A parameter (or its gradient) as an array whose C-order memory is the C++ matrix's
    column-major memory: Conv1d (out,in,1) and Linear (out,in) weights → W.T (in,out);
    vectors and joint_queries (1,J,E) unchanged."""
    a = t.detach().cpu().numpy().astype(np.float64)
    if name.endswith(".weight") and a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0].T
    elif name.endswith(".weight") and a.ndim == 2:
        a = a.T
    return np.ascontiguousarray(a)


def save(path, array):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.save(path, np.ascontiguousarray(np.asarray(array, dtype=np.float64)))


def save_tensor(path, t):
    save(path, t.detach().cpu().numpy())


def batchnorms(module):
    return [m for m in module.modules() if isinstance(m, torch.nn.BatchNorm1d)]


def randomize_batchnorm(module, rng, run=None):
    """Non-trivial BN affine parameters and running statistics (var > 0), so that eval mode
    and a forgotten weight or bias are visible in the outputs.

    With `run` (a closure calling the module's forward), the running statistics start from
    the batch statistics of one train-mode pass over the fixture's inputs, then are perturbed:
    eval-mode activations keep a realistic scale instead of being swamped by random offsets
    (which made the eval skin weights nearly uniform)."""
    with torch.no_grad():
        if run is not None:
            module.train()
            for m in batchnorms(module):
                m.momentum = 1.0  # running ← this batch's statistics
            run()
            for m in batchnorms(module):
                m.momentum = 0.1
                m.num_batches_tracked.zero_()
        for m in batchnorms(module):
            c = m.num_features
            m.weight.copy_(torch.from_numpy(rng.uniform(0.5, 1.5, c)))
            m.bias.copy_(torch.from_numpy(rng.normal(0.0, 0.2, c)))
            if run is None:
                m.running_mean.copy_(torch.from_numpy(rng.normal(0.0, 0.5, c)))
                m.running_var.copy_(torch.from_numpy(rng.uniform(0.5, 2.0, c)))
            else:
                # Floor the variance at a tenth of the layer's mean second moment: the
                # per-sample heads see only B = 2 columns, whose variance can be ~0.
                floor = max(1e-4, 0.1 * float((m.running_var + m.running_mean.square()).mean()))
                std = m.running_var.clamp(min=floor).sqrt()
                m.running_mean.add_(std * torch.from_numpy(rng.normal(0.0, 0.3, c)))
                m.running_var.copy_(std.square() * torch.from_numpy(rng.uniform(0.6, 1.6, c)))


def buffers_of(module):
    return {n: b for n, b in module.named_buffers() if not n.endswith("num_batches_tracked")}


def write_state(out, module):
    for name, p in module.named_parameters():
        save(os.path.join(out, "params", name + ".npy"), cpp_layout(name, p))
    for name, b in buffers_of(module).items():
        save_tensor(os.path.join(out, "buffers", name + ".npy"), b)


def write_after(out, module):
    for name, b in buffers_of(module).items():
        save_tensor(os.path.join(out, "buffers_after", name + ".npy"), b)
    for name, p in module.named_parameters():
        if p.grad is None:
            raise RuntimeError(f"no gradient for {name}")
        save(os.path.join(out, "grads", name + ".npy"), cpp_layout(name, p.grad))


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=2, sort_keys=True)
        f.write("\n")


def fresh_dir(path):
    if os.path.isdir(path):
        shutil.rmtree(path)
    os.makedirs(path)


def make_model_fixture(root, name, index):
    out = os.path.join(root, name)
    fresh_dir(out)
    cfg = oracle.full_config(dict(REDUCED, model=name))
    write_json(os.path.join(out, "config.json"), dict(cfg, batch=BATCH, points=POINTS))

    torch.manual_seed(1000 + index)
    rng = np.random.default_rng(2024 + index)
    model = oracle.make_model(cfg)

    points = torch.from_numpy(rng.uniform(-1.0, 1.0, (BATCH, POINTS, 3)))  # (B, N, 3)
    save_tensor(os.path.join(out, "points.npy"), points)
    skin = model.kind == "skin"
    if skin:
        joints = torch.from_numpy(rng.uniform(-1.0, 1.0, (BATCH, cfg["num_joints"], 3)))
        save_tensor(os.path.join(out, "joints.npy"), joints)
    run = (lambda: model(points, joints)) if skin else (lambda: model(points))

    randomize_batchnorm(model, rng, run)
    if hasattr(model, "bone_prior"):  # a weight of 2 on D: the prior visibly shapes the skin
        with torch.no_grad():
            model.bone_prior.scale.fill_(2.0 / oracle.BONE_PRIOR_UNIT)
    write_state(out, model)

    # Eval first, with the initial running statistics (eval does not change them).
    model.eval()
    with torch.no_grad():
        save_tensor(os.path.join(out, "output_eval.npy"), run())

    model.train()
    if skin:
        joints.requires_grad_(True)
    output = run()  # skeleton (B, J, 3), skin (B, N, J)
    save_tensor(os.path.join(out, "output.npy"), output)
    upstream = torch.from_numpy(rng.normal(0.0, 1.0, tuple(output.shape)))
    save_tensor(os.path.join(out, "grad_output.npy"), upstream)
    (output * upstream).sum().backward()
    write_after(out, model)
    if skin:
        save_tensor(os.path.join(out, "grad_joints.npy"), joints.grad)


class Holder(torch.nn.Module):
    """Gives an op a state_dict prefix (sa., attention., bn.)."""

    def __init__(self, attr, module):
        super().__init__()
        setattr(self, attr, module)


def run_op_fixture(out, module, rng, inputs, forward):
    """inputs: name → tensor already in C++ memory order; forward(**inputs) → output in C++
    memory order.  Writes params/buffers, output_eval, output, grad_output, grads,
    buffers_after and grad_<input> for every input that requires a gradient."""
    randomize_batchnorm(module, rng)
    write_state(out, module)
    for k, v in inputs.items():
        save_tensor(os.path.join(out, k + ".npy"), v)
    module.eval()
    with torch.no_grad():
        save_tensor(os.path.join(out, "output_eval.npy"), forward(**inputs))
    module.train()
    output = forward(**inputs)
    save_tensor(os.path.join(out, "output.npy"), output)
    upstream = torch.from_numpy(rng.normal(0.0, 1.0, tuple(output.shape)))
    save_tensor(os.path.join(out, "grad_output.npy"), upstream)
    (output * upstream).sum().backward()
    write_after(out, module)
    for k, v in inputs.items():
        if v.requires_grad:
            save_tensor(os.path.join(out, "grad_" + k + ".npy"), v.grad)


def make_op_fixtures(root):
    ops = os.path.join(root, "ops")

    # sa_layer: x C×(B·N) = (B, N, C) memory, xyz 3×(B·N) = (B, N, 3); prefix "sa".
    out = os.path.join(ops, "sa_layer")
    fresh_dir(out)
    C, N, B = 16, 24, 2
    write_json(os.path.join(out, "config.json"), {"channels": C, "points": N, "batch": B})
    torch.manual_seed(7)
    rng = np.random.default_rng(7)
    sa = Holder("sa", oracle.SA_Layer(C)).double()
    x = torch.from_numpy(rng.normal(0.0, 1.0, (B, N, C))).requires_grad_(True)
    xyz = torch.from_numpy(rng.uniform(-1.0, 1.0, (B, N, 3)))
    run_op_fixture(out, sa, rng, {"x": x, "xyz": xyz},
                   lambda x, xyz: sa.sa(x.permute(0, 2, 1), xyz.permute(0, 2, 1)).permute(0, 2, 1))

    # mha: query E×(B·Nq) = (B, Nq, E), kv E×(B·Nk) = (B, Nk, E); prefix "attention".
    out = os.path.join(ops, "mha")
    fresh_dir(out)
    E, H, NQ, NK = 16, 4, 5, 7
    write_json(os.path.join(out, "config.json"),
               {"embed": E, "heads": H, "queries": NQ, "keys": NK, "batch": B, "dropout": 0.0})
    torch.manual_seed(8)
    rng = np.random.default_rng(8)
    mha = Holder("attention", oracle.MultiheadAttention(E, H, 0.0)).double()
    q = torch.from_numpy(rng.normal(0.0, 1.0, (B, NQ, E))).requires_grad_(True)
    kv = torch.from_numpy(rng.normal(0.0, 1.0, (B, NK, E))).requires_grad_(True)
    run_op_fixture(out, mha, rng, {"query": q, "kv": kv},
                   lambda query, kv: mha.attention(query, kv))

    # batchnorm: x C×M = (M, C) memory; prefix "bn".
    out = os.path.join(ops, "batchnorm")
    fresh_dir(out)
    C, M = 5, 11
    write_json(os.path.join(out, "config.json"), {"channels": C, "columns": M})
    torch.manual_seed(9)
    rng = np.random.default_rng(9)
    bn = Holder("bn", torch.nn.BatchNorm1d(C)).double()
    x = torch.from_numpy(rng.normal(0.3, 2.0, (M, C))).requires_grad_(True)
    run_op_fixture(out, bn, rng, {"x": x}, lambda x: bn.bn(x))


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(here, "..", "fixtures"),
                    help="fixture root (default: tests/fixtures)")
    args = ap.parse_args()
    torch.set_num_threads(1)  # small tensors; one thread keeps the files bit-reproducible
    torch.set_default_dtype(torch.float64)
    root = os.path.abspath(args.out)
    for i, name in enumerate(oracle.MODEL_NAMES):
        make_model_fixture(root, name, i)
        print(f"wrote {os.path.join(root, name)}")
    make_op_fixtures(root)
    print(f"wrote {os.path.join(root, 'ops')}")


if __name__ == "__main__":
    main()
