#!/usr/bin/env bash
# No value-changing floating-point optimisation in any compile command: every
# compile_commands.json given must exist, hold at least one command, and none of them may
# contain -ffast-math, -Ofast, -funsafe-math-optimizations, -ffinite-math-only,
# -fassociative-math, -freciprocal-math or -fno-signed-zeros.
# Usage: flags_check.sh COMPILE_COMMANDS.json...    Exit 1 on a hit, 2 on usage errors.
set -uo pipefail
[ $# -gt 0 ] || { echo "usage: flags_check.sh COMPILE_COMMANDS.json..." >&2; exit 2; }
forbidden='(^|[[:space:]"])(-ffast-math|-Ofast|-funsafe-math-optimizations|-ffinite-math-only|-fassociative-math|-freciprocal-math|-fno-signed-zeros)([[:space:]"=]|$)'
status=0
for db in "$@"; do
  [ -f "$db" ] || { echo "flags_check: no such file: $db (configure the build first)" >&2; exit 2; }
  n=$(grep -cE '"(command|arguments)"' "$db" || true)
  [ "$n" -gt 0 ] || { echo "flags_check: no compile command in $db" >&2; exit 2; }
  hits=$(grep -nE "$forbidden" "$db" || true)
  if [ -n "$hits" ]; then
    echo "FAIL $db: value-changing float optimisation in a compile command:"
    printf '%s\n' "$hits" | grep -oE "$forbidden" | sort | uniq -c | sed 's/^/  /'
    printf '%s\n' "$hits" | head -3 | cut -c1-300 | sed 's/^/  at line /'
    status=1
  else
    echo "flags_check: $db: $n compile command(s), none with -ffast-math or a friend"
  fi
done
exit $status
