#!/usr/bin/env bash
# Daemon benchmarks of issue 3, all in one run on the same machine and settings, reported as
# ratios against baselines measured in that run:
#   1. loop wake-up latency p50/p99/max of assistd (sim backend) vs cyclictest (rt-tests): one
#      thread, the same period, policy/priority, memory locking and duration, run alternately
#      A B A B so that a burst of load from other users lands on both;
#   2. resident memory (VmRSS, VmHWM) of assistd after 10 s with and without mlockall, vs a
#      trivial process (sleep) and vs cyclictest (locked, same run);
#   3. cost of a strategy swap on the loop thread (ebike_daemon_bench) vs one period and the
#      10 us goal.
#
# Usage: scripts/bench-daemon.sh [--quick]
#   --quick                         5 s runs, 1 swap-benchmark repetition (smoke run, ~1 min)
#   EBIKE_BENCH_BUILD_DIR           build elsewhere than the preset's build/release (same settings)
#   EBIKE_BENCH_JOBS                parallel build jobs (default 2)
#   EBIKE_BENCH_CMAKE_ARGS          extra configure arguments (word-split)
#   EBIKE_DAEMON_BENCH_DURATION_S   length of each latency run (default 20)
#   EBIKE_DAEMON_BENCH_ROUNDS       A B rounds (default 2: A B A B); more average out more noise
#
# Why these settings: assistd's loop sleeps with clock_nanosleep(CLOCK_MONOTONIC,
# TIMER_ABSTIME) to a grid start + k*period and records actual - deadline, which is what
# cyclictest does by default (absolute clock_nanosleep on CLOCK_MONOTONIC, -i = period). Both
# fill a 1 us histogram with floor(latency) buckets; the percentiles of both are computed here
# the same way (upper edge of the bucket holding the rank, capped at the maximum), which is
# also how assistd's status reports them. cyclictest runs with --default-system so that it does
# not lower /dev/cpu_dma_latency for itself only.
set -euo pipefail
cd "$(dirname "$0")/.."

duration_s="${EBIKE_DAEMON_BENCH_DURATION_S:-20}"
rounds="${EBIKE_DAEMON_BENCH_ROUNDS:-2}"
swap_reps=3
if [ "${1:-}" = "--quick" ]; then
  duration_s=5
  swap_reps=1
fi
mem_at_s=10                 # the brief: memory after 10 s
[ "$mem_at_s" -lt "$duration_s" ] || mem_at_s=$((duration_s - 1))
period_us=1000
rt_priority=50
jobs="${EBIKE_BENCH_JOBS:-2}"
read -r -a cmake_args <<<"${EBIKE_BENCH_CMAKE_ARGS:-}"

# --- dependencies ------------------------------------------------------------------------------
scripts/setup-debian.sh --bench >&2   # adds rt-tests (cyclictest) and python3

# --- build (release preset only: ASan or debug figures would say nothing) -------------------------
targets=(assistd assistctl ebike_builtin_plugins ebike_daemon_bench)
if [ -n "${EBIKE_BENCH_BUILD_DIR:-}" ]; then
  build_dir="$EBIKE_BENCH_BUILD_DIR"
  cmake --preset release -B "$build_dir" "${cmake_args[@]}" >/dev/null
  cmake --build "$build_dir" -j"$jobs" --target "${targets[@]}" >&2
else
  build_dir=build/release
  cmake --preset release "${cmake_args[@]}" >/dev/null
  cmake --build --preset release -j"$jobs" --target "${targets[@]}" >&2
fi
assistd="$build_dir/service/assistd/assistd"
assistctl="$build_dir/service/assistctl/assistctl"
daemon_bench="$build_dir/tests/bench/ebike_daemon_bench"
out_dir="$build_dir/bench-results/daemon"
rm -rf "$out_dir"
mkdir -p "$out_dir"
work="$(mktemp -d /tmp/ebike-bench-daemon.XXXXXX)"

# Every process this script starts is recorded here and ended by its own pid on exit.
started=()
cleanup() {
  for p in "${started[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT

# --- settings shared by both sides ----------------------------------------------------------------
# SCHED_FIFO for both when this user may have it, SCHED_OTHER for both otherwise; the same for
# mlockall (root, or an unlimited memlock limit).
if chrt -f "$rt_priority" true 2>/dev/null; then policy=fifo; else policy=other; fi
if [ "$(id -u)" -eq 0 ] || [ "$(ulimit -l)" = unlimited ]; then lock=true; else lock=false; fi
ct_args=(-t 1 -i "$period_us" -D "${duration_s}s" -q -h 2048 --default-system)
if [ "$policy" = fifo ]; then ct_args+=(-p "$rt_priority" --policy=fifo); else ct_args+=(-p 0 --policy=other); fi
[ "$lock" = true ] && ct_args+=(-m)

# name, sched_fifo, lock_memory
write_config() {
  cat >"$work/$1.toml" <<EOF
[daemon]
plugin_dir = "$PWD/$build_dir/plugins"
socket = "$work/$1.sock"
duration_s = $((duration_s + 10))   # a safety net only: the script stops it
[strategy]
name = "proportional"
numeric = "fixed"
[loop]
period_us = $period_us
sched_fifo = $2
rt_priority = $rt_priority
lock_memory = $3
[backend]
kind = "sim"
EOF
}
fifo_bool=false
[ "$policy" = fifo ] && fifo_bool=true
write_config locked "$fifo_bool" "$lock"
write_config unlocked "$fifo_bool" false

# pid, output file: VmRSS, VmHWM, VmLck of a running process.
read_memory() {
  grep -E '^(VmRSS|VmHWM|VmLck):' "/proc/$1/status" >"$2" || true
}

# The trivial baseline process for the memory ratio, alive for the whole run.
sleep 100000 &
sleep_pid=$!
started+=("$sleep_pid")

run_cyclictest() {  # run number
  echo "bench-daemon.sh: cyclictest run $1 (${duration_s} s, $policy, mlock $lock)" >&2
  cyclictest "${ct_args[@]}" >"$out_dir/cyclictest-$1.txt" 2>"$out_dir/cyclictest-$1.err" &
  local pid=$!
  started+=("$pid")
  sleep "$mem_at_s"
  read_memory "$pid" "$out_dir/mem-cyclictest-$1.txt"
  read_memory "$sleep_pid" "$out_dir/mem-sleep-$1.txt"
  wait "$pid"
}

run_assistd() {  # config name, run number, seconds
  echo "bench-daemon.sh: assistd run $2 ($1, $3 s)" >&2
  "$assistd" --config "$work/$1.toml" >"$out_dir/assistd-$1-$2.log" 2>&1 &
  local pid=$!
  started+=("$pid")
  sleep "$mem_at_s"
  read_memory "$pid" "$out_dir/mem-assistd-$1-$2.txt"
  sleep "$(($3 - mem_at_s))"
  "$assistctl" --socket "$work/$1.sock" --json status >"$out_dir/status-$1-$2.json"
  kill -TERM "$pid"
  wait "$pid" || echo "bench-daemon.sh: assistd exited with $?" >&2
}

# --- 1 + 2: A B A B, then the unlocked daemon for the memory comparison ---------------------------
for round in $(seq 1 "$rounds"); do
  run_cyclictest "$round"
  run_assistd locked "$round" "$duration_s"
done
run_assistd unlocked 1 $((mem_at_s + 1))

# --- 3: swap cost -------------------------------------------------------------------------------
echo "bench-daemon.sh: ebike_daemon_bench ($swap_reps repetitions)" >&2
EBIKE_PLUGIN_DIR="$PWD/$build_dir/plugins" "$daemon_bench" \
  --benchmark_repetitions="$swap_reps" \
  --benchmark_enable_random_interleaving=true \
  --benchmark_report_aggregates_only=true \
  --benchmark_out_format=json --benchmark_out="$out_dir/daemon_bench.json" >/dev/null 2>"$out_dir/daemon_bench.log"

python3 - "$out_dir" "$policy" "$lock" "$duration_s" "$period_us" "$rounds" <<'PY'
# Reads every result file of this run and prints the tables. Standard library only.
import json, math, pathlib, re, sys

out_dir = pathlib.Path(sys.argv[1])
policy, lock, duration_s, period_us = sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
rounds = int(sys.argv[6])

def pct_from_hist(hist, max_us, fraction):
    # Upper edge of the 1 us bucket holding the 1-based rank ceil(n * fraction), capped at the
    # maximum: assistd's LatencyHistogram::summary() convention.
    total = sum(hist.values())
    rank = max(1, math.ceil(total * fraction))
    seen = 0
    for bucket in sorted(hist):
        seen += hist[bucket]
        if seen >= rank:
            return min(bucket + 1, max_us)
    return max_us

def cyclictest(run):
    text = (out_dir / f"cyclictest-{run}.txt").read_text()
    hist = {}
    for line in text.splitlines():
        m = re.match(r"^(\d+)\s+(\d+)\s*$", line)
        if m and int(m.group(2)):
            hist[int(m.group(1))] = int(m.group(2))
    def field(name):
        m = re.search(rf"# {name}:\s*(\d+)", text)
        return int(m.group(1)) if m else 0
    max_us, overflows = field("Max Latencies"), field("Histogram Overflows")
    if overflows:
        hist[10**9] = overflows  # beyond the histogram: counted at the maximum
    total = sum(hist.values())
    mean = sum((b + 0.5) * n for b, n in hist.items() if b < 10**9) / total if total else 0.0
    return {"count": total, "p50": pct_from_hist(hist, max_us, 0.50), "p99": pct_from_hist(hist, max_us, 0.99),
            "max": float(max_us), "mean": mean, "avg_reported": field("Avg Latencies")}

def assistd(run):
    doc = json.loads((out_dir / f"status-locked-{run}.json").read_text().splitlines()[0])
    st = doc.get("result", doc)
    wl = st["deadline"]["wake_latency"]
    return {"count": wl["count"], "p50": wl["p50_us"], "p99": wl["p99_us"], "max": wl["max_us"],
            "mean": wl["mean_us"], "overruns": st["deadline"]["overruns"], "warnings": st.get("warnings", []),
            "dropped": st.get("telemetry", {}).get("dropped", 0)}

def memory(name):
    f = out_dir / f"mem-{name}.txt"
    vals = {}
    if f.exists():
        for line in f.read_text().splitlines():
            k, v = line.split(":", 1)
            vals[k] = int(v.split()[0])
    return vals

ct = [cyclictest(r) for r in range(1, rounds + 1)]
ours = [assistd(r) for r in range(1, rounds + 1)]
warnings = sorted({w for o in ours for w in o["warnings"]})
fifo_granted = policy == "fifo" and not any("SCHED_FIFO" in w for w in warnings)
lock_granted = lock == "true" and not any("mlockall" in w for w in warnings)

print(f"# assistd vs cyclictest: 1 thread, {period_us} us period, {duration_s} s per run, runs {' '.join(['A B'] * rounds)}")
print(f"# policy {policy.upper()}{' prio 50' if policy == 'fifo' else ''} for both (assistd: "
      f"{'granted' if fifo_granted else 'REFUSED'}), mlockall {'on' if lock == 'true' else 'off'} for both"
      f" (assistd: {'granted' if lock_granted else 'refused' if lock == 'true' else 'off'})")
for w in warnings:
    print(f"# assistd warning: {w}")
print(f"\n## Wake-up latency (actual - deadline), us")
print(f"{'run':<18}{'samples':>9}{'p50':>8}{'p99':>8}{'max':>9}{'mean':>8}")
for i in range(rounds):
    for label, r in ((f"cyclictest {i + 1}", ct[i]), (f"assistd {i + 1}", ours[i])):
        extra = f"   overruns {r['overruns']}, telemetry dropped {r['dropped']}" if "overruns" in r else ""
        print(f"{label:<18}{r['count']:>9}{r['p50']:>8.0f}{r['p99']:>8.0f}{r['max']:>9.1f}{r['mean']:>8.1f}{extra}")

def mean_of(rows, key):
    return sum(r[key] for r in rows) / len(rows)

print(f"\n## Ratio assistd / cyclictest (mean of the {rounds} runs of each; goal p99 <= 1.2)")
print(f"{'':<8}{'assistd':>9}{'cyclictest':>12}{'ratio':>8}{'   per run':<12}")
for key in ("p50", "p99", "max"):
    # max: cyclictest reports whole us (truncated); assistd's maximum is floored the same way.
    adj = (lambda v: math.floor(v)) if key == "max" else (lambda v: v)
    a = mean_of([{key: adj(o[key])} for o in ours], key)
    c = mean_of(ct, key)
    per = "  ".join(f"{adj(o[key]) / r[key]:.2f}" if r[key] else "-" for o, r in zip(ours, ct))
    print(f"{key:<8}{a:>9.1f}{c:>12.1f}{(a / c if c else float('nan')):>8.2f}   {per}")

print(f"\n## Resident memory after the {min(10, duration_s - 1)} s mark, kB (/proc/<pid>/status)")
sleep_mem = memory("sleep-1")
rows = [("assistd, mlockall", memory("assistd-locked-1")), 
        ("assistd, no mlockall", memory("assistd-unlocked-1")), ("cyclictest" + (", -m" if lock == "true" else ""), memory("cyclictest-1")),
        ("sleep (baseline)", sleep_mem)]
print(f"{'process':<28}{'VmRSS':>9}{'VmHWM':>9}{'VmLck':>9}{'RSS/sleep':>11}")
for label, m in rows:
    rss = m.get("VmRSS")
    ratio = f"{rss / sleep_mem['VmRSS']:.1f}" if rss and sleep_mem.get("VmRSS") else "-"
    print(f"{label:<28}{rss or 0:>9}{m.get('VmHWM', 0):>9}{m.get('VmLck', 0):>9}{ratio:>11}")
ct_rss = memory("cyclictest-1").get("VmRSS")
our_rss = memory("assistd-locked-1").get("VmRSS")
if ct_rss and our_rss:
    print(f"# assistd (mlockall) / cyclictest RSS: {our_rss / ct_rss:.1f}")

print(f"\n## Swap on the loop thread (ebike_daemon_bench: take pending + reset + retire, the loop's own cost record)")
doc = json.loads((out_dir / "daemon_bench.json").read_text())
runs = {}
for b in doc["benchmarks"]:
    name = re.sub(r"/(iterations:\d+|manual_time)", "", b.get("run_name", b["name"]))
    if b.get("aggregate_name") in (None, "median"):
        runs[name] = b
clock = runs.get("BM_ClockPair")
clock_ns = clock["cpu_time"] if clock else None
print(f"{'variant':<26}{'mean ns':>9}{'p50':>8}{'p99':>8}{'max':>8}{'x period':>10}{'x 10us':>8}{'rt':>4}")
order = ("empty", "proportional", "sppt", "hybrid")
def swap_order(kv):  # registration order: strategy, then float before fixed
    parts = kv[0].split("/")
    return (order.index(parts[1]) if len(parts) > 2 and parts[1] in order else len(order), parts[-1] != "float")
for name, b in sorted(runs.items(), key=swap_order):
    if not name.startswith("swap/"):
        continue
    if b.get("error_occurred"):
        print(f"{name:<26} error: {b.get('error_message')}")
        continue
    print(f"{name:<26}{b['swap_ns']:>9.0f}{b['p50_ns']:>8.0f}{b['p99_ns']:>8.0f}{b['max_ns']:>8.0f}"
          f"{b['x_period']:>10.5f}{b['x_goal']:>8.3f}{'F' if b.get('rt_fifo') else 'O':>4}")
if clock_ns is not None:
    print(f"# baseline in the same run: two CLOCK_MONOTONIC reads (included in every swap figure) = {clock_ns:.0f} ns")
print(f"# medians of the repetitions; rt F = SCHED_FIFO granted to the loop, O = SCHED_OTHER")
print(f"# raw results: {out_dir}/")
PY
