#!/usr/bin/env bash
# Cross-builds the fixed-point core (only it: EBIKE_CORES_ONLY=ON) with one of the bare-metal
# toolchains, Release (-O3, as the aarch64 check), with GCC's stack usage (.su) and call graph
# (.ci) files and VLAs as errors, for the object, stack and size checks of codegen_checks/;
# then compiles one firmware tick (mcu/tick.cpp) the same way, beside the library.
# Usage: mcu_build.sh SOURCE_DIR BUILD_DIR TOOLCHAIN_FILE
set -euo pipefail
src=${1:?usage: mcu_build.sh SOURCE_DIR BUILD_DIR TOOLCHAIN_FILE}
build=${2:?usage: mcu_build.sh SOURCE_DIR BUILD_DIR TOOLCHAIN_FILE}
toolchain=${3:?usage: mcu_build.sh SOURCE_DIR BUILD_DIR TOOLCHAIN_FILE}
command -v arm-none-eabi-g++ >/dev/null ||
  { echo "mcu_build: arm-none-eabi-g++ missing (scripts/setup-debian.sh installs it)" >&2; exit 1; }
analysis="-fstack-usage -fcallgraph-info=su -Werror=vla"
# CXXFLAGS seeds CMAKE_CXX_FLAGS on the first configure, in front of the toolchain's CPU flags.
CXXFLAGS="$analysis" cmake -S "$src" -B "$build" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$toolchain" \
  -DCMAKE_BUILD_TYPE=Release -DEBIKE_CORES_ONLY=ON >/dev/null
grep -q -- "-fcallgraph-info=su" "$build/CMakeCache.txt" ||
  { echo "mcu_build: $build was configured without the analysis flags: remove it" >&2; exit 1; }
cmake --build "$build" --target ebike_core_fixed -j2
mapfile -t objects < <(find "$build/core_fixed" -name '*.obj' -o -name '*.o' | sort)
[ ${#objects[@]} -gt 0 ] || { echo "mcu_build: no objects built" >&2; exit 1; }
for o in "${objects[@]}"; do
  [ -f "${o%.*}.ci" ] || { echo "mcu_build: no call graph ${o%.*}.ci" >&2; exit 1; }
done
echo "mcu_build: ${#objects[@]} objects of core_fixed in $build"

# One firmware tick (mcu/tick.cpp: conditioning -> active law -> limiter), compiled exactly as
# the core's sources are (the compile command of one of them, with this file swapped in), for
# the stack check's "one tick" entry. Not part of the library.
here=$(cd "$(dirname "$0")" && pwd)
line=$(grep -m1 -E '^  "command": .*/core_fixed/src/[^ ]+\.cpp",$' "$build/compile_commands.json") ||
  { echo "mcu_build: no core_fixed compile command in $build/compile_commands.json" >&2; exit 1; }
cmd=$(sed 's/^  "command": "\(.*\)",$/\1/; s/\\"/"/g; s/\\\\/\\/g' <<<"$line")
cmd=$(sed -E 's/ -o [^ ]+/ /; s/ -c [^ ]+/ /; s/ -M(D|MD)( |$)/ /g; s/ -M[TFQ] [^ ]+/ /g' <<<"$cmd")
mkdir -p "$build/codegen_tick"
rm -f "$build/codegen_tick/"*
(cd "$build" && eval "$cmd -c \"$here/mcu/tick.cpp\" -o \"$build/codegen_tick/tick.o\"")
[ -f "$build/codegen_tick/tick.ci" ] || { echo "mcu_build: no call graph of the tick" >&2; exit 1; }
echo "mcu_build: one tick (codegen_checks/mcu/tick.cpp) in $build/codegen_tick"
