#!/usr/bin/env bash
# Inference cost of the served pair against the pair served before, in one run: rig-bench
# medians of each network at 1024 points, 2 threads, for a Predict of B meshes (batch B)
# and with test-time mirror averaging (batch 2B), beside the FMA ceiling.
#   bench/served_pair.sh [BIN=build/release] [B=1]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-build/release}
B=${2:-1}
bench=$BIN/bench/rig-bench
ms() { "$bench" --mode infer --points 1024 --threads 2 --iters 30 --json "$@" 2>/dev/null |
       /usr/bin/python3 -c 'import json,sys; print(json.loads(sys.stdin.readlines()[-1])["median_ms"])'; }
echo "fma ceiling: $("$bench" --fma-peak --json 2>/dev/null | tail -n 1)"
old_skel=$(ms --model ptcnn-skeleton --fuse 512 --batch "$B")
old_skin=$(ms --model ptcnn-skin --batch "$B")
new_skel=$(ms --model ptcnn-refine-skeleton --fuse 512 --batch "$B")
new_skin=$(ms --model ptcnn-bone-skin --batch "$B")
mir_skel=$(ms --model ptcnn-refine-skeleton --fuse 512 --batch $((2 * B)))
mir_skin=$(ms --model ptcnn-bone-skin --batch $((2 * B)))
/usr/bin/python3 - "$B" "$old_skel" "$old_skin" "$new_skel" "$new_skin" "$mir_skel" "$mir_skin" <<'PY'
import sys
b = sys.argv[1]
o1, o2, n1, n2, m1, m2 = map(float, sys.argv[2:])
print(f"batch {b}: median ms (skeleton + skin = pair)")
print(f"  before  ptcnn-skeleton(fuse 512) + ptcnn-skin          {o1:7.2f} + {o2:7.2f} = {o1 + o2:7.2f}")
print(f"  served  ptcnn-refine-skeleton(fuse 512) + ptcnn-bone-skin {n1:7.2f} + {n2:7.2f} = {n1 + n2:7.2f}  ({(n1 + n2) / (o1 + o2):.2f}x)")
print(f"  + mirror average (batch {2 * int(b)})                      {m1:7.2f} + {m2:7.2f} = {m1 + m2:7.2f}  ({(m1 + m2) / (o1 + o2):.2f}x)")
PY
