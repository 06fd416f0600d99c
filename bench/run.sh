#!/usr/bin/env bash
# The benchmark of docs/performance.md: every registered model, infer at batch 1 and 16
# and train at batch 16 (1024 points), rig-bench and PyTorch (bench/torch_bench.py) in the
# same run, plus sgemm probes.  Prints a Markdown table and writes it to
# bench/results/latest.md (raw JSON lines: bench/results/latest.jsonl).
#
#   cmake --preset release && cmake --build --preset release --target rig-bench -j2
#   bench/run.sh                       # about 15 min on 2 cores
#
# Knobs (environment): BUILD_DIR (default build/release), POINTS (1024), THREADS (hardware
# cores), INFER_SECONDS (8) / TRAIN_SECONDS (10): time budget per case — a case stops after
# that many seconds once it has MIN_ITERS (3) timed iterations; MODELS (all five).
#
# PyTorch runs at its best: with the environment fixes of the issue (the allocator keeps
# freed memory, the two thread pools sleep instead of spinning), and every case twice, with
# the machine's OpenBLAS core (OPENBLAS_CORETYPE, Haswell here) and with the AVX-512 core
# whose torch.mm 1024³ is fastest (probed first among SkylakeX, Cooperlake and
# auto-detection); the report takes the faster run of each case, as neither core wins
# everywhere.  rig-bench runs in the unmodified environment: its GEMM is its own.
set -uo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD_DIR=${BUILD_DIR:-$ROOT/build/release}
BIN=$BUILD_DIR/bench/rig-bench
PRELOAD=$BUILD_DIR/bench/librig_alloc_count.so
PY=/usr/bin/python3
POINTS=${POINTS:-1024}
THREADS=${THREADS:-$(nproc)}
INFER_SECONDS=${INFER_SECONDS:-8}
TRAIN_SECONDS=${TRAIN_SECONDS:-10}
MIN_ITERS=${MIN_ITERS:-3}
MODELS=${MODELS:-"pct-baseline-skeleton pct-baseline-skin ptcnn-skeleton ptcnn-noattn-skeleton ptcnn-skin"}
RESULTS=$ROOT/bench/results
RAW=$RESULTS/latest.jsonl

TORCH_ENV=(
  GLIBC_TUNABLES=glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=68719476736:glibc.malloc.top_pad=268435456
  OMP_WAIT_POLICY=passive
  OPENBLAS_THREAD_TIMEOUT=4
)

# The AVX-512 OpenBLAS core for PyTorch's second run: the fastest torch.mm at 1024³.
best_core="" best_gflops=0 core_probes=""
for core in "${OPENBLAS_CORETYPE:-}" SkylakeX Cooperlake auto; do
  [[ -z $core ]] && continue
  if [[ $core == auto ]]; then core_env=(-u OPENBLAS_CORETYPE); else core_env=("OPENBLAS_CORETYPE=$core"); fi
  gflops=$(env "${core_env[@]}" "${TORCH_ENV[@]}" "$PY" "$ROOT/bench/torch_bench.py" --sgemm 1024 1024 1024 \
    --threads "$THREADS" --max-seconds 2 --json | "$PY" -c 'import json,sys; print(json.load(sys.stdin)["gflops_achieved"])')
  echo "torch.mm 1024³ with OpenBLAS core $core: $gflops GFLOP/s" >&2
  core_probes+="\"$core\": ${gflops:-null}, "
  if [[ $core != "${OPENBLAS_CORETYPE:-}" ]] &&
     "$PY" -c "import sys; sys.exit(0 if float('${gflops:-0}') > float('$best_gflops') else 1)"; then
    best_core=$core best_gflops=$gflops
  fi
done
TORCH_ALT_ENV=("${TORCH_ENV[@]}")
if [[ $best_core == auto ]]; then TORCH_ALT_ENV=(-u OPENBLAS_CORETYPE "${TORCH_ALT_ENV[@]}");
else TORCH_ALT_ENV+=("OPENBLAS_CORETYPE=$best_core"); fi
[[ -f $PRELOAD ]] && TORCH_ALT_ENV+=("LD_PRELOAD=$PRELOAD")
[[ -f $PRELOAD ]] && TORCH_ENV+=("LD_PRELOAD=$PRELOAD")

if [[ ! -x $BIN ]]; then
  echo "run.sh: $BIN not built (cmake --build --preset release --target rig-bench)" >&2
  exit 1
fi
mkdir -p "$RESULTS"
: >"$RAW"
started=$(date +%s)

meta() {  # one JSON line describing the machine and the build
  local cache=$BUILD_DIR/CMakeCache.txt
  "$PY" - "$cache" "$ROOT" <<'EOF'
import json, os, re, subprocess, sys
cache, root = sys.argv[1], sys.argv[2]
def sh(cmd):
    try:
        return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()
    except Exception:
        return ""
vars_ = {}
for line in open(cache):
    m = re.match(r"^([A-Za-z_]+):[A-Z]+=(.*)$", line)
    if m:
        vars_[m.group(1)] = m.group(2)
flags = sh("grep -m1 '^flags' /proc/cpuinfo").split(":")[-1].split()
print(json.dumps({
    "kind": "meta",
    "date": sh("date -u +%Y-%m-%dT%H:%M:%SZ"),
    "cpu": sh("lscpu | sed -n 's/^Model name: *//p'"),
    "cores": os.cpu_count(),
    "avx512": sorted(f for f in flags if f.startswith("avx512")),
    "load_avg": open("/proc/loadavg").read().split()[:3],
    "compiler": sh(vars_.get("CMAKE_CXX_COMPILER", "c++") + " --version | head -1"),
    "build_type": vars_.get("CMAKE_BUILD_TYPE", ""),
    "cxx_flags": " ".join(x for x in (vars_.get("CMAKE_CXX_FLAGS", ""),
                                      vars_.get("CMAKE_CXX_FLAGS_RELEASE", "")) if x),
    "arch": vars_.get("AUTORIG_ARCH", ""),
    "git": sh(f"git -C {root} rev-parse --short HEAD"),
    "git_dirty_files": len(sh(f"git -C {root} status --porcelain -- core CMakeLists.txt").splitlines()),
}))
EOF
}

record() {  # record CASE JSON-or-empty
  local case=$1 json=$2
  if [[ -z $json ]]; then json='{"error": "failed (see stderr)"}'; fi
  "$PY" -c 'import json,sys; d=json.loads(sys.argv[2]); d["case"]=sys.argv[1]; print(json.dumps(d))' \
    "$case" "$json" >>"$RAW" || echo "{\"case\": \"$case\", \"error\": \"unparsable output\"}" >>"$RAW"
}

meta >>"$RAW"
echo "{\"kind\": \"torch_core_probe\", \"gflops_by_core\": {${core_probes%, }}, \"chosen\": \"$best_core\"}" >>"$RAW"

# The FMA ceiling (a register-only loop), then the sgemm probes.  1024³, and conv_fuse's shape at batch 16
# (pct-baseline: 1024 × 512 · 512 × 16384).
record "fma_peak" "$("$BIN" --fma-peak --threads "$THREADS" --json)"
for shape in "1024 1024 1024" "1024 16384 512"; do
  # shellcheck disable=SC2086
  record "sgemm:$shape:eigen" "$("$BIN" --sgemm $shape --sgemm-impl eigen --threads "$THREADS" \
    --max-seconds 3 --json)"
  record "sgemm:$shape:engine" "$("$BIN" --sgemm $shape --sgemm-impl engine --threads "$THREADS" \
    --max-seconds 3 --json 2>/dev/null)"
  record "sgemm:$shape:torch" "$(env "${TORCH_ENV[@]}" "$PY" "$ROOT/bench/torch_bench.py" \
    --sgemm $shape --threads "$THREADS" --max-seconds 3 --json)"
  record "sgemm:$shape:torch-alt" "$(env "${TORCH_ALT_ENV[@]}" "$PY" "$ROOT/bench/torch_bench.py" \
    --sgemm $shape --threads "$THREADS" --max-seconds 3 --json)"
done

for model in $MODELS; do
  for spec in "infer 1" "infer 16" "train 16"; do
    read -r mode batch <<<"$spec"
    if [[ $mode == infer ]]; then secs=$INFER_SECONDS iters=30 warmup=2; else secs=$TRAIN_SECONDS iters=10 warmup=1; fi
    common=(--model "$model" --mode "$mode" --batch "$batch" --points "$POINTS")
    timing=(--iters "$iters" --min-iters "$MIN_ITERS" --max-seconds "$secs" --warmup "$warmup"
            --threads "$THREADS" --json)
    gflop=$("$BIN" --flops "${common[@]}" --json | "$PY" -c 'import json,sys; print(json.load(sys.stdin)["gflop"])')
    echo "[$(($(date +%s) - started)) s] $model $mode B=$batch" >&2
    record "$model:$mode:$batch:ours" "$("$BIN" "${common[@]}" "${timing[@]}")"
    record "$model:$mode:$batch:torch" "$(env "${TORCH_ENV[@]}" "$PY" "$ROOT/bench/torch_bench.py" \
      "${common[@]}" "${timing[@]}" --gflop "$gflop")"
    record "$model:$mode:$batch:torch-alt" "$(env "${TORCH_ALT_ENV[@]}" "$PY" "$ROOT/bench/torch_bench.py" \
      "${common[@]}" "${timing[@]}" --gflop "$gflop")"
  done
done

"$PY" "$ROOT/bench/report.py" "$RAW" --seconds $(($(date +%s) - started)) | tee "$RESULTS/latest.md"
