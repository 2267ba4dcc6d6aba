// Chen et al.'s two time-response simulations (sec. 4.2, Figs. 6 and 7) with the law of
// ebike/float/laws/chen.hpp and its fixed twin in the loop of the EL-168 bike model
// (ebike/sim/bike.hpp "chen_el168") and the postulated rider of eq (30).
//
// Set-up (docs/chen-lmi.md): W = 80 kgf; tyre load as printed by the seed (τ_r,0 = 1.0080 kgf·m,
// the preset's tyre pressure doubled, see docs/models.md); v_d a low-passed 5 km/h step at
// 10 s (level 0 → level 1); rider τ_m = τ_m,max cos(vπ/(2 v_d)) + Δτ_m with τ_m,max = 12 τ_b,max
// and Δτ_m a 1 Hz sine of the design bound 0.6998 kgf·m (the "magnitude and band limited
// uncertainty"), never below zero (a freewheel). Scenario 2: the gradient grows linearly from
// 0 at 20 s to the design's α_max = 10° at 40 s and stays. 60 s at 1 kHz.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/laws/chen.hpp"
#include "ebike/float/laws/chen.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/sim/bike.hpp"
#include "ebike/sim/motor.hpp"

namespace ebike {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kKgf = 9.8;                              // Chen's g
constexpr double kDeviationBoundNm = 0.6998 * kKgf;       // z_2,max = τ_b,rate (Chen sec. 4.1)
constexpr double kRiderMaxNm = 12.0 * kDeviationBoundNm;  // Chen eq (30): 12 τ_b,max
constexpr double kRiderDeviationNm = 0.6998 * kKgf;       // Δτ_m of Chen sec. 2.4
constexpr double kTargetMps = 5.0 / 3.6;
constexpr double kDtS = 1e-3;
constexpr double kAlphaMaxRad = 10.0 * kPi / 180.0;

struct Result {
  double max_abs_deviation_nm = 0.0;
  double max_tracking_error_mps = 0.0;  // |v − v_d| after the start transient (t ≥ 15 s)
  double max_motor_nm = 0.0;
  double final_speed_mps = 0.0;
  double final_command_mps = 0.0;
  double min_rider_nm_after_start = 1e9;
};

double slope_at(double t, bool gradient) {
  if (!gradient || t < 20.0) return 0.0;
  return kAlphaMaxRad * std::min(1.0, (t - 20.0) / 20.0);
}

// Chen eq (30), clamped at zero (the freewheel): the rider pushes towards v_d and stops at it.
double rider_torque_nm(double v, double v_d, double t) {
  if (v_d <= 0.0) return 0.0;
  const double ratio = std::min(std::max(v, 0.0) / v_d, 2.0);
  const double postulated = kRiderMaxNm * std::cos(ratio * kPi / 2.0);
  return std::max(0.0, postulated + kRiderDeviationNm * std::sin(2.0 * kPi * 1.0 * t));
}

template <class Law, class Convert, class Deviation>
Result ride(Law& law, const flt::AssistParams& params, bool gradient, Convert convert,
            Deviation deviation) {
  sim::BikeParams bike_params = sim::chen_el168();
  bike_params.tire_pressure_pa *= 2.0;  // the seed's printed τ_r (docs/models.md)
  bike_params.motor.max_torque_nm = params.rated_torque_nm;
  sim::Bike bike{bike_params};
  sim::Motor motor{bike_params.motor, kDtS};
  const double r = bike_params.wheel_radius_m;
  Result res;
  double v_d = 0.0;  // the scenario's command: the same low-passed step the law makes
  const auto ticks = static_cast<int>(60.0 / kDtS);
  for (int k = 0; k < ticks; ++k) {
    const double t = kDtS * k;
    const std::uint8_t level = t >= 10.0 ? 1 : 0;
    if (level == 1) v_d += kDtS * params.chen_command_rate_per_s * (kTargetMps - v_d);
    law::AssistInput<flt::Numerics> in{};
    in.wheel_speed_mps = bike.speed_mps();
    in.dt_s = kDtS;
    in.assist_level = level;
    const double rider_nm = rider_torque_nm(bike.speed_mps(), v_d, t);
    in.pedal_torque_nm = rider_nm;
    in.cadence_rad_s = 5.0;
    const double command_nm = convert(law.step(convert.input(in)));
    motor.step(command_nm, bike.wheel_speed_rad_s());
    sim::BikeInputs bi{};
    bi.rider_force_n = rider_nm / r;
    bi.motor_force_n = motor.torque_nm() / r;
    bi.slope_rad = slope_at(t, gradient);
    bike.step(bi, kDtS);
    res.max_abs_deviation_nm = std::max(res.max_abs_deviation_nm, std::abs(deviation(law)));
    res.max_motor_nm = std::max(res.max_motor_nm, command_nm);
    if (t >= 15.0) {
      res.max_tracking_error_mps =
          std::max(res.max_tracking_error_mps, std::abs(bike.speed_mps() - v_d));
    }
  }
  res.final_speed_mps = bike.speed_mps();
  res.final_command_mps = v_d;
  return res;
}

struct FloatIo {
  law::AssistInput<flt::Numerics> input(const law::AssistInput<flt::Numerics>& in) const {
    return in;
  }
  double operator()(law::AssistCommand<flt::Numerics> c) const { return c.motor_torque_nm; }
};
struct FixedIo {
  law::AssistInput<fixed::Numerics> input(const law::AssistInput<flt::Numerics>& in) const {
    return fixed::host::to_fixed(in);
  }
  double operator()(law::AssistCommand<fixed::Numerics> c) const {
    return c.motor_torque_nm.to_double();
  }
};

class ChenScenarioTest : public ::testing::TestWithParam<bool> {
 protected:
  ChenScenarioTest() {
    // The seed bounds the deviation torque only (z_2 = τ_b,c); the motor gets the room for
    // eq (10) at v_d plus that bound.
    params_.rated_torque_nm = params_.chen_rolling_torque_nm +
                              params_.chen_wind_nm_s2_per_m2 * kTargetMps * kTargetMps +
                              kDeviationBoundNm;
  }
  // The fastest the rider can be held below v_d by a load τ (quasi-static eq (30), no motor
  // help): v = v_d (2/π) acos(τ / τ_m,max).
  static double speed_under_load(double load_nm) {
    return kTargetMps * (2.0 / kPi) * std::acos(std::min(1.0, load_nm / kRiderMaxNm));
  }
  flt::AssistParams params_ = flt::default_assist_params();
};

void check(const Result& res, bool gradient, double allowed_error_mps) {
  // Chen sec. 4.1: |τ_b,c| <= τ_b,rate = 0.6998 kgf·m.
  EXPECT_LE(res.max_abs_deviation_nm, kDeviationBoundNm);
  EXPECT_LE(res.max_tracking_error_mps, allowed_error_mps) << (gradient ? "gradient" : "flat");
  EXPECT_NEAR(res.final_command_mps, kTargetMps, 1e-6);
}

// GIVEN the EL-168, the eq (30) rider and a 5 km/h step at 10 s, on the flat (Fig. 6) and on a gradient growing from 0 to 10° between 20 and 40 s (Fig. 7), WHEN the float law rides 60 s THEN |τ_b,c| stays within 0.6998 kgf·m and the speed tracks v_d within what the rider's stiffness allows under the loads
TEST_P(ChenScenarioTest, FloatLawMeetsTheRegulatedOutputBound) {
  const bool gradient = GetParam();
  flt::ChenLmi law{params_};
  const Result res = ride(law, params_, gradient, FloatIo{},
                          [](const flt::ChenLmi& l) { return l.deviation_torque_nm(); });
  // Tracking: Δτ_m alone (flat), or the full slope torque m g r sin α_max plus Δτ_m.
  const double m_g_r = sim::chen_el168().total_mass_kg() * kKgf * 0.1524;
  const double load = (gradient ? m_g_r * std::sin(kAlphaMaxRad) : 0.0) + kRiderDeviationNm;
  check(res, gradient, kTargetMps - speed_under_load(load));
  RecordProperty("max_abs_deviation_nm", ::testing::PrintToString(res.max_abs_deviation_nm));
  RecordProperty("max_tracking_error_mps", ::testing::PrintToString(res.max_tracking_error_mps));
  RecordProperty("max_motor_nm", ::testing::PrintToString(res.max_motor_nm));
}

// GIVEN the same rides WHEN the fixed law (inputs converted to Q formats) is in the loop THEN the same bound and tracking hold
TEST_P(ChenScenarioTest, FixedLawMeetsTheRegulatedOutputBound) {
  const bool gradient = GetParam();
  fixed::ChenLmi law{fixed::host::to_fixed(params_)};
  const Result res = ride(law, params_, gradient, FixedIo{}, [](const fixed::ChenLmi& l) {
    return l.deviation_torque_nm().to_double();
  });
  const double m_g_r = sim::chen_el168().total_mass_kg() * kKgf * 0.1524;
  const double load = (gradient ? m_g_r * std::sin(kAlphaMaxRad) : 0.0) + kRiderDeviationNm;
  check(res, gradient, kTargetMps - speed_under_load(load));
}

INSTANTIATE_TEST_SUITE_P(FlatAndGradient, ChenScenarioTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) {
                           return p.param ? std::string("Gradient") : std::string("Flat");
                         });

}  // namespace
}  // namespace ebike
