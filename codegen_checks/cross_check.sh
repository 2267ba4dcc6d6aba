#!/usr/bin/env bash
# Cross-compiles production code without floating point for aarch64 with -mgeneral-regs-only
# (any floating-point operation is then a compile error) in a cores-only tree and checks its
# objects with check_objects.sh. By default the fixed-point core; with TARGET and OBJECT_SUBDIR
# another target of that tree, e.g. the built-in plugins' fixed paths
# (ebike_builtin_fixed_paths, plugins/builtin/fixed); COUNT: the number of objects it must
# produce (a fixed path that silently drops out of the build fails).
# Usage: cross_check.sh SOURCE_DIR BUILD_DIR [TARGET OBJECT_SUBDIR [COUNT]]
set -euo pipefail
usage="usage: cross_check.sh SOURCE_DIR BUILD_DIR [TARGET OBJECT_SUBDIR [COUNT]]"
src=${1:?$usage}
build=${2:?$usage}
target=${3:-ebike_core_fixed}
subdir=${4:-core_fixed}
count=${5:-}
here=$(cd "$(dirname "$0")" && pwd)
command -v aarch64-linux-gnu-g++ >/dev/null || { echo "cross_check: aarch64-linux-gnu-g++ missing (scripts/setup-debian.sh installs it)" >&2; exit 1; }
cmake -S "$src" -B "$build" -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/aarch64-linux-gnu.cmake" \
  -DCMAKE_BUILD_TYPE=Release -DEBIKE_CORES_ONLY=ON -DEBIKE_GENERAL_REGS_ONLY=ON >/dev/null
cmake --build "$build" --target "$target" -j2
mapfile -t objects < <(find "$build/$subdir" -name '*.o' | sort)
[ ${#objects[@]} -gt 0 ] || { echo "cross_check: no objects built" >&2; exit 1; }
if [ -n "$count" ] && [ ${#objects[@]} -ne "$count" ]; then
  echo "cross_check: ${#objects[@]} objects below $build/$subdir, expected $count" >&2
  exit 1
fi
"$here/check_objects.sh" aarch64-linux-gnu-nm "${objects[@]}"
