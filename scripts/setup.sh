#!/usr/bin/env bash
# Installs every Debian package sparseplan builds, tests or runs with. Idempotent: packages that are
# already installed are skipped by apt, and apt-get update runs only when a package is missing.
#
# Usage: scripts/setup.sh            (as root, or with sudo available)
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates openssl curl
  clang-14 libclang-rt-14-dev clang-format-14
  # engine
  libeigen3-dev nlohmann-json3-dev libabsl-dev
  # service
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libssl-dev libcurl4-openssl-dev
  libcpp-httplib-dev prometheus-cpp-dev grpc-proto
  # images, simulation, rendering
  libopencv-dev libmujoco-dev libqhull-dev libosmesa6-dev libgl-dev
  # command lines, logs
  libcli11-dev libspdlog-dev
  # the trainer (train/, optional target; the release preset builds it)
  libtorch-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # test-time references and third-party clients (never linked into the product)
  python3 python3-numpy python3-torch python3-grpcio python3-protobuf python3-yaml
  # the Python client's packaging (pip install from the source tree, in a venv)
  python3-pip python3-venv python3-setuptools python3-wheel
  # the installable C++ client's .deb (CPack with dpkg-shlibdeps)
  dpkg-dev file
  # the live web view's browser test (headless)
  chromium fonts-dejavu-core
  # the BLAS behind python3-torch for the PyTorch baseline of the benchmarks (netlib BLAS otherwise)
  libopenblas0-pthread
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup: done"
