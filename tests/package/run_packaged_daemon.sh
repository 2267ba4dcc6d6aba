#!/usr/bin/env bash
# Runs the packaged daemon from an unpacked assistd package (dpkg-deb -x) under qemu-user
# against the sim backend, driven by the packaged assistctl (also under qemu): start, status,
# a strategy swap, status again, a clean shutdown (docs/cross.md).
# Usage: run_packaged_daemon.sh ARCH PACKAGE_DIR
set -euo pipefail
arch=${1:?usage: run_packaged_daemon.sh ARCH PACKAGE_DIR}
pkgdir=${2:?usage: run_packaged_daemon.sh ARCH PACKAGE_DIR}
case "$arch" in
  aarch64) deb_arch=arm64; triple=aarch64-linux-gnu; qemu=(qemu-aarch64 -cpu cortex-a53) ;;
  armhf) deb_arch=armhf; triple=arm-linux-gnueabihf; qemu=(qemu-arm -cpu cortex-a7) ;;
  *) echo "run_packaged_daemon: unknown ARCH $arch" >&2; exit 2 ;;
esac
# The cross libc beside the loader of -L (scripts/cross-test.sh, docs/cross.md); libsystemd0
# comes from the multiarch /usr/lib/<triple>, as it would from the Pi's.
qemu+=(-L "/usr/$triple" -E "LD_LIBRARY_PATH=/usr/$triple/lib")
deb=$(ls "$pkgdir"/assistd_*_"$deb_arch".deb)
# A short directory: the control socket's path must fit sockaddr_un (108 bytes).
work=$(mktemp -d /tmp/ebike-pkg.XXXXXX)
daemon_pid=""
cleanup() {
  if [ -n "$daemon_pid" ] && kill -0 "$daemon_pid" 2>/dev/null; then kill -KILL "$daemon_pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL $*"; [ -f "$work/daemon.log" ] && sed 's/^/  assistd: /' "$work/daemon.log"; exit 1; }

dpkg-deb -x "$deb" "$work/root"
root=$work/root
sock=$work/s
ctl() { "${qemu[@]}" "$root/usr/bin/assistctl" --socket "$sock" --timeout-ms 10000 "$@"; }

# GIVEN the packaged configuration, plugins and daemon WHEN assistd starts on the sim backend
# (paths redirected into the unpacked tree; --no-realtime: no SCHED_FIFO busy loop under
# emulation on a shared machine; --duration-s: a bound if the shutdown below never arrives)
# THEN its control socket appears
"${qemu[@]}" "$root/usr/sbin/assistd" --config "$root/etc/assistd/assistd.toml" \
  --plugin-dir "$root/usr/lib/ebike/plugins" --socket "$sock" --backend sim \
  --strategy torque --no-realtime --duration-s 120 >"$work/daemon.log" 2>&1 &
daemon_pid=$!
for _ in $(seq 1 300); do
  [ -S "$sock" ] && break
  kill -0 "$daemon_pid" 2>/dev/null || fail "assistd exited before its socket appeared"
  sleep 0.1
done
[ -S "$sock" ] || fail "no control socket after 30 s"
echo "ok   assistd ($deb_arch, under ${qemu[0]}) is serving $sock"

# GIVEN the running daemon WHEN assistctl asks for status THEN it runs the start-up strategy
# in the packaged configuration's numerics (fixed) and its loop is counting cycles
status1=$(ctl status) || fail "assistctl status failed"
printf '%s\n' "$status1" | sed 's/^/  /'
grep -Eq '^ *name: torque$' <<<"$status1" || fail "status does not name the start-up strategy torque"
grep -Eq '^ *numeric: fixed$' <<<"$status1" || fail "status does not report fixed numerics"
cycles1=$(sed -n 's/^ *cycles: \([0-9]*\)$/\1/p' <<<"$status1" | head -1)
[ -n "$cycles1" ] || fail "status reports no cycle count"
echo "ok   status: torque, fixed, cycle $cycles1"

# GIVEN the daemon running torque WHEN assistctl switches to sppt THEN the reply names sppt as
# active with generation 1 (the first requested swap)
reply=$(ctl switch sppt) || fail "assistctl switch sppt failed"
printf '%s\n' "$reply" | sed 's/^/  /'
grep -q '^switched to sppt$' <<<"$reply" || fail "no 'switched to sppt'"
grep -Eq '^ *active: sppt$' <<<"$reply" || fail "switch reply: sppt is not active"
grep -Eq '^ *generation: 1$' <<<"$reply" || fail "switch reply: generation is not 1"
echo "ok   switch: sppt active, generation 1"

# GIVEN the swap WHEN status is asked again THEN sppt runs and the loop has advanced
status2=$(ctl status) || fail "assistctl status (after the swap) failed"
grep -Eq '^ *name: sppt$' <<<"$status2" || fail "status after the swap does not name sppt"
cycles2=$(sed -n 's/^ *cycles: \([0-9]*\)$/\1/p' <<<"$status2" | head -1)
[ -n "$cycles2" ] && [ "$cycles2" -gt "$cycles1" ] || fail "the loop did not advance ($cycles1 -> $cycles2)"
echo "ok   status: sppt, cycle $cycles2 > $cycles1"

# GIVEN the daemon WHEN assistctl sends shutdown THEN the daemon exits with status 0
ctl shutdown >/dev/null || fail "assistctl shutdown failed"
for _ in $(seq 1 200); do
  kill -0 "$daemon_pid" 2>/dev/null || break
  sleep 0.1
done
kill -0 "$daemon_pid" 2>/dev/null && fail "assistd still running 20 s after shutdown"
set +e
wait "$daemon_pid"
code=$?
set -e
daemon_pid=""
[ "$code" -eq 0 ] || fail "assistd exited with status $code"
echo "ok   shutdown: assistd exited 0"
