#!/usr/bin/env bash
# Compiles one more translation unit exactly as a fixed path of the given build tree is
# compiled (the compile command of the first source matching TEMPLATE_REGEX in the tree's
# compile_commands.json, with SOURCE swapped in: the same compiler, -mgeneral-regs-only, include
# directories, warnings as errors) and checks its object with check_objects.sh. The companion
# of the plugin fixed-path check uses it to show that a double operation in a step_q cannot get
# through (docs/codegen.md, "Plugins").
# Usage: fixed_tu_check.sh NM COMPILE_COMMANDS TEMPLATE_REGEX SOURCE OBJECT
# Exit 1 when SOURCE does not compile with those flags or its object is rejected; 2 on usage
# errors (no such database, no matching command).
set -uo pipefail
nm_tool=${1:?usage: fixed_tu_check.sh NM COMPILE_COMMANDS TEMPLATE_REGEX SOURCE OBJECT}
db=${2:?usage: fixed_tu_check.sh NM COMPILE_COMMANDS TEMPLATE_REGEX SOURCE OBJECT}
template=${3:?usage: fixed_tu_check.sh NM COMPILE_COMMANDS TEMPLATE_REGEX SOURCE OBJECT}
source=${4:?usage: fixed_tu_check.sh NM COMPILE_COMMANDS TEMPLATE_REGEX SOURCE OBJECT}
object=${5:?usage: fixed_tu_check.sh NM COMPILE_COMMANDS TEMPLATE_REGEX SOURCE OBJECT}
here=$(cd "$(dirname "$0")" && pwd)
[ -r "$db" ] || { echo "fixed_tu_check: cannot read $db" >&2; exit 2; }
[ -r "$source" ] || { echo "fixed_tu_check: cannot read $source" >&2; exit 2; }
# One grep: a pipeline into grep -m1 could end in SIGPIPE, which pipefail reports as failure.
line=$(grep -m1 -E -- "^  \"command\": .*${template}\",\$" "$db") ||
  { echo "fixed_tu_check: no compile command for /$template/ in $db" >&2; exit 2; }
# One command of the database, unescaped as mcu_build.sh does for the firmware tick.
cmd=$(sed 's/^  "command": "\(.*\)",$/\1/; s/\\"/"/g; s/\\\\/\\/g' <<<"$line")
cmd=$(sed -E 's/ -o [^ ]+/ /; s/ -c [^ ]+/ /; s/ -M(D|MD)( |$)/ /g; s/ -M[TFQ] [^ ]+/ /g' <<<"$cmd")
grep -q -- "-mgeneral-regs-only" <<<"$cmd" ||
  { echo "fixed_tu_check: the template command has no -mgeneral-regs-only: wrong tree" >&2; exit 2; }
mkdir -p "$(dirname "$object")"
rm -f "$object"
if ! out=$(eval "$cmd -c \"$source\" -o \"$object\"" 2>&1); then
  printf '%s\n' "$out"
  echo "FAIL $source does not compile as a fixed path (-mgeneral-regs-only, warnings as errors)"
  exit 1
fi
"$here/check_objects.sh" "$nm_tool" "$object"
