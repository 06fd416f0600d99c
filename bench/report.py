#!/usr/bin/python3
"""bench/run.sh's JSON lines (bench/results/latest.jsonl) → the Markdown report.

    /usr/bin/python3 bench/report.py bench/results/latest.jsonl [--seconds S]
"""

import argparse
import json


def ms(d):
    if not d or "median_ms" not in d:
        return "error"
    return f"{d['median_ms']:.1f} [{d['p10_ms']:.1f}–{d['p90_ms']:.1f}]"


def num(x, fmt="{:.1f}"):
    return "–" if x is None else fmt.format(x)


def allocs(d):
    if not d or d.get("heap_allocs_per_call") is None:
        return "–"
    a = d["heap_allocs_per_call"]
    kib = d.get("heap_bytes_per_call", 0) / 1024
    return f"{a:.0f} ({kib:,.0f} KiB)" if a else "0"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("jsonl")
    p.add_argument("--seconds", type=int, default=None)
    args = p.parse_args()
    rows = [json.loads(line) for line in open(args.jsonl) if line.strip()]
    meta = next((r for r in rows if r.get("kind") == "meta"), {})
    cases = {r["case"]: r for r in rows if "case" in r}

    out = []
    out.append(f"# rig-bench vs PyTorch — {meta.get('date', '?')}")
    out.append("")
    out.append(f"- CPU: {meta.get('cpu', '?')}, {meta.get('cores', '?')} cores; "
               f"AVX-512: {' '.join(meta.get('avx512', [])) or 'none'}")
    out.append(f"- Load average at start: {' '.join(meta.get('load_avg', []))} "
               "(shared VM: medians, p10–p90 in brackets)")
    out.append(f"- Build: {meta.get('build_type', '?')} `{meta.get('cxx_flags', '')} "
               f"-march={meta.get('arch', '?')}`, {meta.get('compiler', '?')}; "
               f"git {meta.get('git', '?')} with {meta.get('git_dirty_files', '?')} "
               "uncommitted files in core/ + CMakeLists.txt")
    ours = next((r for r in rows if r.get("impl") == "autorig"), {})
    torch = next((r for r in rows if r.get("impl") == "torch"), {})
    if ours:
        out.append(f"- Ours: GEMM via {ours.get('gemm', '?')}"
                   + (f" (OpenBLAS core {ours['openblas_core']}, {ours.get('gemm_threads')} threads)"
                      if ours.get("openblas_core") else "")
                   + f", Eigen SIMD {ours.get('eigen_simd', '?')}, OpenMP "
                   + ("on" if ours.get("openmp") else "off")
                   + f"; OPENBLAS_CORETYPE={ours.get('env_OPENBLAS_CORETYPE') or '(unset)'}")
    if torch:
        env = torch.get("env", {})
        out.append(f"- PyTorch {torch.get('torch_version')} float32, {torch.get('torch_threads')} "
                   f"threads, mkldnn {torch.get('mkldnn')}, BLAS "
                   f"{', '.join(torch.get('blas_libs', [])) or '?'} (OpenBLAS core "
                   f"{torch.get('openblas_core')}); index ops: {torch.get('index_ops')}")
        out.append("- PyTorch env: " + " ".join(f"{k}={v}" for k, v in env.items() if v))
    probe = next((r for r in rows if r.get("kind") == "torch_core_probe"), None)
    if probe:
        tried = ", ".join(f"{k} {v:.0f}" for k, v in probe.get("gflops_by_core", {}).items()
                          if isinstance(v, (int, float)))
        out.append(f"- PyTorch runs every case twice, with the machine's OpenBLAS core (the env "
                   f"above) and with the AVX-512 core chosen by torch.mm 1024³ GFLOP/s ({tried} → "
                   f"{probe.get('chosen') or '?'}); the faster run of each case counts")
    peak = cases.get("fma_peak", {})
    if "gflops_achieved" in peak:
        out.append(f"- FMA ceiling: {peak['gflops_achieved']:.0f} GFLOP/s on {peak['threads']} threads "
                   f"(`rig-bench --fma-peak`: independent {peak['lanes']}-float FMAs in registers, "
                   "no memory traffic)")
    if args.seconds is not None:
        out.append(f"- Total run time: {args.seconds} s")
    out.append("")

    out.append("## sgemm probes (C = A·B, float32)")
    out.append("")
    out.append("| M×N×K | impl | threads | median ms | GFLOP/s | allocs/call |")
    out.append("|---|---|---:|---:|---:|---:|")
    for key, r in cases.items():
        if not key.startswith("sgemm:"):
            continue
        shape, impl = key.split(":")[1], key.split(":")[2]
        label = {"eigen": "Eigen `noalias() = a*b`", "engine": f"ours nn::gemm ({ours.get('gemm', '?')})",
                 "torch": f"torch.mm ({r.get('openblas_core', '?')})",
                 "torch-alt": f"torch.mm ({r.get('openblas_core', '?')})"}.get(impl, impl)
        if "median_ms" not in r:
            out.append(f"| {shape.replace(' ', '×')} | {label} | – | error | – | – |")
            continue
        out.append(f"| {shape.replace(' ', '×')} | {label} | {r['threads']} | "
                   f"{r['median_ms']:.2f} | {r['gflops_achieved']:.1f} | {allocs(r)} |")
    out.append("")

    out.append("## Models (1 call; infer = forward, train = zero_grad + forward + backward + Adam)")
    out.append("")
    out.append("| model | mode | B | ours ms [p10–p90] | torch ms [p10–p90] | torch's OpenBLAS core "
               "(the other core's ms) | torch/ours | "
               "GFLOP/call | ours GFLOP/s | torch GFLOP/s | ours allocs/call | "
               "torch allocs/call | iters ours/torch |")
    out.append("|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    seen = []
    for key in cases:
        parts = key.split(":")
        if len(parts) == 4 and tuple(parts[:3]) not in seen:
            seen.append(tuple(parts[:3]))
    for model, mode, batch in seen:
        o = cases.get(f"{model}:{mode}:{batch}:ours", {})
        # PyTorch at its best: the faster of its two runs (machine core, AVX-512 core).
        runs = [r for r in (cases.get(f"{model}:{mode}:{batch}:torch", {}),
                            cases.get(f"{model}:{mode}:{batch}:torch-alt", {})) if "median_ms" in r]
        runs.sort(key=lambda r: r["median_ms"])
        t = runs[0] if runs else {}
        other = (f"; {runs[1].get('openblas_core', '?')} {runs[1]['median_ms']:.1f}"
                 if len(runs) > 1 else "")
        ratio = (t["median_ms"] / o["median_ms"]) if "median_ms" in o and "median_ms" in t else None
        gflop = o.get("gflop", t.get("gflop"))
        out.append(f"| {model} | {mode} | {batch} | {ms(o)} | {ms(t)} | "
                   f"{t.get('openblas_core', '–')}{other} | "
                   f"{num(ratio, '{:.2f}×')} | {num(gflop, '{:.2f}')} | "
                   f"{num(o.get('gflops_achieved'))} | {num(t.get('gflops_achieved'))} | "
                   f"{allocs(o)} | {allocs(t)} | {o.get('iters', '–')}/{t.get('iters', '–')} |")
    out.append("")
    out.append("GFLOP/call: analytic GEMM count (bench/flops.h), the same figure for both sides. "
               "allocs/call: steady-state heap allocations per call (malloc family, "
               "operator new included), process-wide.")
    print("\n".join(out))


if __name__ == "__main__":
    main()
