#!/usr/bin/env bash
# Static stack bound of the control path from GCC's -fcallgraph-info=su output (.ci files, one
# per object, VCG text: one node per function with its frame size and "static" / "dynamic",
# one edge per call site).
#
# Usage: stack_check.sh [options] FILE.ci...
#   --entry REGEX      an entry function of the control path (ERE on the demangled name, e.g.
#                      'SafetyLimiter::step\('); repeatable; at least one must match
#   --budget BYTES     the deepest call chain of every entry must fit (default: no budget)
#   --budget-of TARGET FILE   the budget is the line "TARGET stack BYTES" of FILE
#   --helpers FILE     external callees that are allowed (compiler/libc helpers such as
#                      __aeabi_uldivmod, memcpy), one "SYMBOL BYTES" a line: a call to one is
#                      charged BYTES (helper_stack.sh measures them from the libraries)
#   --forbid REGEX     a callee that no entry may reach (e.g. the heap); repeatable
#   --open             an indirect call or an unknown external callee is listed and not
#                      counted (the bound is then a lower bound) instead of failing
#   --must-define REGEX  with --open: an unknown callee matching REGEX (e.g. the project's own
#                      namespace, '^_ZN5ebike') still fails: its translation unit is missing
#   --whole            every function in the files must be static and recursion-free, not
#                      only those reachable from an entry
# Exit 0: every entry bounded within budget; 1: a violation (dynamic or VLA frame, recursion,
# indirect or unknown call, forbidden callee, over budget, no entry matched); 2: usage error.
set -uo pipefail
entries=() forbids=() budget=-1 helpers=/dev/null open=0 must_define='^$' whole=0 files=()
while [ $# -gt 0 ]; do
  case $1 in
    --entry) entries+=("$2"); shift 2 ;;
    --budget) budget=$2; shift 2 ;;
    --budget-of)
      budget=$(awk -v t="$2" '$1 == t && $2 == "stack" {print $3}' "$3")
      [ -n "$budget" ] || { echo "stack_check: no \"$2 stack\" line in $3" >&2; exit 2; }
      shift 3 ;;
    --helpers) helpers=$2; shift 2 ;;
    --forbid) forbids+=("$2"); shift 2 ;;
    --open) open=1; shift ;;
    --must-define) must_define=$2; shift 2 ;;
    --whole) whole=1; shift ;;
    --) shift; files+=("$@"); break ;;
    -*) echo "stack_check: unknown option $1" >&2; exit 2 ;;
    *) files+=("$1"); shift ;;
  esac
done
[ ${#entries[@]} -gt 0 ] || { echo "stack_check: no --entry given" >&2; exit 2; }
[ ${#files[@]} -gt 0 ] || { echo "stack_check: no .ci files given" >&2; exit 2; }
for f in "${files[@]}"; do [ -f "$f" ] || { echo "stack_check: no such file: $f" >&2; exit 2; }; done
entry_re=$(IFS='|'; echo "${entries[*]}")
forbid_re='^$'
[ ${#forbids[@]} -gt 0 ] && forbid_re=$(IFS='|'; echo "${forbids[*]}")

[ -r "$helpers" ] || { echo "stack_check: cannot read $helpers" >&2; exit 2; }

awk -v entry_re="$entry_re" -v forbid_re="$forbid_re" -v helpers="$helpers" -v must_define="$must_define" -v budget="$budget" -v open_mode="$open" -v whole="$whole" '
function field(line, key,    s, i) {
  i = index(line, key ": \"")
  if (i == 0) return ""
  s = substr(line, i + length(key) + 3)
  return substr(s, 1, index(s, "\"") - 1)
}
# Deepest chain below t (bytes, t included); marks recursion, unknown and forbidden callees.
function depth(t,    i, c, d, best, bc) {
  if (state[t] == 2) return worst[t]
  if (state[t] == 1) {
    if (!(t in cyc_seen)) { cyc_seen[t] = 1; cycles = cycles "\n  recursion through " name[t] }
    return 0
  }
  state[t] = 1
  best = 0; bc = ""
  for (i = 1; i <= nout[t]; i++) {
    c = out[t, i]
    if (c in defined) d = depth(c)
    else if (c ~ forbid_re) { d = 0; bad_why[t] = bad_why[t] "\n  forbidden callee " c " from " name[t] }
    else if (c in helper) d = helper[c]
    else if (c != "__indirect_call" && c ~ must_define) {
      d = 0; bad_why[t] = bad_why[t] "\n  callee " c " from " name[t] " is not defined in the files (add its source)"
    } else {
      d = 0
      open_why[t] = open_why[t] "\n  " (c == "__indirect_call" ? "indirect call" : "unknown callee " c) " from " name[t]
    }
    if (c in defined && c ~ forbid_re) bad_why[t] = bad_why[t] "\n  forbidden callee " name[c] " from " name[t]
    if (d > best) { best = d; bc = c }
  }
  state[t] = 2
  worst[t] = size[t] + best
  next_of[t] = bc
  return worst[t]
}
# Short display name: no return type, no parameter list.
function short(n,    i) {
  i = index(n, "("); if (i > 1) n = substr(n, 1, i - 1)
  while ((i = index(n, " ")) > 0) n = substr(n, i + 1)
  return n
}
# Collects what is reachable from t (once per node).
function reach(t,    i) {
  if (t in seen) return
  seen[t] = 1
  if (t in defined) for (i = 1; i <= nout[t]; i++) reach(out[t, i])
}
BEGIN { while ((getline hl < helpers) > 0) if (split(hl, hf, " ") == 2) helper[hf[1]] = hf[2] + 0 }
/^node:/ {
  t = field($0, "title"); l = field($0, "label")
  if (index(l, " bytes (") == 0) { if (!(t in name)) name[t] = t; next }
  n = split(l, part, /\\n/)
  sz = part[n]; q = sz
  sub(/ bytes.*/, "", sz); sub(/.*\(/, "", q); sub(/\).*/, "", q)
  defined[t] = 1; name[t] = part[1]; where[t] = part[2]
  if (!(t in size) || sz + 0 > size[t]) size[t] = sz + 0
  if (q != "static") qual[t] = q
  next
}
/^edge:/ { s = field($0, "sourcename"); d = field($0, "targetname"); out[s, ++nout[s]] = d }
END {
  fail = 0
  for (t in defined) if (name[t] ~ entry_re) { entry[t] = 1; nentry++ }
  if (nentry == 0) { print "FAIL no function matches the entries: " entry_re; exit 1 }
  if (whole) { for (t in defined) depth(t) }
  for (t in entry) { depth(t); reach(t) }
  scope_desc = whole ? "in the files" : "reachable from an entry"
  for (t in defined) {
    if (!whole && !(t in seen)) continue
    if (t in qual) { print "FAIL non-static frame (" qual[t] ", VLA or alloca) in " name[t] " at " where[t]; fail = 1 }
    if (t in bad_why) { print "FAIL" bad_why[t]; fail = 1 }
    if ((t in open_why) && (t in seen)) {
      if (open_mode) {
        n = split(substr(open_why[t], 2), ow, "\n")
        for (i = 1; i <= n; i++) if (!(ow[i] in open_seen)) { open_seen[ow[i]] = 1; opens = opens "\n" ow[i] }
      }
      else { print "FAIL unbounded:" open_why[t]; fail = 1 }
    }
  }
  if (cycles != "") { print "FAIL recursion (a cycle in the call graph):" cycles; fail = 1 }
  if (opens != "") print "not counted (--open: the bounds below are lower bounds):" opens
  max = 0
  for (t in entry) {
    line = sprintf("%6d B  %s", worst[t], short(name[t]))
    chain = ""
    for (c = next_of[t]; c != ""; c = (c in defined) ? next_of[c] : "")
      chain = chain " -> " ((c in defined) ? short(name[c]) sprintf(" [%d]", size[c]) : c sprintf(" [%d]", (c in helper) ? helper[c] : 0))
    print line sprintf(" [%d]", size[t]) chain | "sort -rn"
    if (worst[t] > max) { max = worst[t]; maxname = short(name[t]) }
  }
  close("sort -rn")
  printf "worst entry chain: %d bytes (%s); entries: %d\n", max, maxname, nentry
  if (!fail) printf "every function %s has a static frame; no recursion%s\n", scope_desc, forbid_re == "^$" ? "" : "; no forbidden callee"
  if (budget >= 0) {
    if (max > budget) { printf "FAIL stack budget exceeded: %d > %d bytes\n", max, budget; fail = 1 }
    else printf "stack budget: %d <= %d bytes\n", max, budget
  }
  exit fail
}' "${files[@]}"
