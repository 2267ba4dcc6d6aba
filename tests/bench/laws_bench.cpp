// ns per step of every assist law, float and fixed, on a realistic mixed ride (pedalling with
// Ho's rectified-sine torque, a stop, backward pedalling, walk, a hard restart).
// Registered for every pair of fixed::host::for_each_law_pair: law/<name>/float and /fixed.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "ebike/fixed/host/law_convert.hpp"

namespace {

using FInput = ebike::law::AssistInput<ebike::flt::Numerics>;
using XInput = ebike::law::AssistInput<ebike::fixed::Numerics>;
constexpr std::size_t kSamples = 8192;  // power of two: the index wraps with a mask

std::vector<FInput> make_inputs() {
  std::vector<FInput> out;
  out.reserve(kSamples);
  double angle = 0.0;
  for (std::size_t k = 0; k < kSamples; ++k) {
    FInput in{};
    const double phase = static_cast<double>(k) / static_cast<double>(kSamples);
    // 5 rad/s .. 9 rad/s cadence, a short stop and backward section, walk near the end.
    double cadence = 5.0 + 4.0 * phase;
    if (phase > 0.55 && phase < 0.6) cadence = 0.0;
    if (phase >= 0.6 && phase < 0.65) cadence = -3.0;
    angle = std::fmod(angle + cadence * 1e-3 + 6.283185307179586, 6.283185307179586);
    in.pedal_torque_nm = (10.0 + 60.0 * phase) * std::abs(std::sin(angle));
    in.crank_angle = angle;
    in.cadence_rad_s = cadence;
    in.wheel_speed_mps = 0.5 + 8.0 * phase;
    in.dt_s = 1e-3;
    in.assist_level = static_cast<std::uint8_t>(1 + (k / 1024) % 5);
    in.walk = phase > 0.9;
    out.push_back(in);
  }
  return out;
}

const std::vector<FInput>& float_inputs() {
  static const std::vector<FInput> inputs = make_inputs();
  return inputs;
}

const std::vector<XInput>& fixed_inputs() {
  static const std::vector<XInput> inputs = [] {
    std::vector<XInput> out;
    for (const auto& in : float_inputs()) out.push_back(ebike::fixed::host::to_fixed(in));
    return out;
  }();
  return inputs;
}

template <class Law, class Params, class Inputs>
void run_law(benchmark::State& state, const Params& params, const Inputs& inputs) {
  Law law{params};
  std::size_t i = 0;
  for (auto _ : state) {
    auto command = law.step(inputs[i]);
    benchmark::DoNotOptimize(command);
    i = (i + 1) & (kSamples - 1);
  }
  state.SetItemsProcessed(state.iterations());
}

const int kRegistered = [] {
  ebike::fixed::host::for_each_law_pair([](auto pair) {
    using P = decltype(pair);
    const std::string name = "law/" + std::string(P::name);
    benchmark::RegisterBenchmark((name + "/float").c_str(), [](benchmark::State& state) {
      run_law<typename P::float_law>(state, ebike::flt::default_assist_params(), float_inputs());
    });
    benchmark::RegisterBenchmark((name + "/fixed").c_str(), [](benchmark::State& state) {
      run_law<typename P::fixed_law>(state, ebike::fixed::default_assist_params(), fixed_inputs());
    });
  });
  return 0;
}();

}  // namespace
