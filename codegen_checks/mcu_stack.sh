#!/usr/bin/env bash
# Stack bound of the fixed core's control path on a bare-metal build (mcu_build.sh): measures
# the library helpers it calls (helper_stack.sh, from the toolchain's libgcc and newlib for the
# build's CPU flags), then runs stack_check.sh over every .ci file (the core's and the tick's,
# mcu/tick.cpp) with the whole-library rules
# (every function static, no recursion), the heap forbidden, and the budget "TARGET stack BYTES"
# of BUDGET_FILE on the deepest entry chain.
# Usage: mcu_stack.sh BUILD_DIR TARGET BUDGET_FILE ENTRY_REGEX...
set -uo pipefail
build=${1:?usage: mcu_stack.sh BUILD_DIR TARGET BUDGET_FILE ENTRY_REGEX...}
target=${2:?usage}
budgets=${3:?usage}
shift 3
[ $# -gt 0 ] || { echo "mcu_stack: no entry given" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
db="$build/compile_commands.json"
[ -f "$db" ] || { echo "mcu_stack: no $db: run mcu_build.sh first" >&2; exit 2; }
mapfile -t cis < <(find "$build/core_fixed" "$build/codegen_tick" -name '*.ci' | sort)
[ ${#cis[@]} -gt 0 ] || { echo "mcu_stack: no .ci files below $build/core_fixed" >&2; exit 2; }
budget=$(awk -v t="$target" '$1 == t && $2 == "stack" {print $3}' "$budgets")
[ -n "$budget" ] || { echo "FAIL no stack budget for $target in $budgets"; exit 1; }
# The CPU flags of the build select the multilib of libgcc and newlib the firmware links.
cpu_flags=$(grep -m1 -oE '"command": "[^"]*' "$db" | grep -oE -- '-m(cpu|float-abi|fpu|thumb|arm)[=a-z0-9+.-]*' | tr '\n' ' ')
libgcc=$(arm-none-eabi-gcc $cpu_flags -print-libgcc-file-name)
libc=$(arm-none-eabi-gcc $cpu_flags -print-file-name=libc.a)
# External callees of the graph: nodes that no object of the core defines (no frame size).
mapfile -t helpers < <(cat "${cis[@]}" | awk '/^node:/ {
    t = $0; sub(/.*title: "/, "", t); sub(/".*/, "", t)
    if ($0 ~ / bytes \(/) defined[t] = 1; else if (t != "__indirect_call") ext[t] = 1 }
  END { for (t in ext) if (!(t in defined)) print t }' | sort -u)
table="$build/helper_stack.txt"
if [ ${#helpers[@]} -gt 0 ]; then
  "$here/helper_stack.sh" arm-none-eabi-objdump "$libgcc" "$libc" -- "${helpers[@]}" >"$table" ||
    { echo "FAIL cannot bound the stack of every helper (see above)"; exit 1; }
else
  : >"$table"
fi
echo "mcu_stack: $target ($cpu_flags), helpers measured from $(basename "$(dirname "$libgcc")")/$(basename "$libgcc"):"
sed 's/^/  /' "$table"
args=()
for e in "$@"; do args+=(--entry "$e"); done
"$here/stack_check.sh" --whole --budget "$budget" --helpers "$table" \
  --forbid '(malloc|calloc|realloc|free|_Zn[wa][mj].*|_Zd[la]Pv.*)' "${args[@]}" "${cis[@]}"
