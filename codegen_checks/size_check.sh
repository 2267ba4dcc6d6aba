#!/usr/bin/env bash
# Size report of a static library against budgets: .text/.data/.bss summed over the archive's
# members (Berkeley format of binutils' size: text includes .rodata and the unwind tables).
# Usage: size_check.sh SIZE ARCHIVE TARGET BUDGET_FILE
#   BUDGET_FILE lines: "TARGET QUANTITY BYTES" with QUANTITY text, data or bss; # comments.
# Exit 1 when a quantity exceeds its budget or TARGET has no budget for one; 2 on usage errors.
set -uo pipefail
size_tool=${1:?usage: size_check.sh SIZE ARCHIVE TARGET BUDGET_FILE}
archive=${2:?usage}
target=${3:?usage}
budgets=${4:?usage}
[ -f "$archive" ] || { echo "size_check: no such archive: $archive" >&2; exit 2; }
[ -r "$budgets" ] || { echo "size_check: cannot read $budgets" >&2; exit 2; }
report=$("$size_tool" --format=berkeley "$archive") || { echo "size_check: $size_tool failed" >&2; exit 2; }
awk -v target="$target" -v budgets="$budgets" -v archive="$(basename "$archive")" '
BEGIN {
  while ((getline l < budgets) > 0) {
    if (l ~ /^[[:space:]]*(#|$)/) continue
    split(l, f, " ")
    if (f[1] == target) budget[f[2]] = f[3] + 0
  }
}
$1 ~ /^[0-9]+$/ { text += $1; data += $2; bss += $3; members++ }
END {
  printf "size of %s for %s (%d members): text %d  data %d  bss %d bytes\n", archive, target, members, text, data, bss
  if (members == 0) { print "FAIL no archive members"; exit 1 }
  got["text"] = text; got["data"] = data; got["bss"] = bss
  fail = 0
  for (q in got) {
    if (!(q in budget)) { printf "FAIL no %s budget for %s\n", q, target; fail = 1; continue }
    if (got[q] > budget[q]) { printf "FAIL %s %d > budget %d bytes\n", q, got[q], budget[q]; fail = 1 }
    else printf "  %-4s %7d <= budget %7d bytes\n", q, got[q], budget[q]
  }
  exit fail
}' <<<"$report"
