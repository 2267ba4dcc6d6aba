#!/usr/bin/env bash
# No heap in the control-path objects of a core: every object file below DIR whose name does
# not match EXCLUDE (an extended regex on the file name; the host-only simulator and metrics
# objects of core_float) must reference no malloc/free/operator new/delete.
# Usage: heap_check.sh NM DIR EXCLUDE_REGEX
set -uo pipefail
nm_tool=${1:?usage: heap_check.sh NM DIR EXCLUDE_REGEX}
dir=${2:?usage}
exclude=${3:?usage}
here=$(cd "$(dirname "$0")" && pwd)
mapfile -t objects < <(find "$dir" -name '*.o' | sort | grep -vE "/(${exclude})[^/]*$")
[ ${#objects[@]} -gt 0 ] || { echo "heap_check: no object below $dir: build the target first" >&2; exit 2; }
echo "heap_check: $(printf '%s ' "${objects[@]##*/}")"
"$here/check_objects.sh" --heap-only "$nm_tool" "${objects[@]}"
