// ns per step of the CVT cadence / support law (issue 5), float and fixed. The Estimate stream is
// a synthetic mixed ride (rest with a foot on the pedal, start, cruise with a Deruyter stroke,
// pushes beyond MG1's limit, stop, backpedalling, high speed), precomputed so that only the step
// is timed; the fixed stream is converted once beforehand. scripts/bench.sh prints fixed/float.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "ebike/cvt/control.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"

namespace {

using namespace ebike;

std::vector<cvt::Estimate> stream(const cvt::CadenceControlParams& p) {
  const cvt::DrivetrainParams& d = p.drivetrain;
  std::vector<cvt::Estimate> out;
  for (int i = 0; i < 8192; ++i) {
    const double t = 1e-3 * i;
    const double phase = std::fmod(t, 8.192);
    double v = 0.0, offset = 0.0, amp = 0.0;
    if (phase < 1.0) {
      offset = 10.0;
    } else if (phase < 5.0) {
      v = std::min(7.0, 1.5 * (phase - 1.0));
      offset = 4.0;
      amp = phase < 4.5 ? 16.0 : 60.0;
    } else if (phase < 6.0) {
      v = 7.0;
    } else if (phase < 7.0) {
      v = 7.0 - 2.0 * (phase - 6.0);
      offset = -12.0;
    } else {
      v = 5.0 + 6.0 * (phase - 7.0);
      offset = 3.0;
    }
    const double crank = p.omega_opt_rad_s * std::min(1.0, v / p.v_switch_mps);
    cvt::Estimate e{};
    e.valid = true;
    e.mode = v < 0.05 ? cvt::EstimatorMode::kStandstill : cvt::EstimatorMode::kSine;
    e.bike_speed_mps = v;
    e.wheel_speed_rad_s = v / d.wheel_radius_m;
    e.crank_speed_rad_s = crank;
    e.mg1_speed_rad_s =
        ((1.0 + d.rho) * e.wheel_speed_rad_s - d.k_ring_crank * crank) / (d.rho * d.k_mg1_sun);
    e.cyclist_offset_nm = offset;
    e.cyclist_max_nm = amp;
    e.cyclist_torque_nm = amp * (0.5 * std::sin(2.0 * crank * t) + 0.5) + offset;
    out.push_back(e);
  }
  return out;
}

void BM_CvtControlFloat(benchmark::State& state) {
  const cvt::CadenceControlParams p{};
  const std::vector<cvt::Estimate> in = stream(p);
  cvt::CadenceController law(p);
  std::size_t i = 0;
  for (auto _ : state) {
    cvt::Command c = law.step(in[i]);
    benchmark::DoNotOptimize(c);
    if (++i == in.size()) i = 0;
  }
}
BENCHMARK(BM_CvtControlFloat);

void BM_CvtControlFixed(benchmark::State& state) {
  const cvt::CadenceControlParams p{};
  std::vector<fixed::cvt::Estimate> in;
  for (const cvt::Estimate& e : stream(p)) in.push_back(fixed::host::to_fixed(e));
  fixed::cvt::CadenceController law(fixed::host::to_fixed(p));
  std::size_t i = 0;
  for (auto _ : state) {
    fixed::cvt::Command c = law.step(in[i]);
    benchmark::DoNotOptimize(c);
    if (++i == in.size()) i = 0;
  }
}
BENCHMARK(BM_CvtControlFixed);

}  // namespace
