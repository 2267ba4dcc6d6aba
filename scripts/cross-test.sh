#!/usr/bin/env bash
# Cross-builds the unit and equivalence test suite for a Raspberry Pi target and runs it under
# qemu-user (docs/cross.md). ctest runs the same steps (tests/cross/cross_tests.cmake, label
# cross); this script is for running them by hand.
#
# Usage: scripts/cross-test.sh ARCH BUILD_DIR build FOLDER...   configure + build the test binaries
#        scripts/cross-test.sh ARCH BUILD_DIR run FOLDER [GTEST_ARGS...]   run one folder's tests
#        scripts/cross-test.sh ARCH BUILD_DIR all FOLDER...     both, for every folder given
#        scripts/cross-test.sh ARCH BUILD_DIR package           the .deb packages (scripts/package.sh)
# ARCH: aarch64 (Pi OS 64-bit) or armhf (Pi OS 32-bit). BUILD_DIR holds the GoogleTest build
# (from Debian's sources in /usr/src/googletest, built with the cross compiler) and the tree.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
arch=${1:?usage: cross-test.sh ARCH BUILD_DIR build|run|all FOLDER...}
build=${2:?usage: cross-test.sh ARCH BUILD_DIR build|run|all FOLDER...}
step=${3:?usage: cross-test.sh ARCH BUILD_DIR build|run|all FOLDER...}
shift 3
mkdir -p "$build"
build=$(cd "$build" && pwd)
jobs=${EBIKE_CROSS_JOBS:-2}

case "$arch" in
  aarch64) triple=aarch64-linux-gnu; toolchain=aarch64-linux-gnu.cmake; qemu=(qemu-aarch64 -cpu cortex-a53) ;;
  armhf) triple=arm-linux-gnueabihf; toolchain=armhf-linux-gnueabihf.cmake; qemu=(qemu-arm -cpu cortex-a7) ;;
  *) echo "cross-test: unknown ARCH '$arch' (aarch64 | armhf)" >&2; exit 2 ;;
esac
for tool in "$triple-g++" "${qemu[0]}"; do
  command -v "$tool" >/dev/null || { echo "cross-test: $tool missing (scripts/setup-debian.sh installs it)" >&2; exit 1; }
done
# The dynamic loader comes from -L; LD_LIBRARY_PATH puts the cross toolchain's libc beside it,
# before a multiarch libc6:<arch> of another Debian revision in /lib/<triple> (installed with
# libsystemd-dev:<arch>), with which pthread_create hangs (docs/cross.md).
qemu+=(-L "/usr/$triple" -E "LD_LIBRARY_PATH=/usr/$triple/lib")
gtest_prefix=$build/gtest/install
tree=$build/tree

build_gtest() {
  # Rebuilt only when missing: Debian's googletest sources do not change between runs.
  [ -f "$gtest_prefix/.complete" ] && return 0
  [ -d /usr/src/googletest ] || { echo "cross-test: /usr/src/googletest missing (install googletest)" >&2; exit 1; }
  cmake -S /usr/src/googletest -B "$build/gtest/build" -G Ninja \
    -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/$toolchain" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_INSTALL_PREFIX="$gtest_prefix" -DBUILD_GMOCK=ON -DINSTALL_GTEST=ON >/dev/null
  cmake --build "$build/gtest/build" -j"$jobs"
  cmake --install "$build/gtest/build" >/dev/null
  touch "$gtest_prefix/.complete"
}

configure_tree() {
  # The production configuration the package ships (Release, fixed-point numerics, /usr), with
  # the tests and without benchmarks; fmt and toml++ header-only (tests/cross/cmake); test
  # discovery at ctest time (PRE_TEST) so that the build never runs a target binary. The tests
  # and the package share the tree: the cores are compiled once per architecture.
  cmake -S "$src" -B "$tree" -G Ninja \
    -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/$toolchain" -DCMAKE_BUILD_TYPE=Release \
    -DEBIKE_FIXED_POINT=ON -DCMAKE_INSTALL_PREFIX=/usr \
    -DEBIKE_BUILD_TESTS=ON -DEBIKE_BUILD_BENCHMARKS=OFF \
    -DCMAKE_PREFIX_PATH="$gtest_prefix" -DGTest_DIR="$gtest_prefix/lib/cmake/GTest" \
    -Dfmt_DIR="$src/tests/cross/cmake/fmt" -Dtomlplusplus_DIR="$src/tests/cross/cmake/tomlplusplus" \
    -DCMAKE_GTEST_DISCOVER_TESTS_DISCOVERY_MODE=PRE_TEST >/dev/null
}

do_build() {
  [ $# -gt 0 ] || { echo "cross-test: build: no FOLDER given" >&2; exit 2; }
  build_gtest
  configure_tree
  local targets=()
  for folder in "$@"; do targets+=("ebike_${folder}_tests"); done
  cmake --build "$tree" -j"$jobs" --target "${targets[@]}"
}

do_run() {
  local folder=${1:?run: FOLDER missing}
  shift
  local binary=$tree/tests/ebike_${folder}_tests
  [ -x "$binary" ] || { echo "cross-test: $binary not built (run the build step first)" >&2; exit 1; }
  # The tests open scenario files by absolute host paths: qemu-user sees the host filesystem.
  cd "$tree/tests"
  exec "${qemu[@]}" "$binary" --gtest_brief=1 "$@"
}

do_package() {
  build_gtest
  configure_tree
  cmake --build "$tree" -j"$jobs" --target assistd assistctl ebike_builtin_plugins
  rm -rf "$build/packages"
  (cd "$tree" && cpack -G DEB -B "$build/packages" >/dev/null)
  rm -rf "$build/packages/_CPack_Packages"
  ls "$build"/packages/*.deb
}

case "$step" in
  package) do_package ;;
  build) do_build "$@" ;;
  run) do_run "$@" ;;
  all)
    do_build "$@"
    status=0
    for folder in "$@"; do
      echo "== $arch: $folder"
      ( do_run "$folder" ) || status=1
    done
    exit $status ;;
  *) echo "cross-test: unknown step '$step' (build | run | all)" >&2; exit 2 ;;
esac
