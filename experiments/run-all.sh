#!/usr/bin/env bash
# The report's experiments at one fixed compute budget: every network gets the same number of
# epochs (EPOCHS, default 10: 140 steps of batch 16 on the valid avatars + synthetic), one thread,
# two lanes in parallel on a 2-core machine.  Skin runs are validated on the skeleton run of their
# lane, so each lane is ordered.  Then `experiments/evaluate-all.sh OUT` writes the table.
#
#   experiments/run-all.sh [OUT=runs/budget] [BIN=build/release]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/budget}
BIN=${2:-build/release}
EPOCHS=${EPOCHS:-10}
mkdir -p "$OUT"

run() {  # NAME [--set KEY=VALUE ...]
  local name=$1; shift
  if [[ -f "$OUT/$name/done" ]]; then echo "skip $name (done)"; return; fi
  local resume=()
  [[ -f "$OUT/$name/last.ckpt" ]] && resume=(--resume "$OUT/$name/last.ckpt")
  echo "$(date -u +%T) start $name"
  "$BIN/worker/rig-train" --config "experiments/$name.json" --out "$OUT/$name" --threads 1 \
    --set epochs="$EPOCHS" "$@" "${resume[@]}" > "$OUT/$name.log" 2>&1
  touch "$OUT/$name/done"
  echo "$(date -u +%T) done $name"
}

lane_a() {
  run baseline-skeleton
  run baseline-skin --set skeleton_checkpoint="$OUT/baseline-skeleton/best.ckpt"
  run ptcnn-noattn-skeleton
  run ptcnn-attn-symmetry-position
  run ptcnn-attn-symmetry-structure
  run ptcnn-attn-chamfer
}
lane_b() {
  run ptcnn-attn-skeleton
  run ptcnn-skin --set skeleton_checkpoint="$OUT/ptcnn-attn-skeleton/best.ckpt"
  run ptcnn-skin-symmetry --set skeleton_checkpoint="$OUT/ptcnn-attn-skeleton/best.ckpt"
  run end-to-end
}
lane_a & a=$!
lane_b & b=$!
wait $a; wait $b
