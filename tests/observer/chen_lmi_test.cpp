// Unit tests of Chen et al.'s LMI velocity controller (ebike/float/laws/chen.hpp and its fixed
// twin ebike/fixed/laws/chen.hpp): eq (10), the state feedback of eq (31) and its closed-loop
// poles, the level → v_d mapping, anti-windup, gating, garbage inputs, hand-over, and the
// float/fixed equivalence.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/laws/chen.hpp"
#include "ebike/float/laws/chen.hpp"
#include "ebike/float/laws/defaults.hpp"

namespace ebike {
namespace {

using FInput = law::AssistInput<flt::Numerics>;
using FSeed = law::AssistSeed<flt::Numerics>;

// Chen nomenclature: r = 0.1524 m, I = 0.9 kg·m²; B_u = r/I of eq (14).
constexpr double kRadiusM = 0.1524;
constexpr double kInertiaKgM2 = 0.9;
constexpr double kBu = kRadiusM / kInertiaKgM2;

FInput input(double speed_mps, std::uint8_t level, double dt_s = 1e-3) {
  FInput in{};
  in.wheel_speed_mps = speed_mps;
  in.cadence_rad_s = 5.0;
  in.pedal_torque_nm = 10.0;
  in.dt_s = dt_s;
  in.assist_level = level;
  return in;
}

// Roots of s² + b s + c.
std::pair<std::complex<double>, std::complex<double>> quadratic_roots(double b, double c) {
  const std::complex<double> disc = std::sqrt(std::complex<double>(b * b - 4.0 * c, 0.0));
  return {(-b - disc) / 2.0, (-b + disc) / 2.0};
}

class ChenLmiTest : public ::testing::Test {
 protected:
  ChenLmiTest() {
    params_.rated_torque_nm = 20.0;
    params_.handover_rate_per_s = 5.0;
  }
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN the default parameters WHEN read THEN they are Chen's published gain and the SI form of eq (10)
TEST_F(ChenLmiTest, DefaultsAreThePublishedGainAndEquation10InSi) {
  EXPECT_DOUBLE_EQ(params_.chen_gain_speed_nm_s_per_m, -1.9495);
  EXPECT_DOUBLE_EQ(params_.chen_gain_integral_nm_per_m, 0.1518);
  // Eq (4) with the radius kept: r·C_w·ρ·A/2 (ρ = γ as a mass density).
  EXPECT_NEAR(params_.chen_wind_nm_s2_per_m2, kRadiusM * 1.8 * 1.293 * 0.35 / 2.0, 1e-7);
  EXPECT_NEAR(params_.chen_rolling_torque_nm, 1.0080 * 9.8, 1e-12);  // 1.0080 kgf·m
  // Level 1 is the seed's scenario (5 km/h), level 5 the EN 15194 cut-off speed.
  EXPECT_NEAR(params_.chen_target_speed_mps[1], 5.0 / 3.6, 1e-12);
  EXPECT_NEAR(params_.chen_target_speed_mps[5], 25.0 / 3.6, 1e-12);
}

// GIVEN the law engaged at the commanded speed WHEN stepped once THEN its output is eq (10) exactly
TEST_F(ChenLmiTest, AtTheCommandedSpeedTheOutputIsTheEquilibriumTorque) {
  for (double v : {0.5, 5.0 / 3.6, 3.0}) {
    params_.chen_target_speed_mps[2] = v;
    flt::ChenLmi law{params_};
    const double out = law.step(input(v, 2)).motor_torque_nm;
    const double expected = params_.chen_wind_nm_s2_per_m2 * v * v + params_.chen_rolling_torque_nm;
    EXPECT_NEAR(out, expected, 1e-12) << v;
    EXPECT_NEAR(law.deviation_torque_nm(), 0.0, 1e-12);
  }
}

// GIVEN the law and Chen's design plant (I/r) dv/dt = τ_b − τ_w − τ_r,0 WHEN the loop is linearised by finite differences of the law itself THEN its poles are Chen's ≈ −0.126, −0.204
TEST_F(ChenLmiTest, LinearisedLoopWithThePublishedGainHasThePublishedPoles) {
  const double v0 = 5.0 / 3.6;
  const double dv = 1e-4;
  const double dt = 1e-3;
  params_.chen_target_speed_mps[1] = v0;
  params_.chen_command_rate_per_s = 0.0;  // hold v_d: a pure state-feedback linearisation
  // ∂τ_b/∂v at fixed integral: engage at v0, then step with v0 + dv.
  auto output_at = [&](double v) {
    flt::ChenLmi law{params_};
    law.step(input(v0, 1, 0.0));  // engage, v_d = v0, zero-length tick
    return law.step(input(v, 1, 0.0)).motor_torque_nm;
  };
  const double du_dv = (output_at(v0 + dv) - output_at(v0 - dv)) / (2.0 * dv);
  // The plant's own wind slope: what eq (10) compensates.
  const double dtau_w_dv = 2.0 * params_.chen_wind_nm_s2_per_m2 * v0;
  const double k1 = du_dv - dtau_w_dv;
  // ∂(integral torque)/∂(∫(v_d − v)): one tick at speed error −dv.
  flt::ChenLmi law{params_};
  law.step(input(v0, 1, 0.0));
  law.step(input(v0 + dv, 1, dt));
  const double k2 = law.integral_nm() / (-dv * dt);
  EXPECT_NEAR(k1, params_.chen_gain_speed_nm_s_per_m, 1e-6);
  EXPECT_NEAR(k2, params_.chen_gain_integral_nm_per_m, 1e-6);
  // x = (v − v_d, e_i): A + B_u k = [[B_u k1, B_u k2], [−1, 0]] → s² − B_u k1 s + B_u k2 = 0.
  const auto [p1, p2] = quadratic_roots(-kBu * k1, kBu * k2);
  EXPECT_NEAR(p1.imag(), 0.0, 1e-12);
  EXPECT_NEAR(p1.real(), -0.204, 1e-3);
  EXPECT_NEAR(p2.real(), -0.126, 1e-3);
}

// GIVEN each assist level WHEN held for 10 time constants THEN v_d reaches the level's target
TEST_F(ChenLmiTest, LevelMapsToTheTargetSpeedThroughTheLowPass) {
  for (std::uint8_t level = 1; level <= law::kMaxAssistLevel; ++level) {
    flt::ChenLmi law{params_};
    const double target = params_.chen_target_speed_mps[level];
    const double tau_s = 1.0 / params_.chen_command_rate_per_s;
    const auto ticks = static_cast<int>(10.0 * tau_s / 1e-3);
    for (int k = 0; k < ticks; ++k) law.step(input(0.0, level));
    // First-order low-pass from 0: 1 − e^-10 of the way (Euler at 1 ms: (1 − 1e-3)^10000).
    const double expected = target * (1.0 - std::pow(1.0 - 1e-3, ticks));
    EXPECT_NEAR(law.command_speed_mps(), expected, 1e-9) << int{level};
    EXPECT_NEAR(law.command_speed_mps(), target, target * 1e-4);
  }
}

// GIVEN the bike held well below v_d WHEN the output saturates at rated for a long time THEN the integral stops at the saturating value and the output leaves saturation at once when the speed comes back to v_d
TEST_F(ChenLmiTest, AntiWindupStopsTheIntegralAtTheSaturatingValue) {
  params_.chen_target_speed_mps[1] = 2.0;
  params_.chen_command_rate_per_s = 1000.0;  // v_d = target on the first tick (w = 1)
  flt::ChenLmi law{params_};
  law.step(input(2.0, 1));
  const double v_low = 0.5;
  for (int k = 0; k < 100000; ++k) {
    ASSERT_LE(law.step(input(v_low, 1)).motor_torque_nm, params_.rated_torque_nm);
  }
  const double pre =
      law.equilibrium_torque_nm(v_low) + params_.chen_gain_speed_nm_s_per_m * (v_low - 2.0);
  // Without anti-windup 100 s × k2 × 1.5 m/s = 22.8 N·m would have accumulated.
  EXPECT_NEAR(law.integral_nm(), params_.rated_torque_nm - pre, 1e-9);
  // Back at v_d: the output is eq (10) plus what saturated it, i.e. below rated at once.
  const double out = law.step(input(2.0, 1)).motor_torque_nm;
  EXPECT_LT(out, params_.rated_torque_nm - 2.0);
}

// GIVEN an engaged law WHEN the level is 0, the brake is pulled or walk is held THEN the output is zero and the integral is cleared; re-engaging starts v_d at the measured speed
TEST_F(ChenLmiTest, OffBrakeAndWalkGiveZeroAndClearTheState) {
  for (int mode = 0; mode < 3; ++mode) {
    flt::ChenLmi law{params_};
    for (int k = 0; k < 2000; ++k) law.step(input(0.5, 3));
    ASSERT_NE(law.integral_nm(), 0.0);
    FInput in = input(0.5, mode == 0 ? 0 : 3);
    in.brake = mode == 1;
    in.walk = mode == 2;
    EXPECT_EQ(law.step(in).motor_torque_nm, 0.0) << mode;
    EXPECT_EQ(law.integral_nm(), 0.0);
    law.step(input(1.7, 3));
    EXPECT_NEAR(
        law.command_speed_mps(),
        1.7 + 1e-3 * params_.chen_command_rate_per_s * (params_.chen_target_speed_mps[3] - 1.7),
        1e-12);
  }
}

// GIVEN NaN, ±inf and huge values in every field WHEN stepped in both cores THEN every output is finite and within [0, rated] and the state stays bounded
TEST_F(ChenLmiTest, GarbageInputsGiveBoundedOutputInBothCores) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double values[] = {nan, inf, -inf, 1e300, -1e300, 0.0, 3.0, -2.0};
  flt::ChenLmi law{params_};
  fixed::ChenLmi fixed_law{fixed::host::to_fixed(params_)};
  for (double v : values)
    for (double dt : values)
      for (double t : values) {
        FInput in = input(v, 4, dt);
        in.pedal_torque_nm = t;
        in.cadence_rad_s = t;
        in.crank_angle = dt;
        const double out = law.step(in).motor_torque_nm;
        ASSERT_TRUE(std::isfinite(out));
        ASSERT_GE(out, 0.0);
        ASSERT_LE(out, params_.rated_torque_nm);
        ASSERT_TRUE(std::isfinite(law.integral_nm()));
        ASSERT_LE(std::abs(law.integral_nm()), params_.rated_torque_nm);
        const double fout = fixed_law.step(fixed::host::to_fixed(in)).motor_torque_nm.to_double();
        ASSERT_GE(fout, 0.0);
        ASSERT_LE(fout, params_.rated_torque_nm);
      }
}

// GIVEN a hand-over from another law at 7 N·m WHEN the law is reset from that seed THEN its first output is the seed's command and it stays continuous once the blend has ended
TEST_F(ChenLmiTest, ResetIsBumpless) {
  const double v = 1.2;
  FSeed seed{};
  seed.last_command.motor_torque_nm = 7.0;
  seed.last_input = input(v, 1);
  flt::ChenLmi law{params_};
  law.reset(seed);
  double previous = seed.last_command.motor_torque_nm;
  // The blend lasts 1/5 s; follow 1 s. Per tick the law's own output moves by at most
  // k1·Δv_d + k2·|v − v_d|·dt: a few mN·m at 1 ms.
  for (int k = 0; k < 1000; ++k) {
    const double out = law.step(input(v, 1)).motor_torque_nm;
    ASSERT_NEAR(out, previous, 5e-3) << k;
    previous = out;
  }
  // And the law's own output started at the seed (the integral was seeded), not at eq (10).
  flt::ChenLmi fresh{params_};
  fresh.reset(seed);
  EXPECT_NEAR(fresh.deviation_torque_nm() + fresh.equilibrium_torque_nm(v), 7.0, 1e-12);
}

// GIVEN a ride with level changes, speed ramps, saturation and a brake WHEN the fixed law is fed the same inputs as the float law THEN every output agrees within the Q-format bound
TEST_F(ChenLmiTest, FixedMatchesFloatWithinTheQFormatBound) {
  // Same parameter values on both sides (the fixed ones, read back).
  const auto fixed_params = fixed::host::to_fixed(params_);
  const auto quantised = fixed::host::to_double(fixed_params);
  flt::ChenLmi law{quantised};
  fixed::ChenLmi fixed_law{fixed_params};
  std::vector<FInput> ride;
  for (int k = 0; k < 20000; ++k) {
    const double t = 1e-3 * k;
    FInput in = input(0.2 + 0.1 * t + 0.3 * std::sin(0.7 * t), k < 12000 ? 1 : 4);
    in.brake = k >= 15000 && k < 15300;
    ride.push_back(in);
  }
  // Bound (docs/chen-lmi.md): per tick the integral differs by <= 1.7e-8 N·m (0.5 LSB of
  // Q6_25 + k2 × (0.5 LSB of Q2_29 + |Δx1|·dt)), so after N ticks <= N × 1.7e-8; the
  // proportional path adds |k1| × 1.1e-5 m/s (the v_d low-pass's rounding bound) and the
  // hand-over/eq (10) paths 1.6e-5 N·m.
  const double tol = static_cast<double>(ride.size()) * 1.7e-8 + 2.2e-5 + 1.6e-5;
  double worst = 0.0;
  for (const auto& in : ride) {
    const double a = law.step(in).motor_torque_nm;
    const double b = fixed_law.step(fixed::host::to_fixed(in)).motor_torque_nm.to_double();
    worst = std::max(worst, std::abs(a - b));
  }
  EXPECT_LE(worst, tol);
  RecordProperty("worst_abs_nm", ::testing::PrintToString(worst));
}

}  // namespace
}  // namespace ebike
