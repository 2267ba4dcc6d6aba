#!/usr/bin/env bash
# Cross-compiles the fixed-point core for aarch64 with -mgeneral-regs-only (any floating-point
# operation is then a compile error) and checks its objects with check_objects.sh.
# Usage: cross_check.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=${1:?usage: cross_check.sh SOURCE_DIR BUILD_DIR}
build=${2:?usage: cross_check.sh SOURCE_DIR BUILD_DIR}
here=$(cd "$(dirname "$0")" && pwd)
command -v aarch64-linux-gnu-g++ >/dev/null || { echo "cross_check: aarch64-linux-gnu-g++ missing (scripts/setup-debian.sh installs it)" >&2; exit 1; }
cmake -S "$src" -B "$build" -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/aarch64-linux-gnu.cmake" \
  -DCMAKE_BUILD_TYPE=Release -DEBIKE_CORES_ONLY=ON -DEBIKE_GENERAL_REGS_ONLY=ON >/dev/null
cmake --build "$build" --target ebike_core_fixed -j2
mapfile -t objects < <(find "$build/core_fixed" -name '*.o' | sort)
[ ${#objects[@]} -gt 0 ] || { echo "cross_check: no objects built" >&2; exit 1; }
"$here/check_objects.sh" aarch64-linux-gnu-nm "${objects[@]}"
