#!/usr/bin/env bash
# Closed-world check of a static library for a bare-metal target: every symbol its objects
# reference and do not define themselves must be on an allow list (integer helpers of libgcc,
# memcpy/memset), and none may be a heap, soft-float or libm symbol (check_objects.sh).
# Usage: extern_check.sh NM ALLOW_FILE OBJECT_OR_DIR...   (a directory: every *.o / *.obj below)
#   ALLOW_FILE: one extended regular expression a line (anchored: the whole symbol), # comments.
# Prints the external references it found (the integer helpers the core needs). Exit 1 on a
# reference outside the list or a check_objects.sh failure; 2 on usage errors.
set -uo pipefail
export LC_ALL=C  # comm needs the same collation as sort
nm_tool=${1:?usage: extern_check.sh NM ALLOW_FILE OBJECT...}
allow_file=${2:?usage: extern_check.sh NM ALLOW_FILE OBJECT...}
shift 2
objects=()
for a in "$@"; do
  if [ -d "$a" ]; then mapfile -t -O ${#objects[@]} objects < <(find "$a" -name '*.o' -o -name '*.obj' | sort)
  else objects+=("$a"); fi
done
set -- "${objects[@]}"
[ $# -gt 0 ] || { echo "extern_check: no objects given" >&2; exit 2; }
[ -r "$allow_file" ] || { echo "extern_check: cannot read $allow_file" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
"$here/check_objects.sh" "$nm_tool" "$@" || exit 1
allow=$(grep -vE '^[[:space:]]*(#|$)' "$allow_file" | paste -sd'|' -)
[ -n "$allow" ] || { echo "extern_check: empty allow list $allow_file" >&2; exit 2; }
defined=$("$nm_tool" --defined-only --format=posix "$@" | awk 'NF >= 2 {print $1}' | sort -u)
undefined=$("$nm_tool" --undefined-only --format=posix "$@" | awk 'NF >= 2 {print $1}' | sort -u)
external=$(comm -23 <(printf '%s\n' "$undefined") <(printf '%s\n' "$defined") | grep -v '^$' || true)
bad=$(printf '%s\n' "$external" | grep -vE "^(${allow})\$" | grep -v '^$' || true)
echo "extern_check: external references of $# object(s): $(printf '%s ' $external)"
if [ -n "$bad" ]; then
  echo "FAIL references outside $(basename "$allow_file"):"
  printf '  %s\n' $bad
  exit 1
fi
echo "extern_check: all external references are allowed integer/memory helpers"
