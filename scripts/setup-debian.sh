#!/usr/bin/env bash
# Installs every build and test dependency on a fresh Debian 12 machine (as root or with sudo).
# Usage: scripts/setup-debian.sh
#        scripts/setup-debian.sh --bench     also the optional benchmark tools (scripts/bench-daemon.sh)
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
packages=(
  build-essential cmake ninja-build git pkg-config
  libeigen3-dev libgtest-dev libgmock-dev libbenchmark-dev libfmt-dev
  libcli11-dev libtomlplusplus-dev nlohmann-json3-dev libsystemd-dev
  g++-aarch64-linux-gnu binutils-aarch64-linux-gnu
  g++-arm-linux-gnueabihf binutils-arm-linux-gnueabihf
  gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-user
  coinor-csdp
)
# Optional: only the daemon benchmarks need them (rt-tests: cyclictest, the latency baseline;
# it pulls in python3, which the benchmark scripts use too).
bench_packages=(rt-tests python3-minimal)
for arg in "$@"; do
  if [ "$arg" = "--bench" ]; then packages+=("${bench_packages[@]}"); fi
done
export DEBIAN_FRONTEND=noninteractive
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
echo "setup-debian: all dependencies present"
