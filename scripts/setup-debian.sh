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
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-dev qemu-user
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

# Cross builds for the Raspberry Pi (docs/cross.md): libsystemd for arm64 and armhf from Debian
# multiarch, so that the packaged assistd has real sd_notify (its unit is Type=notify). The
# other libraries are header-only or built from source in the cross tree. Idempotent: an
# architecture is added and the index refreshed only when a package is missing. Note: a foreign
# libsystemd0 must have the same version as the host's, so apt may upgrade the host's too.
cross_packages=()
for a in arm64 armhf; do
  dpkg-query -W -f='${Status}' "libsystemd-dev:$a" 2>/dev/null | grep -q "install ok installed" ||
    cross_packages+=("libsystemd-dev:$a")
done
if [ ${#cross_packages[@]} -gt 0 ]; then
  for a in arm64 armhf; do
    dpkg --print-foreign-architectures | grep -qx "$a" || $SUDO dpkg --add-architecture "$a"
  done
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${cross_packages[@]}"
fi
echo "setup-debian: all dependencies present"
