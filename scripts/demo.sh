#!/usr/bin/env bash
# The demo of README.md: on a fresh Debian 12 machine (as root or as a user with sudo), installs
# the dependencies, builds the release preset, runs the assist daemon against the built-in
# simulated bike, hot-swaps its strategy over the control socket, shuts it down, and finally
# compares every assist law in the simulator on a 3° hill, in float and fixed point.
#
# Everything the daemon writes (socket, telemetry CSV, log, a copy of the plugins) goes into one
# temporary directory, removed on exit together with the daemon if it is still running. Any
# failing step stops the script with a non-zero exit status.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n== %s\n' "$*"; }

step "dependencies"
scripts/setup-debian.sh

step "build (release preset)"
cmake --preset release
cmake --build --preset release -j"$(nproc)" --target assistd assistctl ebike_builtin_plugins ebike-sim

build=build/release
assistd="$build/service/assistd/assistd"
assistctl="$build/service/assistctl/assistctl"

work="$(mktemp -d "${TMPDIR:-/tmp}/ebike-demo.XXXXXX")"
daemon_pid=""
cleanup() {
  local rc=$?
  if [ -n "$daemon_pid" ] && kill -0 "$daemon_pid" 2>/dev/null; then
    kill "$daemon_pid" 2>/dev/null || true
    wait "$daemon_pid" 2>/dev/null || true
  fi
  if [ "$rc" -ne 0 ] && [ -f "$work/assistd.log" ]; then
    echo "demo: failed (exit $rc); the daemon's log:" >&2
    cat "$work/assistd.log" >&2
  fi
  rm -rf "$work"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# The plugin host loads only from a directory nobody else can write to (mode 0755, owned by
# root or by the user running the daemon): a private copy works whatever the checkout's umask.
install -d -m 0755 "$work/plugins"
install -m 0755 "$build"/plugins/libebike_strategy_*.so "$work/plugins/"
socket="$work/assistd.sock"
ctl() { "$assistctl" --socket "$socket" "$@"; }

step "assistd: torque law, fixed point, 1 kHz, simulated bike (Ho et al.'s 30 N·m / 30 rpm rider)"
# The shipped configuration, with the paths of this demo on top. --duration-s is a backstop: the
# daemon stops by itself even if this script is killed before its trap runs.
"$assistd" --config service/assistd/assistd.toml --plugin-dir "$work/plugins" --socket "$socket" \
  --strategy torque --backend sim --telemetry-csv "$work/telemetry.csv" --duration-s 300 \
  >"$work/assistd.log" 2>&1 &
daemon_pid=$!
for _ in $(seq 1 100); do
  if ctl status >/dev/null 2>&1; then break; fi
  if ! kill -0 "$daemon_pid" 2>/dev/null; then echo "demo: assistd exited at start-up" >&2; exit 1; fi
  sleep 0.1
done
sed 's/^/  log: /' "$work/assistd.log"

step "assistctl status"
ctl status | grep -E '^(running|cycles|period_us|numeric|assist_level|motor_torque_nm):|^  (name|generation|fallback_active|overruns|deadline_fault):|^warnings:'

step "assistctl watch --count 8 --decimate 250 (every 250th record: 4 a second)"
ctl watch --count 8 --decimate 250

for strategy in sppt dppt; do
  step "assistctl switch $strategy"
  ctl switch "$strategy" | grep -E 'switched|swap_cycle|generation|active'
  step "assistctl status after the swap"
  ctl status | grep -E '^(cycles|motor_torque_nm):|^  (name|generation|last_cycle|count|deadline_fault|strategy_faults):'
  ctl watch --count 4 --decimate 250
done

step "assistctl shutdown"
ctl shutdown
daemon_rc=0
wait "$daemon_pid" || daemon_rc=$?
daemon_pid=""
tail -n 1 "$work/assistd.log"
if [ "$daemon_rc" -ne 0 ]; then echo "demo: assistd exited with $daemon_rc" >&2; exit 1; fi
echo "telemetry: $(($(wc -l <"$work/telemetry.csv") - 1)) records logged to the CSV"

step "ebike-sim: every law on a 3° hill, float and fixed point, assist level 3"
# The scenario has no assist-level schedule (level 0: no law would assist), hence the override.
# Extra arguments of this script go to ebike-sim (e.g. --csv /tmp/traces).
"$build/service/simcli/ebike-sim" -s core_float/scenarios/hill_3deg.toml --law all --numeric both \
  --assist-level 3 "$@"
