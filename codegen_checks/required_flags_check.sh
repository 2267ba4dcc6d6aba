#!/usr/bin/env bash
# Every compile command of a compile_commands.json (optionally only those whose source matches
# a regex) carries each required flag, as a whole option: e.g. the Cortex-M builds of the fixed
# core compile without RTTI (a firmware has no use for typeinfo, and -fno-exceptions too once
# the core can take it: docs/codegen.md, "Bare-metal builds: exceptions and RTTI").
# Usage: required_flags_check.sh COMPILE_COMMANDS.json SOURCE_REGEX FLAG...
# Exit 1 when a command lacks a flag, 2 on usage errors (no database, no matching command).
set -uo pipefail
db=${1:?usage: required_flags_check.sh COMPILE_COMMANDS.json SOURCE_REGEX FLAG...}
regex=${2:?usage: required_flags_check.sh COMPILE_COMMANDS.json SOURCE_REGEX FLAG...}
shift 2
[ $# -gt 0 ] || { echo "required_flags_check: no flag given" >&2; exit 2; }
[ -f "$db" ] || { echo "required_flags_check: no such file: $db (configure the build first)" >&2; exit 2; }
mapfile -t commands < <(grep -E '^[[:space:]]*"command": ' "$db" | grep -E -- "${regex}\",?\$")
[ ${#commands[@]} -gt 0 ] || { echo "required_flags_check: no compile command for /$regex/ in $db" >&2; exit 2; }
status=0
for flag in "$@"; do
  missing=0
  for c in "${commands[@]}"; do
    # Whole option: delimited by blanks or the command's quotes.
    grep -qE -- "(^|[[:space:]\"])${flag}([[:space:]\"]|\$)" <<<"$c" || missing=$((missing + 1))
  done
  if [ $missing -gt 0 ]; then
    echo "FAIL $missing of ${#commands[@]} compile command(s) lack $flag"
    status=1
  fi
done
[ $status -eq 0 ] && echo "required_flags_check: ${#commands[@]} compile command(s), each with $*"
exit $status
