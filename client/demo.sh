#!/usr/bin/env bash
# `make demo`: the embedded default end to end.  `rigctl serve` (rig-server + an mpirun
# worker pool) on a free port, `rigctl predict` of one character — a VALID avatar from
# ../shared/data/valid when present, else a synthetic one from `rigctl synth` — writing the
# rigged GLB and the competition's npy layout to out/demo/, a summary, then the server stops.
#   client/demo.sh [BUILD_DIR]     (default build/release)
set -euo pipefail

build=${1:-build/release}
rigctl=$build/client/rigctl
out=out/demo
mkdir -p "$out"
log=$out/serve.log
ready=$out/serve.json
rm -f "$ready"

# 1. The server and its worker pool, on free ports; `serve --json` prints one line when SERVING.
"$rigctl" serve --listen 127.0.0.1:0 --metrics 127.0.0.1:0 --data "$out/var" --ranks 2 --json \
  >"$ready" 2>"$log" &
serve_pid=$!
stop_serve() {
  if kill -0 "$serve_pid" 2>/dev/null; then
    kill -TERM "$serve_pid" 2>/dev/null || true
    wait "$serve_pid" 2>/dev/null || true
  fi
}
trap stop_serve EXIT

for _ in $(seq 1 600); do
  [[ -s $ready ]] && break
  if ! kill -0 "$serve_pid" 2>/dev/null; then
    echo "demo: rigctl serve exited before it was ready; its log ($log):" >&2
    tail -n 30 "$log" >&2
    exit 1
  fi
  sleep 0.2
done
[[ -s $ready ]] || { echo "demo: rigctl serve not ready after 120 s ($log)" >&2; exit 1; }
server=$(sed -n 's/.*"server":"\([^"]*\)".*/\1/p' "$ready")
metrics=$(sed -n 's/.*"metrics":"\([^"]*\)".*/\1/p' "$ready")
echo "demo: rig-server at $server (metrics http://$metrics/metrics, log $log)"

# 2. A character.
mesh=$(ls ../shared/data/valid/*.glb 2>/dev/null | head -n 1 || true)
if [[ -z $mesh ]]; then
  "$rigctl" synth --count 1 --seed 7 --format glb --out "$out/synth" >/dev/null
  mesh=$out/synth/7.glb
fi
name=$(basename "${mesh%.*}")

# 3. Predict: the rigged GLB and the npy layout from one request.  The first request also
# waits for the worker pool to connect, hence the generous deadline.
"$rigctl" predict "$mesh" -o "$out/$name.glb" --npy "$out/$name" --server "$server" --timeout 300

# 4. What came back, read again by the project's importer.
echo "demo: $out/$name.glb as an importer sees it:"
"$rigctl" inspect "$out/$name.glb" | head -n 6
echo "demo: done; stopping the server"
