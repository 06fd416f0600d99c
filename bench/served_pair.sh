#!/usr/bin/env bash
# Inference cost of the served pair against the pair served before, in one run: rig-bench
# medians of each network at 1024 points, 2 threads, for a Predict of B meshes: one cloud a
# mesh (batch B), the served test-time resampling (K clouds a mesh, batch K·B,
# predict::RiggerOptions::clouds) and that with mirror averaging (batch 2·K·B), beside the
# FMA ceiling.
#   bench/served_pair.sh [BIN=build/release] [B=1] [K=4]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-build/release}
B=${2:-1}
K=${3:-4}
bench=$BIN/bench/rig-bench
ms() { "$bench" --mode infer --points 1024 --threads 2 --iters 30 --json "$@" 2>/dev/null |
       /usr/bin/python3 -c 'import json,sys; print(json.loads(sys.stdin.readlines()[-1])["median_ms"])'; }
echo "fma ceiling: $("$bench" --fma-peak --json 2>/dev/null | tail -n 1)"
pair() { echo "$(ms --model ptcnn-refine-skeleton --fuse 512 --batch "$1") $(ms --model ptcnn-bone-skin --batch "$1")"; }
old="$(ms --model ptcnn-skeleton --fuse 512 --batch "$B") $(ms --model ptcnn-skin --batch "$B")"
one=$(pair "$B")
clouds=$(pair $((K * B)))
mirror=$(pair $((2 * K * B)))
/usr/bin/python3 - "$B" "$K" $old $one $clouds $mirror <<'PY'
import sys
b, k = sys.argv[1:3]
o1, o2, n1, n2, c1, c2, m1, m2 = map(float, sys.argv[3:])
ref = o1 + o2
print(f"{b} meshes: median ms (skeleton + skin = pair)")
print(f"  before  ptcnn-skeleton(fuse 512) + ptcnn-skin, 1 cloud     {o1:7.2f} + {o2:7.2f} = {ref:7.2f}")
print(f"  ptcnn-refine-skeleton(fuse 512) + ptcnn-bone-skin, 1 cloud {n1:7.2f} + {n2:7.2f} = {n1 + n2:7.2f}  ({(n1 + n2) / ref:.2f}x)")
print(f"  served: {k} clouds (batch {int(k) * int(b)})                        {c1:7.2f} + {c2:7.2f} = {c1 + c2:7.2f}  ({(c1 + c2) / ref:.2f}x)")
print(f"  + mirror average (batch {2 * int(k) * int(b)})                    {m1:7.2f} + {m2:7.2f} = {m1 + m2:7.2f}  ({(m1 + m2) / ref:.2f}x)")
PY
