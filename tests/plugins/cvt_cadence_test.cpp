// The built-in CVT strategy plugin cvt_cadence (plugins/builtin/cvt_cadence.cpp,
// ebike/plugin/builtin/cvt_cadence.hpp) through the plugin host: drivetrain and parameters,
// sample-for-sample identity with the core laws at level 3 (float bit for bit, fixed raw word
// for raw word), the assist level / brake rules, and bounded output for any Estimate.
#include "ebike/plugin/builtin/cvt_cadence.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <variant>
#include <vector>

#include "cvt_recorded_ride.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/plugincheck/check.hpp"
#include "ebike/pluginhost/abi_convert.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

namespace fc = fixed::cvt;
using Params = cvt::CadenceControlParams;

using plugintest::take;

// Estimates recorded from closed-loop rides of the CVT simulator driven by the float law with
// perfect (truth) estimates: a start from standstill and a backward push at 20 km/h, cut to
// `seconds` each, with a NaN rider torque every 397th tick (the law's fault path).
std::vector<cvt::Estimate> recorded_estimates(double seconds) {
  std::vector<cvt::Estimate> out;
  for (cvt::Scenario s :
       {cvt::scenarios::start_from_standstill(), cvt::scenarios::backpedal_at_speed()}) {
    s.duration_s = seconds;
    cvt::test_support::record_ride(s, Params{}, out, [](cvt::Estimate& e, std::size_t index) {
      if (index % 397 == 396) e.cyclist_torque_nm = std::numeric_limits<double>::quiet_NaN();
    });
  }
  return out;
}

// A steady ride at v m/s with the rider's torque constant at `torque_nm` and the crank at
// omega_opt (MG1 from Willis: drivetrain.hpp).
cvt::Estimate steady(double v_mps, double torque_nm) {
  const cvt::DrivetrainParams d{};
  const Params p{};
  cvt::Estimate e{};
  e.valid = true;
  e.mode = cvt::EstimatorMode::kConstantTorque;
  e.bike_speed_mps = v_mps;
  e.wheel_speed_rad_s = v_mps / d.wheel_radius_m;
  e.crank_speed_rad_s = p.omega_opt_rad_s;
  e.mg1_speed_rad_s = ((1.0 + d.rho) * e.wheel_speed_rad_s - d.k_ring_crank * e.crank_speed_rad_s) /
                      (d.rho * d.k_mg1_sun);
  e.cyclist_torque_nm = torque_nm;
  e.cyclist_offset_nm = torque_nm;
  return e;
}

CvtInputFloat input(const cvt::Estimate& e, std::uint8_t level = 3, bool brake = false) {
  return CvtInputFloat{e, 1e-3, level, brake};
}
CvtInputFixed input_q(const fc::Estimate& e, std::uint8_t level = 3, bool brake = false) {
  return CvtInputFixed{e, fc::Duration::from_raw(2147484), level, brake};
}

class CvtCadencePluginTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto r = host_.load("libebike_strategy_cvt_cadence.so");
    ASSERT_TRUE(std::holds_alternative<std::string>(r)) << std::get<HostError>(r).message;
  }
  std::unique_ptr<StrategyInstance> make(Numeric n,
                                         const std::map<std::string, double, std::less<>>& p = {}) {
    return take(host_.create("cvt_cadence", n, p));
  }
  // The plugin's float instance and the float core law with `params` over a stream, reset
  // (bumpless, from the Estimate) half-way: every sample bit for bit.
  void expect_float_identity(const std::map<std::string, double, std::less<>>& plugin_params,
                             const Params& law_params, const std::vector<cvt::Estimate>& stream) {
    auto plugin = make(Numeric::kFloat, plugin_params);
    ASSERT_NE(plugin, nullptr);
    cvt::CadenceController law(law_params);
    for (std::size_t i = 0; i < stream.size(); ++i) {
      if (i == stream.size() / 2) {
        law.reset(stream[i]);
        ASSERT_EQ(plugin->reset_cvt(CvtSeedFloat{{}, input(stream[i])}), StepStatus::kOk);
      }
      cvt::Command got{};
      ASSERT_EQ(plugin->step_cvt(input(stream[i]), got), StepStatus::kOk);
      const cvt::Command want = law.step(stream[i]);
      ASSERT_EQ(got.mg1_speed_target_rad_s, want.mg1_speed_target_rad_s) << i;
      ASSERT_EQ(got.mg2_torque_target_nm, want.mg2_torque_target_nm) << i;
    }
  }
  PluginHost host_{plugintest::kPluginDir};
};

TEST_F(CvtCadencePluginTest, LoadsAsCvtPluginWithTheLawsDefaults) {
  // GIVEN the plugin directory WHEN cvt_cadence is loaded THEN it is a CVT plugin with both numerics and the law's defaults
  const PluginInfo* info = host_.find("cvt_cadence");
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->drivetrain, Drivetrain::kCvt);
  EXPECT_TRUE(info->provides_float && info->provides_fixed);
  EXPECT_EQ(info->abi_minor, 1);
  const Params d{};
  const std::map<std::string, double> expected{{"omega_opt_rad_s", d.omega_opt_rad_s},
                                               {"v_switch_mps", d.v_switch_mps},
                                               {"v_fix_mps", d.v_fix_mps},
                                               {"torque_threshold_nm", d.torque_threshold_nm},
                                               {"torque_full_nm", d.torque_full_nm},
                                               {"build_up_time_s", d.build_up_time_s},
                                               {"stop_time_s", d.stop_time_s},
                                               {"standstill_speed_mps", d.standstill_speed_mps},
                                               {"hold_torque_max_nm", d.hold_torque_max_nm},
                                               {"mg2_max_torque_nm", d.mg2_max_torque_nm},
                                               {"accel_c1_mps2", d.accel_c1_mps2},
                                               {"accel_c2_per_s", d.accel_c2_per_s},
                                               {"support_max", d.support_max},
                                               {"diff_support_s", d.diff_support_s},
                                               {"torque_rate_tau_s", d.torque_rate_tau_s},
                                               {"regen_factor", d.regen_factor},
                                               {"regen_fade_speed_mps", d.regen_fade_speed_mps}};
  ASSERT_EQ(info->params.size(), expected.size());
  for (const ParamInfo& p : info->params) {
    const auto it = expected.find(p.name);
    ASSERT_NE(it, expected.end()) << p.name;
    EXPECT_EQ(p.default_value, it->second) << p.name;
    EXPECT_LT(p.min_value, p.max_value) << p.name;
  }
}

TEST_F(CvtCadencePluginTest, FloatInstanceIsTheFloatLawBitForBit) {
  // GIVEN recorded ride Estimates at assist level 3 WHEN the float instance and the float core law step them (reset half-way) THEN every MG1 / MG2 target is identical
  expect_float_identity({}, Params{}, recorded_estimates(3.0));
}

TEST_F(CvtCadencePluginTest, EveryParameterReachesItsLawField) {
  // GIVEN each parameter set to a non-default value WHEN the float instance rides the recording THEN it is the float law with that field set, bit for bit
  const std::vector<cvt::Estimate> stream = recorded_estimates(1.5);
  const std::vector<std::pair<const char*, double Params::*>> fields{
      {"omega_opt_rad_s", &Params::omega_opt_rad_s},
      {"v_switch_mps", &Params::v_switch_mps},
      {"v_fix_mps", &Params::v_fix_mps},
      {"torque_threshold_nm", &Params::torque_threshold_nm},
      {"torque_full_nm", &Params::torque_full_nm},
      {"build_up_time_s", &Params::build_up_time_s},
      {"stop_time_s", &Params::stop_time_s},
      {"standstill_speed_mps", &Params::standstill_speed_mps},
      {"hold_torque_max_nm", &Params::hold_torque_max_nm},
      {"mg2_max_torque_nm", &Params::mg2_max_torque_nm},
      {"accel_c1_mps2", &Params::accel_c1_mps2},
      {"accel_c2_per_s", &Params::accel_c2_per_s},
      {"support_max", &Params::support_max},
      {"diff_support_s", &Params::diff_support_s},
      {"torque_rate_tau_s", &Params::torque_rate_tau_s},
      {"regen_factor", &Params::regen_factor},
      {"regen_fade_speed_mps", &Params::regen_fade_speed_mps}};
  const PluginInfo* info = host_.find("cvt_cadence");
  ASSERT_NE(info, nullptr);
  for (const auto& [name, field] : fields) {
    const auto p = std::find_if(info->params.begin(), info->params.end(),
                                [&](const ParamInfo& q) { return q.name == name; });
    ASSERT_NE(p, info->params.end()) << name;
    // 70 % of the way from the default to the top of the range: inside it. A threshold
    // above the default T_full takes T_full 1 N·m above it (create() needs 0.1).
    const double value = p->default_value + 0.7 * (p->max_value - p->default_value);
    Params law{};
    law.*field = value;
    SCOPED_TRACE(name);
    if (law.torque_full_nm < law.torque_threshold_nm + 0.1) {
      law.torque_full_nm = law.torque_threshold_nm + 1.0;
      expect_float_identity({{name, value}, {"torque_full_nm", law.torque_full_nm}}, law, stream);
    } else {
      expect_float_identity({{name, value}}, law, stream);
    }
  }
}

TEST_F(CvtCadencePluginTest, FixedInstanceIsTheFixedLawRawWordForRawWord) {
  // GIVEN the recorded Estimates quantised by the host converter at level 3 WHEN the fixed instance and the fixed core law step them (reset half-way) THEN every raw word is identical
  const std::vector<cvt::Estimate> stream = recorded_estimates(3.0);
  auto plugin = make(Numeric::kFixed);
  ASSERT_NE(plugin, nullptr);
  fc::CadenceController law(fixed::host::to_fixed(Params{}));
  for (std::size_t i = 0; i < stream.size(); ++i) {
    const fc::Estimate e = fixed::host::to_fixed(stream[i]);
    if (i == stream.size() / 2) {
      law.reset(e);
      ASSERT_EQ(plugin->reset_cvt(CvtSeedFixed{{}, input_q(e)}), StepStatus::kOk);
    }
    fc::Command got{};
    ASSERT_EQ(plugin->step_cvt(input_q(e), got), StepStatus::kOk);
    const fc::Command want = law.step(e);
    ASSERT_EQ(got.mg1_speed_target_rad_s.raw(), want.mg1_speed_target_rad_s.raw()) << i;
    ASSERT_EQ(got.mg2_torque_target_nm.raw(), want.mg2_torque_target_nm.raw()) << i;
  }
}

TEST_F(CvtCadencePluginTest, AssistLevelScalesTheSupportAndOnlyTheCapClamps) {
  // GIVEN steady pedalling at 6 m/s with 10 and 25 N·m WHEN ridden at levels 0..6 THEN MG2 = clamp(k/3 x the unclamped law's MG2, ±40) (level 6 as 5), MG1 = the law's, and fixed within the format bound
  const plugincheck::CvtTolerance bound = plugincheck::cvt_tolerance(300);
  for (const double torque : {10.0, 25.0}) {
    const cvt::Estimate e = steady(6.0, torque);
    Params wide{};
    wide.mg2_max_torque_nm = 1000.0;  // the support without any clamp
    cvt::CadenceController unclamped(wide);
    cvt::Command u{};
    for (int i = 0; i < 300; ++i) u = unclamped.step(e);
    // f_s(6 m/s) = 0.90 (docs/cvt-control.md) and G = 3.32: u = 0.9 x 3.32 x T.
    EXPECT_NEAR(u.mg2_torque_target_nm, 0.90 * 3.318 * torque, 0.05 * 3.318 * torque);
    for (std::uint8_t level = 0; level <= 6; ++level) {
      SCOPED_TRACE(testing::Message() << "T " << torque << " level " << int{level});
      auto f = make(Numeric::kFloat);
      auto q = make(Numeric::kFixed);
      ASSERT_TRUE(f && q);
      cvt::Command got{};
      fc::Command got_q{};
      for (int i = 0; i < 300; ++i) {
        ASSERT_EQ(f->step_cvt(input(e, level), got), StepStatus::kOk);
        ASSERT_EQ(q->step_cvt(input_q(fixed::host::to_fixed(e), level), got_q), StepStatus::kOk);
      }
      const double k = std::min<double>(level, 5.0);
      const double want = std::clamp(u.mg2_torque_target_nm * (k / 3.0), -40.0, 40.0);
      EXPECT_NEAR(got.mg2_torque_target_nm, want, 1e-12);
      EXPECT_EQ(got.mg1_speed_target_rad_s, u.mg1_speed_target_rad_s);
      const cvt::Command b = fixed::host::to_double(got_q);
      EXPECT_NEAR(b.mg2_torque_target_nm, got.mg2_torque_target_nm, bound.mg2_nm);
      EXPECT_NEAR(b.mg1_speed_target_rad_s, got.mg1_speed_target_rad_s, bound.mg1_rad_s);
    }
  }
}

TEST_F(CvtCadencePluginTest, BrakeZeroesTheSupportButNotTheCadenceLaw) {
  // GIVEN steady pedalling with f_s > 0 WHEN the brake is held THEN MG2 is exactly 0 in both numerics and MG1 is still the law's target
  const cvt::Estimate e = steady(6.0, 10.0);
  cvt::CadenceController law{};
  fc::CadenceController law_q(fixed::host::to_fixed(Params{}));
  auto f = make(Numeric::kFloat);
  auto q = make(Numeric::kFixed);
  ASSERT_TRUE(f && q);
  for (int i = 0; i < 300; ++i) {
    cvt::Command got{};
    fc::Command got_q{};
    ASSERT_EQ(f->step_cvt(input(e, 5, true), got), StepStatus::kOk);
    ASSERT_EQ(q->step_cvt(input_q(fixed::host::to_fixed(e), 5, true), got_q), StepStatus::kOk);
    const cvt::Command want = law.step(e);
    const fc::Command want_q = law_q.step(fixed::host::to_fixed(e));
    ASSERT_GT(want.mg2_torque_target_nm, 0.0);
    ASSERT_EQ(got.mg2_torque_target_nm, 0.0);
    ASSERT_EQ(got_q.mg2_torque_target_nm.raw(), 0);
    ASSERT_EQ(got.mg1_speed_target_rad_s, want.mg1_speed_target_rad_s);
    ASSERT_EQ(got_q.mg1_speed_target_rad_s.raw(), want_q.mg1_speed_target_rad_s.raw());
  }
}

TEST_F(CvtCadencePluginTest, LevelZeroKeepsTheCadenceLawRunning) {
  // GIVEN the recorded ride at level 0 WHEN stepped THEN MG2 is 0 on every tick and MG1 follows the law (non-zero while riding)
  const std::vector<cvt::Estimate> stream = recorded_estimates(2.0);
  auto f = make(Numeric::kFloat);
  ASSERT_NE(f, nullptr);
  cvt::CadenceController law{};
  double largest_mg1 = 0.0;
  for (const cvt::Estimate& e : stream) {
    cvt::Command got{};
    ASSERT_EQ(f->step_cvt(input(e, 0), got), StepStatus::kOk);
    const cvt::Command want = law.step(e);
    ASSERT_EQ(got.mg2_torque_target_nm, 0.0);
    ASSERT_EQ(got.mg1_speed_target_rad_s, want.mg1_speed_target_rad_s);
    largest_mg1 = std::max(largest_mg1, std::fabs(got.mg1_speed_target_rad_s));
  }
  EXPECT_GT(largest_mg1, 10.0);
}

TEST_F(CvtCadencePluginTest, NonFiniteAndHugeEstimatesGiveBoundedOutput) {
  // GIVEN NaN, ±inf and ±1e300 in each field (and random raw words in fixed) WHEN stepped at level 5 THEN every output is finite, |MG1| <= 95 % of 4000 rpm, |MG2| <= 40 N·m, and the same values as the tick period are a fault
  const Params d{};
  const double mg1_max = d.mg1_speed_saturation * d.mg1_max_speed_rad_s + 1e-5;
  const double mg2_max = d.mg2_max_torque_nm + 1e-6;
  auto f = make(Numeric::kFloat);
  auto q = make(Numeric::kFixed);
  ASSERT_TRUE(f && q);
  const auto check = [&](const cvt::Command& a, const fc::Command& b_q) {
    const cvt::Command b = fixed::host::to_double(b_q);
    for (const cvt::Command& c : {a, b}) {
      ASSERT_TRUE(std::isfinite(c.mg1_speed_target_rad_s) && std::isfinite(c.mg2_torque_target_nm));
      ASSERT_LE(std::fabs(c.mg1_speed_target_rad_s), mg1_max);
      ASSERT_LE(std::fabs(c.mg2_torque_target_nm), mg2_max);
    }
  };
  double cvt::Estimate::*fields[] = {
      &cvt::Estimate::cyclist_torque_nm, &cvt::Estimate::cyclist_offset_nm,
      &cvt::Estimate::cyclist_max_nm,    &cvt::Estimate::cyclist_phase_rad,
      &cvt::Estimate::crank_angle_rad,   &cvt::Estimate::crank_speed_rad_s,
      &cvt::Estimate::wheel_speed_rad_s, &cvt::Estimate::bike_speed_mps,
      &cvt::Estimate::mg1_speed_rad_s,   &cvt::Estimate::gradient_rad};
  const double inf = std::numeric_limits<double>::infinity();
  for (double cvt::Estimate::*field : fields) {
    for (const double bad : {std::numeric_limits<double>::quiet_NaN(), inf, -inf, 1e300, -1e300}) {
      cvt::Estimate e = steady(6.0, 25.0);
      e.*field = bad;
      for (int i = 0; i < 20; ++i) {
        cvt::Command a{};
        fc::Command b{};
        // The same bad value as the tick period: refused (a fault), with a bounded command.
        CvtInputFloat bad_tick = input(e, 5);
        bad_tick.dt_s = bad;
        ASSERT_EQ(f->step_cvt(bad_tick, a), StepStatus::kFault);
        check(a, b);
        ASSERT_EQ(f->step_cvt(input(e, 5), a), StepStatus::kOk);
        ASSERT_EQ(q->step_cvt(input_q(fixed::host::to_fixed(e), 5), b), StepStatus::kOk);
        check(a, b);
        // Back to a sane estimate in between, so that held targets are the ones at speed.
        ASSERT_EQ(f->step_cvt(input(steady(6.0, 25.0), 5), a), StepStatus::kOk);
        ASSERT_EQ(q->step_cvt(input_q(fixed::host::to_fixed(steady(6.0, 25.0)), 5), b),
                  StepStatus::kOk);
        check(a, b);
      }
    }
  }
  // Random raw words in every fixed field, any level, the estimator's valid flag set.
  std::mt19937 rng(5);
  std::uniform_int_distribution<std::int32_t> word(std::numeric_limits<std::int32_t>::min(),
                                                   std::numeric_limits<std::int32_t>::max());
  for (int i = 0; i < 20000; ++i) {
    ebike_cvt_input_q c{};
    c.cyclist_torque_nm_q8_23 = word(rng);
    c.cyclist_offset_nm_q8_23 = word(rng);
    c.cyclist_max_nm_q8_23 = word(rng);
    c.cyclist_phase_rad_q3_28 = word(rng);
    c.crank_angle_bam32 = static_cast<std::uint32_t>(word(rng));
    c.crank_speed_rad_s_q8_23 = word(rng) >> (i % 24);
    c.wheel_speed_rad_s_q8_23 = word(rng) >> (i % 24);
    c.bike_speed_mps_q8_23 = word(rng) >> (i % 24);
    c.mg1_speed_rad_s_q12_19 = word(rng) >> (i % 24);
    c.gradient_rad_q2_29 = word(rng);
    c.estimator_mode = static_cast<std::uint8_t>(i % 4);
    c.estimate_valid = 1;
    c.assist_level = static_cast<std::uint8_t>(i % 256);
    c.dt_s_q0_31 = input_q(fc::Estimate{}).dt_s.raw();  // a tick the law runs at (1 ms)
    cvt::Command a{};
    fc::Command b{};
    const CvtInputFixed in = abi::from_c(c);
    ASSERT_EQ(q->step_cvt(in, b), StepStatus::kOk);
    ASSERT_EQ(f->step_cvt(input(fixed::host::to_double(in.estimate), c.assist_level), a),
              StepStatus::kOk);
    check(a, b);
  }
}

TEST_F(CvtCadencePluginTest, TorqueCallsOnTheCvtPluginFault) {
  // GIVEN cvt_cadence instances WHEN the torque step is called THEN kFault and a zero command
  auto f = make(Numeric::kFloat);
  auto q = make(Numeric::kFixed);
  ASSERT_TRUE(f && q);
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = 30.0;
  in.assist_level = 3;
  law::AssistCommand<flt::Numerics> out{12.0};
  EXPECT_EQ(f->step(in, out), StepStatus::kFault);
  EXPECT_EQ(out.motor_torque_nm, 0.0);
  law::AssistCommand<fixed::Numerics> out_q{fixed::Numerics::Torque::from_raw(12)};
  EXPECT_EQ(q->step(fixed::host::to_fixed(in), out_q), StepStatus::kFault);
  EXPECT_EQ(out_q.motor_torque_nm.raw(), 0);
}

TEST_F(CvtCadencePluginTest, TorqueRangeThatBreaksTheLawIsRefused) {
  // GIVEN torque_full_nm below torque_threshold_nm + 0.1 WHEN creating THEN refused with both values
  auto r = host_.create("cvt_cadence", Numeric::kFloat,
                        {{"torque_threshold_nm", 10.0}, {"torque_full_nm", 5.0}});
  ASSERT_TRUE(std::holds_alternative<HostError>(r));
  EXPECT_NE(std::get<HostError>(r).message.find(
                "torque_full_nm 5 must be at least torque_threshold_nm + 0.1 = 10.1"),
            std::string::npos)
      << std::get<HostError>(r).message;
}

}  // namespace
}  // namespace ebike::pluginhost
