#!/usr/bin/env bash
# The built-in plugins' fixed paths really are split out of their host-side halves (docs/
# codegen.md, "Plugins"): no HOST object (the f64 half of a plugin: descriptor, create, float
# instance) defines a fixed-path function — reset_q / step_q / reset_cvt_q / step_cvt_q of an
# ebike::builtin fixed instance — and every FIXED object defines at least one. Without this a
# fixed path moved back into the host half would escape the -mgeneral-regs-only check while
# that check still passed on what was left.
# Usage: split_check.sh NM --host OBJECT_OR_DIR... [--fixed OBJECT_OR_DIR...]
#   a directory: every *.o below it. Exit 1 on a violation, 2 on usage errors.
set -uo pipefail
nm_tool=${1:?usage: split_check.sh NM --host OBJECT_OR_DIR... [--fixed OBJECT_OR_DIR...]}
shift
fixed_fn='ebike::builtin::([A-Za-z_]+::)*FixedInstance(<.*>)?::(reset|step)(_cvt)?_q\('
host=()
fixed=()
mode=
for a in "$@"; do
  case "$a" in
    --host) mode=host ;;
    --fixed) mode=fixed ;;
    *)
      [ -n "$mode" ] || { echo "split_check: --host or --fixed before $a" >&2; exit 2; }
      if [ -d "$a" ]; then mapfile -t found < <(find "$a" -name '*.o' | sort)
      elif [ -f "$a" ]; then found=("$a")
      else echo "split_check: no such object or directory: $a" >&2; exit 2; fi
      if [ "$mode" = host ]; then host+=("${found[@]}"); else fixed+=("${found[@]}"); fi ;;
  esac
done
[ ${#host[@]} -gt 0 ] || { echo "split_check: no host objects" >&2; exit 2; }
defines() { "$nm_tool" --defined-only -C "$1" | grep -E "$fixed_fn" || true; }
status=0
for o in "${host[@]}"; do
  got=$(defines "$o")
  if [ -n "$got" ]; then
    echo "FAIL $o (host half) defines a fixed-path function:"
    printf '%s\n' "$got" | sed 's/^/  /'
    status=1
  fi
done
for o in "${fixed[@]}"; do
  if [ -z "$(defines "$o")" ]; then
    echo "FAIL $o (fixed path) defines no fixed-path function"
    status=1
  fi
done
[ $status -eq 0 ] &&
  echo "split_check: ${#host[@]} host object(s) without a fixed path, ${#fixed[@]} fixed-path object(s) with one"
exit $status
