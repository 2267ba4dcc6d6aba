// ns per tick of the conditioning stage, float and fixed (issue 4). The raw stream is a
// steady ride (60 rpm PAS, 5 m/s Hall wheel, a rectified-sine torque with −1..+2 counts of noise) on
// the product's torque front end (flt::product_torque_sensor, the stage's defaults),
// precomputed so that only the stage is timed; the crank angle is interpolated (default).
// The fixed/float ratio is printed by scripts/bench.sh from the two results.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "ebike/fixed/conditioning/stage.hpp"
#include "ebike/fixed/host/conditioning_convert.hpp"
#include "ebike/float/conditioning/stage.hpp"
#include "ebike/float/conditioning/torque_sensor.hpp"

namespace {

using namespace ebike;

std::vector<law::RawSensorInput> stream() {
  constexpr double kPi = 3.14159265358979323846;
  const flt::TorqueSensorSpec sensor = flt::product_torque_sensor();
  std::vector<law::RawSensorInput> out;
  std::uint32_t noise = 1;
  double crank = 0.0;
  double wheel = 0.0;
  for (int i = 0; i < 4096; ++i) {
    crank += 2.0 * kPi * 1e-3;
    wheel += 5.0 / 0.35 * 1e-3;
    noise = noise * 1664525u + 1013904223u;
    const double torque = i < 300 ? 0.0 : 30.0 * std::fabs(std::sin(crank));
    law::RawSensorInput r;
    r.torque_adc_counts = static_cast<std::uint16_t>(sensor.counts(sensor.volts_at(torque)) +
                                                     static_cast<std::int32_t>(noise >> 30) - 1);
    r.pas_edge_count = static_cast<std::int32_t>(std::floor(crank / (2.0 * kPi / 96.0)));
    r.hall_sector = static_cast<std::uint8_t>(
        static_cast<std::int64_t>(std::floor(wheel * 20.0 / (kPi / 3.0))) % 6);
    r.assist_level = 3;
    out.push_back(r);
  }
  return out;
}

template <class Stage, class Params>
void run(benchmark::State& state, const Params& params) {
  const std::vector<law::RawSensorInput> raws = stream();
  Stage stage(params);
  for (std::size_t i = 0; i < 300; ++i)
    benchmark::DoNotOptimize(stage.step(raws[i]));  // past calibration
  std::size_t i = 300;
  for (auto _ : state) {
    auto out = stage.step(raws[i]);
    benchmark::DoNotOptimize(out);
    if (++i == raws.size()) i = 300;
  }
}

void BM_ConditioningFloat(benchmark::State& state) {
  run<flt::ConditioningStage>(state, flt::ConditioningParams{});
}
void BM_ConditioningFixed(benchmark::State& state) {
  run<fixed::ConditioningStage>(state, fixed::host::to_fixed(flt::ConditioningParams{}));
}
BENCHMARK(BM_ConditioningFloat);
BENCHMARK(BM_ConditioningFixed);

}  // namespace
