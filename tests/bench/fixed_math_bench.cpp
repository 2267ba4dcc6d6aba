// Cost per call of the Q-format math against the double-precision libm baseline, in one run.
// Inputs come from a pre-filled ring of 1024 varied values (the index is the only per-call
// overhead, identical for the fixed and the double variants), and every result goes through
// benchmark::DoNotOptimize so no call is folded away.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>

#include "ebike/fixed/math.hpp"

namespace {

using ebike::fixed::BinaryAngle;
using ebike::fixed::Q8_23;

constexpr std::size_t kRing = 1024;

struct Inputs {
  std::array<Q8_23, kRing> qa{};
  std::array<Q8_23, kRing> qb{};
  std::array<BinaryAngle, kRing> angle{};
  std::array<double, kRing> da{};
  std::array<double, kRing> db{};
  std::array<double, kRing> radians{};
};

const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs v;
    std::mt19937_64 engine(1234);
    std::uniform_int_distribution<std::int32_t> raw(-(1 << 28), 1 << 28);  // +-32: no saturation
    for (std::size_t i = 0; i < kRing; ++i) {
      v.qa[i] = Q8_23::from_raw(raw(engine));
      v.qb[i] = Q8_23::from_raw(raw(engine) | 1);  // never zero
      v.angle[i] = BinaryAngle::from_raw(static_cast<std::uint32_t>(engine()));
      v.da[i] = v.qa[i].to_double();
      v.db[i] = v.qb[i].to_double();
      v.radians[i] = v.angle[i].to_radians();
    }
    return v;
  }();
  return in;
}

template <class F>
void run(benchmark::State& state, F f) {
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f(i));
    i = (i + 1) & (kRing - 1);
  }
}

void BM_mul_fixed(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return in.qa[i] * in.qb[i]; });
}
void BM_mul_double(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return in.da[i] * in.db[i]; });
}
void BM_div_fixed(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return ebike::fixed::div<Q8_23>(in.qa[i], in.qb[i]); });
}
void BM_div_double(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return in.da[i] / in.db[i]; });
}
void BM_sin_fixed(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return ebike::fixed::sin(in.angle[i]); });
}
void BM_sin_double(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return std::sin(in.radians[i]); });
}
void BM_atan2_fixed(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return ebike::fixed::atan2(in.qa[i], in.qb[i]); });
}
void BM_atan2_double(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return std::atan2(in.da[i], in.db[i]); });
}
void BM_sqrt_fixed(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return ebike::fixed::sqrt(ebike::fixed::abs(in.qa[i])); });
}
void BM_sqrt_double(benchmark::State& s) {
  const auto& in = inputs();
  run(s, [&](std::size_t i) { return std::sqrt(std::fabs(in.da[i])); });
}

}  // namespace

BENCHMARK(BM_mul_fixed);
BENCHMARK(BM_mul_double);
BENCHMARK(BM_div_fixed);
BENCHMARK(BM_div_double);
BENCHMARK(BM_sin_fixed);
BENCHMARK(BM_sin_double);
BENCHMARK(BM_atan2_fixed);
BENCHMARK(BM_atan2_double);
BENCHMARK(BM_sqrt_fixed);
BENCHMARK(BM_sqrt_double);
