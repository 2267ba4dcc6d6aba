#!/usr/bin/env bash
# Upper bound of the stack that library helpers (libgcc's __aeabi_*, newlib's memcpy/memset)
# use, measured from their disassembly, for stack_check.sh --helpers. The helpers are assembler
# or were built without -fstack-usage, so GCC's call graph knows nothing of their frames.
#
# Usage: helper_stack.sh OBJDUMP LIBRARY... -- SYMBOL...
# Prints "SYMBOL BYTES" for each SYMBOL. BYTES = every push / stmdb sp! (4 bytes a register),
# every "sub sp, #N" and every pre-decrement store "[sp, #-N]!" anywhere in the function (as if all its paths ran at once), plus the deepest
# helper it calls or branches into (bl, b, b.w to another function, followed through the same
# libraries). Exit 1 when a SYMBOL or a callee is not found, or a callee chain is recursive:
# the bound would then be unknown.
set -uo pipefail
objdump=${1:?usage: helper_stack.sh OBJDUMP LIBRARY... -- SYMBOL...}; shift
libs=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do libs+=("$1"); shift; done
[ $# -gt 0 ] && shift
[ ${#libs[@]} -gt 0 ] && [ $# -gt 0 ] || { echo "helper_stack: usage: OBJDUMP LIBRARY... -- SYMBOL..." >&2; exit 2; }
for l in "${libs[@]}"; do [ -f "$l" ] || { echo "helper_stack: no such library: $l" >&2; exit 2; }; done

# Aliases (__aeabi_ldiv0 and __aeabi_idiv0 share one address): objdump names only one of the
# symbols at an address, nm lists them all: "lib.a[member.o]: SYMBOL T VALUE SIZE".
nm_tool=${objdump%objdump}nm
aliases=$("$nm_tool" -A --defined-only --format=posix "${libs[@]}" 2>/dev/null |
  awk '$3 ~ /^[TtWw]$/ { m = $1; sub(/^.*\[/, "", m); sub(/\]:$/, "", m); v = $4; sub(/^0+/, "", v); v = "x" v; print m, v, $2 }')

"$objdump" -d --no-show-raw-insn "${libs[@]}" 2>/dev/null | awk -v wanted="$*" -v aliases="$aliases" '
# A function header: "0000010c <__aeabi_uidivmod>:"
BEGIN {
  n = split(aliases, al, "\n")
  for (i = 1; i <= n; i++) { split(al[i], f, " "); at[f[1], f[2]] = at[f[1], f[2]] " " f[3] }
}
# An archive member: "_dvmd_tls.o:     file format elf32-littlearm"
/:[[:space:]]+file format / { member = $1; sub(/:$/, "", member); next }
/^[0-9a-f]+ <[^>]+>:$/ {
  cur = $2; sub(/^</, "", cur); sub(/>:$/, "", cur)
  addr = $1; sub(/^0+/, "", addr); addr = "x" addr
  k = split(at[member, addr], names, " ")
  for (i = 1; i <= k; i++) if (names[i] != cur && !(names[i] in alias_of)) alias_of[names[i]] = cur
  if (cur in own) dup[cur] = 1   # the first definition (library order) wins, as the linker does
  else own[cur] = 1
  next
}
/^$/ { next }
cur != "" && !(cur in dup) {
  line = $0
  if (line ~ /\t(push(\.w)?\t|stmdb(\.w)?\tsp!, )\{/) {
    regs = line; sub(/.*\{/, "", regs); sub(/\}.*/, "", regs)
    own_bytes[cur] += 4 * split(regs, r, ",")
  } else if (line ~ /\tsub(\.w|w)?\tsp, (sp, )?#/) {
    n = line; sub(/.*#/, "", n); sub(/[^0-9].*/, "", n)
    own_bytes[cur] += n + 0
  } else if (line ~ /\[sp, #-[0-9]+\]!/) {   # str/strd with pre-decrement: "[sp, #-16]!"
    n = line; sub(/.*\[sp, #-/, "", n); sub(/[^0-9].*/, "", n)
    own_bytes[cur] += n + 0
  }
  # Calls and branches into another function: "bl 0 <__udivmoddi4>", "b.n 0 <__divsi3>".
  if (line ~ /\t(bl|b|b\.n|b\.w|blx)\t[0-9a-f]+ <[^>]+>/) {
    t = line; sub(/.*</, "", t); sub(/>.*/, "", t); sub(/\+0x[0-9a-f]+$/, "", t)
    if (t != cur) { callee[cur, ++ncallee[cur]] = t }
  }
}
function bound(f,    i, c, b, best) {
  if (!(f in own) && (f in alias_of)) f = alias_of[f]
  if (!(f in own)) { missing = missing " " f; return 0 }
  if (state[f] == 2) return total[f]
  if (state[f] == 1) { cyclic = cyclic " " f; return 0 }
  state[f] = 1; best = 0
  for (i = 1; i <= ncallee[f]; i++) { b = bound(callee[f, i]); if (b > best) best = b }
  state[f] = 2; total[f] = own_bytes[f] + best
  return total[f]
}
END {
  n = split(wanted, w, " ")
  for (i = 1; i <= n; i++) print w[i], bound(w[i])
  if (missing != "") { print "helper_stack: not found:" missing > "/dev/stderr"; exit 1 }
  if (cyclic != "") { print "helper_stack: recursive helpers:" cyclic > "/dev/stderr"; exit 1 }
}'
