#!/usr/bin/env bash
# Scores the runs of experiments/run-all.sh on the validation identities, at rest and re-posed
# 30° (`rigctl evaluate`, the trainer's own validation), one row per experiment of the report,
# and writes OUT/table.md and OUT/table.jsonl.
#
#   experiments/evaluate-all.sh [OUT=runs/budget] [BIN=build/release]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/budget}
BIN=${2:-build/release}
CONFIG=experiments/ptcnn-attn-skeleton.json  # every experiment has the same data section

# row label | skeleton checkpoint | skin checkpoint (- -: the template floor)
ROWS=(
  "template floor (mean skeleton, nearest-bone skin)|-|-"
  "PCT baseline|baseline-skeleton/best.ckpt|baseline-skin/best.ckpt"
  "PTCNN without attention|ptcnn-noattn-skeleton/best.ckpt|ptcnn-skin/best.ckpt"
  "PTCNN + attention|ptcnn-attn-skeleton/best.ckpt|ptcnn-skin/best.ckpt"
  "+ Chamfer loss|ptcnn-attn-chamfer/best.ckpt|ptcnn-skin/best.ckpt"
  "+ Chamfer + symmetric joints (position)|ptcnn-attn-symmetry-position/best.ckpt|ptcnn-skin/best.ckpt"
  "+ Chamfer + symmetric joints (structure)|ptcnn-attn-symmetry-structure/best.ckpt|ptcnn-skin/best.ckpt"
  "+ symmetric skin loss|ptcnn-attn-skeleton/best.ckpt|ptcnn-skin-symmetry/best.ckpt"
  "end-to-end through LBS|end-to-end/best.ckpt|end-to-end/best.skin.ckpt"
)
: > "$OUT/table.jsonl"
for row in "${ROWS[@]}"; do
  IFS='|' read -r label skel skin <<< "$row"
  for repose in 0 30; do
    models=(--skeleton "$OUT/$skel" --skin "$OUT/$skin")
    [[ "$skel" == - ]] && models=(--template)
    "$BIN/client/rigctl" evaluate --config "$CONFIG" "${models[@]}" --repose "$repose" --json > "$OUT/eval.tmp"
    /usr/bin/python3 - "$label" "$repose" "$OUT/eval.tmp" >> "$OUT/table.jsonl" <<'PY'
import json, sys
label, repose, path = sys.argv[1], float(sys.argv[2]), sys.argv[3]
m = json.load(open(path))["metrics"]
print(json.dumps({"row": label, "repose_deg": repose,
                  **{k: m[f"real.{k}"] for k in ("j2j", "skin_l1", "vertex_loss")},
                  "synthetic": {k: m[f"synthetic.{k}"] for k in ("j2j", "skin_l1", "vertex_loss")}}))
PY
  done
  echo "$(date -u +%T) scored $label"
done
rm -f "$OUT/eval.tmp"
/usr/bin/python3 - "$OUT/table.jsonl" > "$OUT/table.md" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
print("| experiment | j2j | skin_l1 | vertex_loss | re-posed j2j | re-posed skin_l1 | re-posed vertex_loss |")
print("|---|---:|---:|---:|---:|---:|---:|")
for label in dict.fromkeys(r["row"] for r in rows):
    rest = next(r for r in rows if r["row"] == label and r["repose_deg"] == 0)
    posed = next(r for r in rows if r["row"] == label and r["repose_deg"] > 0)
    cells = [f"{rest[k]:.4f}" for k in ("j2j", "skin_l1", "vertex_loss")] + \
            [f"{posed[k]:.4f}" for k in ("j2j", "skin_l1", "vertex_loss")]
    print(f"| {label} | " + " | ".join(cells) + " |")
PY
cat "$OUT/table.md"
