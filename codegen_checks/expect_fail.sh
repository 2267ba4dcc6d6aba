#!/usr/bin/env bash
# Companion-test wrapper: a check fed a deliberately bad input must fail, and for the right
# reason. Optionally compiles the bad source first (that step must succeed, or the companion
# would prove nothing), then runs the check, which must exit 1 with output matching REGEX.
# Usage: expect_fail.sh [--compile COMPILER SRC OBJ FLAG... ::] REGEX -- CHECK ARG...
set -uo pipefail
if [ "${1:-}" = "--compile" ]; then
  shift
  compile=()
  while [ $# -gt 0 ] && [ "$1" != "::" ]; do compile+=("$1"); shift; done
  [ $# -gt 0 ] && shift
  [ ${#compile[@]} -ge 3 ] || { echo "expect_fail: --compile COMPILER SRC OBJ [FLAG...] ::" >&2; exit 2; }
  cc=${compile[0]} src=${compile[1]} obj=${compile[2]}
  mkdir -p "$(dirname "$obj")"
  (cd "$(dirname "$obj")" && "$cc" "${compile[@]:3}" -c "$src" -o "$obj") ||
    { echo "expect_fail: the bad input $src did not compile: the companion proves nothing" >&2; exit 2; }
fi
regex=${1:?usage: expect_fail.sh [--compile ...] REGEX -- CHECK ARG...}; shift
[ "${1:-}" = "--" ] && shift
[ $# -gt 0 ] || { echo "expect_fail: no check command" >&2; exit 2; }
out=$("$@" 2>&1); rc=$?
printf '%s\n' "$out"
if [ $rc -eq 0 ]; then echo "expect_fail: the check ACCEPTED the bad input: it must reject it"; exit 1; fi
if [ $rc -ne 1 ]; then echo "expect_fail: the check failed to run (exit $rc), it did not reject the input"; exit 1; fi
if ! grep -qE -- "$regex" <<<"$out"; then
  echo "expect_fail: the check failed, but not with /$regex/: wrong reason"; exit 1
fi
echo "expect_fail: rejected as expected (/$regex/)"
