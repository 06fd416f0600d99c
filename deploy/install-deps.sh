#!/usr/bin/env bash
# Installs every Debian 12 package that autorig's build, tests and demo need.
# Idempotent: packages already present are skipped, and apt is not touched at all
# when nothing is missing.  `--oracle` adds the PyTorch reference (tests/reference,
# bench), which CI does not need.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config git
  libeigen3-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libabsl-dev
  libopenmpi-dev openmpi-bin
  prometheus-cpp-dev libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev
  libtinygltf-dev nlohmann-json3-dev libstb-dev libwebp-dev
  libmeshoptimizer-dev libdraco-dev libassimp-dev
  libsqlite3-dev zlib1g-dev libssl-dev
  nodejs  # the Khronos glTF-Validator (npm gltf-validator) checks exported GLBs
  python3-grpcio python3-grpc-tools python3-numpy  # the Python client (client/python) and its stubs
  blender  # headless imports of the rigged GLBs (tests/integration/blender_inspect.py)
  prometheus  # the integration tests scrape rig-server with a real Prometheus
  python3-yaml  # deploy/checks/check_k8s.py parses the Kubernetes manifests
  clang libclang-rt-14-dev  # libFuzzer targets, run by `make test` (tests/fuzz/run.sh)
)
# npm comes with NodeSource's nodejs; Debian packages it apart.
if ! command -v npm >/dev/null 2>&1; then packages+=(npm); fi
for arg in "$@"; do
  case "$arg" in
    --oracle) packages+=(python3-torch python3-numpy) ;;
    *) echo "install-deps: unknown option $arg (known: --oracle)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
