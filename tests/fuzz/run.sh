#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan, coverage-instrumented parsers) in
# build/fuzz and runs each for a fixed time from generated seeds.  Exit status 1 if any
# target finds a crash, a sanitizer report, a leak or a timeout; the reproducer is left in
# build/fuzz/artifacts/.
#
#   tests/fuzz/run.sh                 # 20 s per target
#   FUZZ_SECONDS=300 tests/fuzz/run.sh fuzz_gltf
#   FUZZ_RUNS=1000000 FUZZ_SECONDS=3600 tests/fuzz/run.sh   # 1M executions each (time as a cap)
#
# fuzz_assimp runs in libFuzzer's fork mode with leaks, hangs and crashes recorded, not
# fatal: Debian's assimp 5.2 leaks and hangs on malformed PLY and abort()s on malformed
# COLLADA, which is why rig-server reads these formats in a sandbox (docs/security.md).  Its
# findings are the files in build/fuzz/artifacts/fuzz_assimp-*, to be read, not a failure.
#
# Corpora grow in build/fuzz/corpus/<target> (kept between runs; delete to start over).
# To reproduce a finding:  build/fuzz/tests/fuzz_gltf build/fuzz/artifacts/crash-…
set -euo pipefail

root=$(cd "$(dirname "$0")/../.." && pwd)
build="$root/build/fuzz"
seconds=${FUZZ_SECONDS:-20}
runs=${FUZZ_RUNS:--1}
jobs=${FUZZ_BUILD_JOBS:-2}
targets=("$@")
((${#targets[@]})) || targets=(fuzz_gltf fuzz_npz fuzz_npy fuzz_obj fuzz_assimp fuzz_checkpoint fuzz_predict_request fuzz_dataset fuzz_train_config)

sanitize="-fsanitize=address,undefined -fno-sanitize-recover=undefined"
cmake -S "$root" -B "$build" -G Ninja \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_CXX_FLAGS="$sanitize -fsanitize=fuzzer-no-link -fno-omit-frame-pointer" \
  -DCMAKE_EXE_LINKER_FLAGS="$sanitize" \
  -DAUTORIG_FUZZ=ON -DAUTORIG_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" --target "${targets[@]}" autorig_fuzz_seeds -j"$jobs"

seeds="$build/seeds"
rm -rf "$seeds"
"$build/tests/autorig_fuzz_seeds" "$seeds" "$root/tests/fixtures"
data="$root/../shared/data"
if [[ -d "$data" ]]; then  # real files too, when the shared data is beside the checkout
  cp "$data/kaykit-manny/manny_med_mod.gltf" "$seeds/gltf/" 2>/dev/null || true
  # No `| head` here: under pipefail, the writer it cuts off dies of SIGPIPE and fails the run.
  mapfile -t avatars < <(find "$data/valid" -name '*.glb' 2>/dev/null | sort)
  if ((${#avatars[@]})); then cp -t "$seeds/gltf/" "${avatars[@]:0:2}"; fi
fi

declare -A seed_dir=([fuzz_gltf]=gltf [fuzz_npz]=npz [fuzz_npy]=npy [fuzz_obj]=obj [fuzz_assimp]=assimp [fuzz_checkpoint]=checkpoint
                    [fuzz_predict_request]=predict [fuzz_dataset]=dataset [fuzz_train_config]=train_config)
declare -A extra=([fuzz_assimp]="-detect_leaks=0 -fork=1 -ignore_timeouts=1 -ignore_crashes=1")
declare -A asan_env=([fuzz_assimp]="ASAN_OPTIONS=detect_leaks=0")  # fork mode's children exit with LSan on
declare -A advisory=([fuzz_assimp]=1)
declare -A max_len=([fuzz_gltf]=131072 [fuzz_npz]=16384 [fuzz_npy]=4096 [fuzz_obj]=8192 [fuzz_assimp]=65536 [fuzz_checkpoint]=16384
                   [fuzz_predict_request]=16384 [fuzz_dataset]=16384 [fuzz_train_config]=4096)
mkdir -p "$build/artifacts"
status=0
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  echo "== $t: ${seconds}s"
  if ! env ${asan_env[$t]:-} "$build/tests/$t" "$corpus" "$seeds/${seed_dir[$t]}" \
      -max_total_time="$seconds" -runs="$runs" -max_len="${max_len[$t]}" -timeout=10 -rss_limit_mb=2048 \
      ${extra[$t]:-} \
      -artifact_prefix="$build/artifacts/$t-" -print_final_stats=1 2>"$build/$t.log"; then
    if [[ -n "${advisory[$t]:-}" ]]; then  # assimp's own crashes and hangs: recorded, not fatal
      found=$(find "$build/artifacts" -name "$t-*" | wc -l)
      echo "   $t: assimp findings recorded ($found files in $build/artifacts/; see docs/security.md)"
      grep -E "oom/timeout/crash" "$build/$t.log" | tail -n 1 || true
    else
      echo "!! $t failed; see $build/$t.log and $build/artifacts/" >&2
      tail -n 40 "$build/$t.log" >&2
      status=1
    fi
  else
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$build/$t.log" || true
  fi
done
exit $status
