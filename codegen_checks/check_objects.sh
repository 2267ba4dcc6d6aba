#!/usr/bin/env bash
# Inspects object files for references that production code must not have.
# Usage: check_objects.sh NM OBJECT...
# Exit 1 when any object references heap allocation, a soft-float helper of libgcc
# (__adddf3, __aeabi_dmul, __floatsidf, __aeabi_cdcmple, __gnu_f2h_ieee, complex __muldc3, …)
# or a libm function; exit 2 on usage errors.
#        check_objects.sh --heap-only NM OBJECT...   only the heap (floating-point objects such
#                                                    as core_float's may use libm)
set -uo pipefail
heap_only=0
if [ "${1:-}" = "--heap-only" ]; then heap_only=1; shift; fi
nm_tool=${1:?usage: check_objects.sh [--heap-only] NM OBJECT...}; shift
[ $# -gt 0 ] || { echo "check_objects: no objects given" >&2; exit 2; }
heap='malloc|calloc|realloc|free|aligned_alloc|posix_memalign|_Znw[mj].*|_Zna[mj].*|_ZdlPv.*|_ZdaPv.*'
softfloat='__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord|pow[id])(sf|df|tf|xf)[23]|__fix(uns)?(sf|df|tf|xf)(si|di|ti)|__float(un)?(si|di|ti)(sf|df|tf|xf)|__extend(sf|df|xf)(df|tf|xf)2|__trunc(df|tf|xf)(sf|df)2|__aeabi_[fd][a-z0-9]*|__aeabi_c[df][a-z]*|__aeabi_u?[il]2[fd]|__aeabi_[fd]2.*|__aeabi_h2f.*|__gnu_[a-z0-9_]*(sf|df|tf|hf)[a-z0-9]*|__gnu_(f2h|h2f|d2h)_[a-z]*|__(mul|div)[sdxt]c3'
libm='(sin|cos|tan|asin|acos|atan|atan2|sincos|sinh|cosh|tanh|exp|exp2|expm1|log|log2|log10|log1p|pow|sqrt|cbrt|hypot|floor|ceil|round|lround|llround|trunc|rint|lrint|nearbyint|fabs|fmod|remainder|ldexp|frexp|modf|fmin|fmax|fma)[fl]?'
forbidden="^(${heap}|${softfloat}|${libm})$"
what="no heap, no soft-float helper, no libm"
if [ $heap_only -eq 1 ]; then forbidden="^(${heap})$"; what="no heap"; fi
status=0
for obj in "$@"; do
  [ -f "$obj" ] || { echo "check_objects: no such object: $obj" >&2; exit 2; }
  bad=$("$nm_tool" --undefined-only --format=posix "$obj" | awk '{print $1}' | grep -E "$forbidden" || true)
  if [ -n "$bad" ]; then
    echo "FAIL $obj references:"
    printf '  %s\n' $bad
    status=1
  fi
done
[ $status -eq 0 ] && echo "check_objects: $# object(s) clean: $what"
exit $status
