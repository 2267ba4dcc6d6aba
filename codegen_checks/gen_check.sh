#!/usr/bin/env bash
# Generated code is regenerated and diffed: every line of LIST names a checked-in output and
# the command that generates it; the command runs again (its standard output goes to
# BUILD_DIR/generated/OUTPUT) and must reproduce the checked-in file byte for byte.
# Usage: gen_check.sh [--update] LIST SOURCE_DIR BUILD_DIR
#   LIST lines: "OUTPUT | COMMAND" (OUTPUT relative to SOURCE_DIR; COMMAND run by bash in
#   SOURCE_DIR with $SOURCE_DIR and $BUILD_DIR set), # comments and blank lines ignored.
#   --update copies the regenerated files over the checked-in ones (after a deliberate change).
# Exit 1 when a copy is stale or missing or its generator fails; 2 on usage errors.
set -uo pipefail
update=0
if [ "${1:-}" = "--update" ]; then update=1; shift; fi
list=${1:?usage: gen_check.sh [--update] LIST SOURCE_DIR BUILD_DIR}
src=${2:?usage}
build=${3:?usage}
[ -r "$list" ] || { echo "gen_check: cannot read $list" >&2; exit 2; }
src=$(cd "$src" && pwd)
mkdir -p "$build" && build=$(cd "$build" && pwd)
status=0 count=0 lineno=0
while IFS= read -r line || [ -n "$line" ]; do
  lineno=$((lineno + 1))
  case $line in ''|'#'*) continue ;; esac
  output=$(sed -E 's/[[:space:]]*\|.*$//' <<<"$line")
  command=$(sed -E 's/^[^|]*\|[[:space:]]*//' <<<"$line")
  if [ -z "$output" ] || [ "$command" = "$line" ] || [ -z "$command" ]; then
    echo "gen_check: $list:$lineno: expected \"OUTPUT | COMMAND\"" >&2; exit 2
  fi
  count=$((count + 1))
  fresh="$build/generated/$output"
  mkdir -p "$(dirname "$fresh")"
  if ! (cd "$src" && SOURCE_DIR="$src" BUILD_DIR="$build" bash -c "$command") >"$fresh"; then
    echo "FAIL $output: its generator failed: $command"; status=1; continue
  fi
  if [ $update -eq 1 ]; then cp "$fresh" "$src/$output"; echo "gen_check: updated $output"; continue; fi
  if [ ! -f "$src/$output" ]; then
    echo "FAIL $output: not checked in (gen_check.sh --update creates it)"; status=1
  elif ! cmp -s "$fresh" "$src/$output"; then
    echo "FAIL $output is stale: regenerate it with"
    echo "  codegen_checks/gen_check.sh --update $list $src $build"
    diff -u "$src/$output" "$fresh" | head -20
    status=1
  else
    echo "gen_check: $output is up to date"
  fi
done <"$list"
[ $status -eq 0 ] && echo "gen_check: $count generated file(s) of $(basename "$list") checked"
exit $status
