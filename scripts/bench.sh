#!/usr/bin/env bash
# Builds the benchmarks in the release preset, runs every Google Benchmark program and prints
# ns/step and ratios against baselines measured in the same run (fixed/float per law, chain
# per tick, fixed math vs std double, simulator throughput vs the 10,000x real-time target).
#
# Usage: scripts/bench.sh [--quick]
#   --quick                 1 repetition of 0.05 s per benchmark (a smoke run, ~30 s)
#   EBIKE_BENCH_BUILD_DIR   build elsewhere than the preset's build/release (same settings)
#   EBIKE_BENCH_JOBS        parallel build jobs (default 2)
#
# Why ratios: absolute ns depend on the machine and on whoever else is using it; the ratio of
# two figures measured in the same run, interleaved, is far more stable. Each benchmark runs
# $reps times in random interleaved order (--benchmark_enable_random_interleaving) and the
# median is reported, so a burst of load hits a few repetitions of several benchmarks rather
# than every repetition of one. Raw JSON is kept in <build>/bench-results/.
set -euo pipefail
cd "$(dirname "$0")/.."

min_time=0.1
reps=5
sim_min_time=0.5
if [ "${1:-}" = "--quick" ]; then
  min_time=0.05
  reps=1
  sim_min_time=0.1
fi
jobs="${EBIKE_BENCH_JOBS:-2}"
programs=(ebike_fixed_math_bench ebike_laws_bench ebike_chain_bench ebike_sim_bench ebike_cvt_ekf_bench ebike_conditioning_bench ebike_cvt_control_bench)

scripts/setup-debian.sh >&2
# The ratio table needs python3 (standard library only), which setup-debian.sh does not list
# and a minimal Debian 12 image lacks.
if ! command -v python3 >/dev/null; then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -q && $sudo_cmd apt-get install -y -q --no-install-recommends python3-minimal
fi

if [ -n "${EBIKE_BENCH_BUILD_DIR:-}" ]; then
  build_dir="$EBIKE_BENCH_BUILD_DIR"
  cmake --preset release -B "$build_dir" >/dev/null
  cmake --build "$build_dir" -j"$jobs" --target ebike_benchmarks
else
  build_dir=build/release
  cmake --preset release >/dev/null
  cmake --build --preset release -j"$jobs" --target ebike_benchmarks
fi

out_dir="$build_dir/bench-results"
mkdir -p "$out_dir"
for p in "${programs[@]}"; do
  t="$min_time"
  [ "$p" = ebike_sim_bench ] && t="$sim_min_time"
  echo "bench.sh: running $p (min_time ${t}s x $reps)" >&2
  # Registration order (the cores' law order) for the tables: the JSON is in run order,
  # which random interleaving shuffles.
  "$build_dir/tests/bench/$p" --benchmark_list_tests=true >"$out_dir/$p.order"
  "$build_dir/tests/bench/$p" \
    --benchmark_min_time="$t" \
    --benchmark_repetitions="$reps" \
    --benchmark_enable_random_interleaving=true \
    --benchmark_report_aggregates_only=true \
    --benchmark_out_format=json --benchmark_out="$out_dir/$p.json" >/dev/null 2>"$out_dir/$p.log"
done

python3 - "$out_dir" <<'PY'
# Reads the JSON of every program and prints the compact tables. Standard library only.
import json, pathlib, sys

out_dir = pathlib.Path(sys.argv[1])
runs, cvs, context = {}, {}, None

def base_name(name):
    # UseRealTime appends /real_time to the run name.
    return name[: -len("/real_time")] if name.endswith("/real_time") else name

order = []
for f in sorted(out_dir.glob("*.order")):
    order += [base_name(line.strip()) for line in f.read_text().splitlines() if line.strip()]
for f in sorted(out_dir.glob("*.json")):
    doc = json.loads(f.read_text())
    context = context or doc["context"]
    for b in doc["benchmarks"]:
        name = base_name(b.get("run_name", b["name"]))
        agg = b.get("aggregate_name")
        if agg == "cv":
            cvs[name] = b["cpu_time"]  # the cv aggregate's "time" is a fraction
        elif agg in (None, "median"):
            runs[name] = b
runs = dict(sorted(runs.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order else len(order)))

NS = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}

def ns(name, key="cpu_time"):
    b = runs.get(name)
    return None if b is None else b[key] * NS[b["time_unit"]]

def fmt(v, spec="8.2f"):
    return format(v, spec) if v is not None else format("-", ">" + spec.split(".")[0])

def ratio(a, b):
    return a / b if a is not None and b else None

def laws(prefix):
    seen = []
    for n in runs:
        if n.startswith(prefix + "/") and n.count("/") == 2:
            law = n.split("/")[1]
            if law not in seen:
                seen.append(law)
    return seen

print(f"# {context['date']}  host {context['host_name']}  {context['num_cpus']} CPUs "
      f"@ {context['mhz_per_cpu']} MHz  load {context.get('load_avg', [])}")
print("# medians of the repetitions; CPU time except the simulator (wall); ratios of medians from the same run")

print("\n## Law step alone (laws_bench: synthetic mixed ride), ns/step")
print(f"{'law':<14}{'float':>8}{'fixed':>8}{'fix/flt':>9}")
for law in laws("law"):
    f, x = ns(f"law/{law}/float"), ns(f"law/{law}/fixed")
    print(f"{law:<14}{fmt(f)}{fmt(x)}{fmt(ratio(x, f), '9.2f')}")

print("\n## Chain per tick = law + safety limiter (chain_bench: recorded simulator trace), ns/tick")
print(f"{'law':<14}{'float':>8}{'fixed':>8}{'fix/flt':>9}  |{'hrn flt':>8}{'hrn fix':>8}{'hrn/core flt':>13}{'hrn/core fix':>13}")
for law in laws("chain"):
    f, x = ns(f"chain/{law}/float"), ns(f"chain/{law}/fixed")
    hf, hx = ns(f"harness/{law}/float"), ns(f"harness/{law}/fixed")
    print(f"{law:<14}{fmt(f)}{fmt(x)}{fmt(ratio(x, f), '9.2f')}  |{fmt(hf)}{fmt(hx)}"
          f"{fmt(ratio(hf, f), '13.2f')}{fmt(ratio(hx, x), '13.2f')}")
lf, lx = ns("limiter/float"), ns("limiter/fixed")
print(f"{'limiter alone':<14}{fmt(lf)}{fmt(lx)}{fmt(ratio(lx, lf), '9.2f')}")

print("\n## Fixed-point math vs std double, ns/call")
print(f"{'op':<8}{'fixed':>8}{'double':>8}{'fix/dbl':>9}")
for op in ("mul", "div", "sin", "atan2", "sqrt"):
    x, d = ns(f"BM_{op}_fixed"), ns(f"BM_{op}_double")
    print(f"{op:<8}{fmt(x)}{fmt(d)}{fmt(ratio(x, d), '9.2f')}")

print("\n## Input conditioning stage (conditioning_bench: steady ride, raw stream), ns/tick")
print(f"{'stage':<14}{'float':>8}{'fixed':>8}{'fix/flt':>9}")
cf, cx = ns("BM_ConditioningFloat"), ns("BM_ConditioningFixed")
print(f"{'conditioning':<14}{fmt(cf)}{fmt(cx)}{fmt(ratio(cx, cf), '9.2f')}")

print("\n## CVT EKF step (cvt_ekf_bench; target <= 1000 ns, dense/float >= 3), ns/step")
print(f"{'scheme':<14}{'float':>8}{'dense':>9}{'dense/flt':>10}")
for sch in ("Zoh", "ExplicitEuler", "ImplicitEuler", "Tustin"):
    f, d = ns(f"BM_EkfFloat_{sch}"), ns(f"BM_EkfDense_{sch}")
    print(f"{sch:<14}{fmt(f)}{fmt(d, '9.1f')}{fmt(ratio(d, f), '10.2f')}")

print("\n## CVT cadence / support law (cvt_control_bench: synthetic mixed ride), ns/step")
print(f"{'law':<14}{'float':>8}{'fixed':>8}{'fix/flt':>9}")
vf, vx = ns("BM_CvtControlFloat"), ns("BM_CvtControlFixed")
print(f"{'cvt control':<14}{fmt(vf)}{fmt(vx)}{fmt(ratio(vx, vf), '9.2f')}")

print("\n## Simulator at 1 kHz (target: sim_s_per_wall_s >= 10,000, i.e. x_target >= 1)")
print(f"{'benchmark':<30}{'ms/30 s':>9}{'ns/tick':>9}{'sim_s/wall_s':>14}{'x_target':>10}{'t/t_bare':>9}")
base = runs.get("BM_SimulatorHo30s", {}).get("sim_s_per_wall_s")
for n, b in runs.items():
    if not n.startswith("BM_Simulator"):
        continue
    rate = b.get("sim_s_per_wall_s")
    t = ns(n, "real_time")  # the simulator benchmarks UseRealTime: wall clock
    print(f"{n:<30}{fmt(t / 1e6 if t else None, '9.2f')}{fmt(1e9 / b['ticks_per_s'] if b.get('ticks_per_s') else None, '9.1f')}"
          f"{fmt(rate, '14.0f')}{fmt(b.get('x_target'), '10.2f')}{fmt(ratio(base, rate), '9.2f')}")

if cvs:
    worst = max(cvs.items(), key=lambda kv: kv[1])
    print(f"\n# spread: median CV {sorted(cvs.values())[len(cvs) // 2] * 100:.1f} %, "
          f"worst {worst[1] * 100:.1f} % ({worst[0]})")
print(f"# raw JSON: {out_dir}/")
PY
