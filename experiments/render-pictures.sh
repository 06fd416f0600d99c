#!/usr/bin/env bash
# The pictures of docs/model-card.md: the served path end to end (`rigctl serve`, `rigctl
# predict` of the KayKit mannequin and of a validation avatar), then `rigctl render` of each
# rigged GLB at rest and posed 30° by its predicted rig, into docs/img/.
#
#   experiments/render-pictures.sh [BIN=build/release] [AVATAR=a validation avatar of split_seed 1]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-build/release}
AVATAR=${2:-../shared/data/valid/White_F_2_Casual.glb}
out=runs/pictures
mkdir -p "$out" docs/img
rigctl=$BIN/client/rigctl

"$rigctl" serve --listen 127.0.0.1:0 --metrics 127.0.0.1:0 --data "$out/var" --ranks 1 --json \
  > "$out/serve.json" 2> "$out/serve.log" &
serve_pid=$!
trap 'kill -TERM $serve_pid 2>/dev/null || true; wait $serve_pid 2>/dev/null || true' EXIT
for _ in $(seq 1 600); do [[ -s "$out/serve.json" ]] && break; sleep 0.2; done
server=$(sed -n 's/.*"server":"\([^"]*\)".*/\1/p' "$out/serve.json")

"$rigctl" convert ../shared/data/kaykit-manny/manny_med_mod.gltf "$out/kaykit-manny.glb" --allow-missing
for mesh in "$out/kaykit-manny.glb" "$AVATAR"; do
  name=$(basename "${mesh%.*}")
  "$rigctl" predict "$mesh" -o "$out/$name.rigged.glb" --server "$server" --timeout 300
  "$rigctl" render "$out/$name.rigged.glb" --out "docs/img/rig-$name.png" --size 600
  "$rigctl" render "$out/$name.rigged.glb" --out "docs/img/rig-$name-posed.png" --size 600 --repose 30
done
