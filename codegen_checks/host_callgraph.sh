#!/usr/bin/env bash
# Call-graph check of host code (the daemon's control loop and the cores it calls): recompiles
# the translation units whose path matches one of the PATTERNs (extended regexes; each must
# match at least one) with their own compile commands from the build's compile_commands.json, optimised as
# in production (-O2, no sanitizers) and with GCC's stack usage and call graph output
# (-fstack-usage -fcallgraph-info=su, -Werror=vla), into OUT_DIR (the build's objects are not
# touched), then runs stack_check.sh with OPTIONS over the .ci files.
# Usage: host_callgraph.sh COMPILE_COMMANDS.json OUT_DIR [stack_check options] -- PATTERN...
set -uo pipefail
db=${1:?usage: host_callgraph.sh COMPILE_COMMANDS.json OUT_DIR [options] -- SOURCE...}
out=${2:?usage}
shift 2
opts=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do opts+=("$1"); shift; done
[ $# -gt 0 ] && shift
[ $# -gt 0 ] || { echo "host_callgraph: no sources given" >&2; exit 2; }
[ -f "$db" ] || { echo "host_callgraph: no such file: $db" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
rm -f "$out"/*.ci "$out"/*.su "$out"/*.o "$out/failed"
sources=()
for pattern in "$@"; do
  mapfile -t hits < <(sed -n 's/^  "file": "\(.*\)",\{0,1\}$/\1/p' "$db" | grep -E -- "$pattern" | sort -u)
  [ ${#hits[@]} -gt 0 ] || { echo "FAIL no translation unit of $db matches $pattern"; exit 1; }
  sources+=("${hits[@]}")
done
cis=()
for src in "${sources[@]}"; do
  # CMake writes one "directory", "command", "file" triple per translation unit, in that order.
  entry=$(awk -v want="\"file\": \"$src\"" '
    /^  "directory": / { dir = $0 }
    /^  "command": /   { cmd = $0 }
    index($0, want) == 3 { print dir; print cmd; found = 1; exit }
    END { if (!found) exit 1 }' "$db") ||
    { echo "host_callgraph: $src is not in $db" >&2; exit 2; }
  dir=$(sed -n '1s/^  "directory": "\(.*\)",$/\1/p' <<<"$entry")
  cmd=$(sed -n '2s/^  "command": "\(.*\)",$/\1/p' <<<"$entry" | sed 's/\\"/"/g; s/\\\\/\\/g')
  [ -n "$cmd" ] || { echo "host_callgraph: cannot parse the command of $src" >&2; exit 2; }
  # Drop the output, dependency and sanitizer options, then compile as production does.
  cmd=$(sed -E 's/ -o [^ ]+/ /; s/ -c [^ ]+/ /; s/ -M(D|MD)( |$)/ /g; s/ -M[TFQ] [^ ]+/ /g;
                s/ -fsanitize[^ ]*/ /g; s/ -fno-sanitize[^ ]*/ /g' <<<"$cmd")
  # Unique per source path: core_float and core_fixed both have a safety_limiter.cpp.
  obj="$out/$(basename "$(dirname "$(dirname "$src")")")_$(basename "$src").o"
  # Two compilations at a time (the machine has 2 cores); a failure is noticed below.
  while [ "$(jobs -rp | wc -l)" -ge 2 ]; do wait -n || true; done
  (cd "$dir" && eval "$cmd -O2 -fstack-usage -fcallgraph-info=su -Werror=vla -c \"$src\" -o \"$obj\"") ||
    { echo "FAIL $src does not compile with the analysis flags"; touch "$out/failed"; } &
  cis+=("${obj%.o}.ci")
done
wait
[ ! -e "$out/failed" ] || exit 1
for ci in "${cis[@]}"; do
  [ -f "$ci" ] || { echo "host_callgraph: GCC wrote no $ci" >&2; exit 2; }
done
"$here/stack_check.sh" "${opts[@]}" "${cis[@]}"
