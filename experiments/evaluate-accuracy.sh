#!/usr/bin/env bash
# The accuracy table of issue 13: each row a (skeleton, skin, inference options) triple scored
# the way the pair is served (the skin network on the predicted joints) on
#   - the 23 real validation avatars of split_seed 1, at rest and re-posed 30° by their own rig,
#   - the KayKit mannequin (a body unlike the data), at rest, through the served path (the
#     template row: the training mean stretched over its box, nearest-bone skin).
# Writes OUT/accuracy.jsonl and OUT/accuracy.md.  Rows: ROWS below, or a file given as $3
# with one "label|skeleton|skin|flags" a line (skeleton "-": the template floor).
#
#   experiments/evaluate-accuracy.sh [OUT=runs/accuracy] [BIN=build/release] [ROWS_FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/accuracy}
BIN=${2:-build/release}
CONFIG=experiments/shipped-skeleton.json
KAYKIT=../shared/data/kaykit-manny/manny_med_mod.gltf
mkdir -p "$OUT"

ROWS=(
  "template floor (mean skeleton, nearest-bone skin)|-|-|"
  "shipped until now: ptcnn-skeleton (fuse 512) + ptcnn-skin|models/ptcnn-skeleton.ckpt|models/ptcnn-skin.ckpt|"
)
if [[ $# -ge 3 ]]; then mapfile -t ROWS < "$3"; fi

: > "$OUT/accuracy.jsonl"
for row in "${ROWS[@]}"; do
  [[ -z "$row" || "$row" == \#* ]] && continue
  IFS='|' read -r label skel skin flags <<< "$row"
  read -r -a extra <<< "$flags"
  models=(--skeleton "$skel" --skin "$skin")
  [[ "$skel" == - ]] && models=(--template)
  for repose in 0 30; do
    "$BIN/client/rigctl" evaluate --config "$CONFIG" "${models[@]}" "${extra[@]}" --repose "$repose" --json \
      > "$OUT/eval.tmp"
    /usr/bin/python3 - "$label" "avatars-$repose" "$OUT/eval.tmp" >> "$OUT/accuracy.jsonl" <<'PY'
import json, sys
label, where, path = sys.argv[1:4]
m = json.load(open(path))["metrics"]
print(json.dumps({"row": label, "set": where, **{k: m[f"real.{k}"] for k in ("j2j", "skin_l1", "vertex_loss")}}))
PY
  done
  kaykit_models=("${models[@]}")
  [[ "$skel" == - ]] && kaykit_models=(--template --config "$CONFIG")  # the training mean on its box
  "$BIN/client/rigctl" evaluate --character "$KAYKIT" "${kaykit_models[@]}" "${extra[@]}" --json > "$OUT/eval.tmp"
    /usr/bin/python3 - "$label" kaykit "$OUT/eval.tmp" >> "$OUT/accuracy.jsonl" <<'PY'
import json, sys
label, where, path = sys.argv[1:4]
m = json.load(open(path))["mean"]
print(json.dumps({"row": label, "set": where, **{k: m[k] for k in ("j2j", "skin_l1", "vertex_loss")}}))
PY
  echo "$(date -u +%T) scored $label"
done
rm -f "$OUT/eval.tmp"
/usr/bin/python3 - "$OUT/accuracy.jsonl" > "$OUT/accuracy.md" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
sets = [("avatars-0", "at rest"), ("avatars-30", "re-posed 30°"), ("kaykit", "KayKit")]
head = " | ".join(f"{name} {k}" for _, name in sets for k in ("j2j", "skin_l1", "vertex_loss"))
print(f"| row | {head} |")
print("|---|" + "---:|" * 9)
for label in dict.fromkeys(r["row"] for r in rows):
    cells = []
    for s, _ in sets:
        r = next((r for r in rows if r["row"] == label and r["set"] == s), None)
        cells += [f"{r[k]:.4f}" if r else "—" for k in ("j2j", "skin_l1", "vertex_loss")]
    print(f"| {label} | " + " | ".join(cells) + " |")
PY
cat "$OUT/accuracy.md"
