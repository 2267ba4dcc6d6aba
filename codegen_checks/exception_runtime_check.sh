#!/usr/bin/env bash
# No object references the C++ exception runtime or the unwinder: __cxa_throw and the other
# __cxa_* exception entry points, __gxx_personality_v0, _Unwind_*, the ARM EHABI personality
# routines __aeabi_unwind_cpp_pr0/1/2. A firmware links no unwinder (docs/codegen.md).
# Usage: exception_runtime_check.sh NM OBJECT_OR_DIR...   (a directory: every *.o / *.obj below)
# Exit 1 on a reference, 2 on usage errors.
set -uo pipefail
nm_tool=${1:?usage: exception_runtime_check.sh NM OBJECT_OR_DIR...}
shift
objects=()
for a in "$@"; do
  if [ -d "$a" ]; then mapfile -t -O ${#objects[@]} objects < <(find "$a" -name '*.o' -o -name '*.obj' | sort)
  elif [ -f "$a" ]; then objects+=("$a")
  else echo "exception_runtime_check: no such object or directory: $a" >&2; exit 2; fi
done
[ ${#objects[@]} -gt 0 ] || { echo "exception_runtime_check: no objects given" >&2; exit 2; }
eh='^(__cxa_(throw|rethrow|allocate_exception|free_exception|begin_catch|end_catch|call_unexpected|get_exception_ptr|current_exception_type|bad_cast|bad_typeid)|__gxx_personality_v0|__gcc_personality_v0|_Unwind_[A-Za-z_]+|__aeabi_unwind_cpp_pr[0-2]|_ZTI.*|_ZTS.*)$'
status=0
for o in "${objects[@]}"; do
  bad=$("$nm_tool" --undefined-only --format=posix "$o" | awk '{print $1}' | grep -E "$eh" || true)
  if [ -n "$bad" ]; then
    echo "FAIL $o references the exception runtime / unwinder / RTTI:"
    printf '  %s\n' $bad
    status=1
  fi
done
[ $status -eq 0 ] && echo "exception_runtime_check: ${#objects[@]} object(s): no exception runtime, unwinder or typeinfo reference"
exit $status
