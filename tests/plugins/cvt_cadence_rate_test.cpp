// The built-in CVT strategy cvt_cadence follows the tick period of its input
// (ebike/plugin/builtin/cvt_cadence.hpp and cvt_cadence_fixed.hpp, "Tick period"): its rate
// limits hold in per-second terms at 500 Hz as at 1 kHz, in both numerics; a dt it cannot run at
// is a fault; jitter below 1/1024 keeps the constants (and so the core law, bit for bit).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <variant>

#include "ebike/cvt/control.hpp"
#include "ebike/cvt/drivetrain.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/plugin/builtin/cvt_cadence.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

namespace fc = fixed::cvt;
using Params = cvt::CadenceControlParams;

// A ride at 3 m/s (C_v = 1: the crank request is omega_opt) with 10 N·m of rider torque
// (C_T = 1), the crank at rest: reset() seeds the crank target at 0, so the rate limiter ramps
// it up at (dw/dt)max for 4 s. MG1 from Willis (drivetrain.hpp) at crank 0: 125 rad/s, where
// the step-through guard stays off (induced 2.3 N·m against a 6 N·m limit).
cvt::Estimate crank_at_rest(double v_mps = 3.0, double torque_nm = 10.0) {
  const cvt::DrivetrainParams d{};
  cvt::Estimate e{};
  e.valid = true;
  e.mode = cvt::EstimatorMode::kConstantTorque;
  e.bike_speed_mps = v_mps;
  e.wheel_speed_rad_s = v_mps / d.wheel_radius_m;
  e.crank_speed_rad_s = 0.0;
  e.mg1_speed_rad_s = (1.0 + d.rho) * e.wheel_speed_rad_s / (d.rho * d.k_mg1_sun);
  e.cyclist_torque_nm = torque_nm;
  e.cyclist_offset_nm = torque_nm;
  return e;
}

// Seed 002 sec. 3.3.3: (dw/dt)max = omega_opt C_v(v_fix) / build_up_time, C_v(v) = v / v_switch.
double rise_rate_rad_s2() {
  const Params p{};
  return p.omega_opt_rad_s * (p.v_fix_mps / p.v_switch_mps) / p.build_up_time_s;
}

// MG1 = willis_wheel w_wheel - willis_crank w_crank (control.hpp): a crank-target change dw moves
// the MG1 target by -willis_crank dw.
double willis_crank() {
  const cvt::DrivetrainParams d{};
  return d.k_ring_crank / (d.rho * d.k_mg1_sun);
}

fc::Duration q_dt(double dt_s) { return fixed::from_double<fc::Duration>(dt_s); }

class CvtCadenceRateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto r = host_.load("libebike_strategy_cvt_cadence.so");
    ASSERT_TRUE(std::holds_alternative<std::string>(r)) << std::get<HostError>(r).message;
  }
  std::unique_ptr<StrategyInstance> make(Numeric n) {
    return plugintest::take(host_.create("cvt_cadence", n, {}));
  }

  // MG1 target after one tick and after `seconds` more at dt, the float instance engaged from
  // the ride.
  struct Ramp {
    double first = 0.0;
    double last = 0.0;
  };
  Ramp ramp_float(double dt_s, double seconds) {
    auto f = make(Numeric::kFloat);
    if (!f) return {};
    const cvt::Estimate e = crank_at_rest();
    EXPECT_EQ(f->reset_cvt(CvtSeedFloat{{}, CvtInputFloat{e, dt_s, 3, false}}), StepStatus::kOk);
    const auto ticks = static_cast<int>(std::lround(seconds / dt_s));
    Ramp r{};
    for (int i = 0; i <= ticks; ++i) {
      const double dt = dt_s;
      cvt::Command c{};
      EXPECT_EQ(f->step_cvt(CvtInputFloat{e, dt, 3, false}, c), StepStatus::kOk);
      EXPECT_TRUE(std::isfinite(c.mg1_speed_target_rad_s) && std::isfinite(c.mg2_torque_target_nm));
      if (i == 0) r.first = c.mg1_speed_target_rad_s;
      r.last = c.mg1_speed_target_rad_s;
    }
    return r;
  }
  Ramp ramp_fixed(fc::Duration dt, double seconds) {
    auto q = make(Numeric::kFixed);
    if (!q) return {};
    const fc::Estimate e = fixed::host::to_fixed(crank_at_rest());
    EXPECT_EQ(q->reset_cvt(CvtSeedFixed{{}, CvtInputFixed{e, dt, 3, false}}), StepStatus::kOk);
    const auto ticks = static_cast<int>(std::lround(seconds / dt.to_double()));
    Ramp r{};
    for (int i = 0; i <= ticks; ++i) {
      const fc::Duration d = dt;
      fc::Command c{};
      EXPECT_EQ(q->step_cvt(CvtInputFixed{e, d, 3, false}, c), StepStatus::kOk);
      if (i == 0) r.first = c.mg1_speed_target_rad_s.to_double();
      r.last = c.mg1_speed_target_rad_s.to_double();
    }
    return r;
  }

  PluginHost host_{plugintest::kPluginDir};
};

// Fixed-point bound on the MG1 change over 1 s (500 ticks at 2 ms), derived from the formats
// (cvt_cadence_fixed.hpp): each per-tick step rate x dt carries the rate's rounding in Q12_19
// (2^-20 rad/s^2 x 2 ms = 1.9e-9), dt's in Q0_31 (2^-32 s x 1.83 rad/s^2 = 4.3e-10) and the
// product's in Q6_25 (2^-26 = 1.5e-8 rad/s): <= 1.8e-8 rad/s a tick, 8.6e-6 rad/s of crank
// target over 500 ticks, x willis_crank 4.4 = 3.8e-5 rad/s of MG1; the two MG1 words compared
// each carry <= 1 LSB of Q12_19 (1.9e-6) from the Willis products. 1e-4 rad/s covers it; the
// ramp itself is 8.1 rad/s, and a law still stepping 1 ms per tick would be 4 rad/s off.
constexpr double kFixedRampBoundRadS = 1e-4;

TEST_F(CvtCadenceRateTest, CrankRampHoldsItsPerSecondRateAt500Hz) {
  // GIVEN the crank at rest under a rider asking for omega_opt WHEN stepped at 500 Hz for 1 s THEN the MG1 target moves by -willis_crank x (dw/dt)max x 1 s in both numerics, as at 1 kHz
  const double want = -willis_crank() * rise_rate_rad_s2() * 1.0;
  ASSERT_LT(want, -8.0);  // 4.40 x 1.83 rad/s: far from any bound
  for (const double dt_s : {2e-3, 1e-3}) {
    SCOPED_TRACE(testing::Message() << "dt " << dt_s);
    const Ramp f = ramp_float(dt_s, 1.0);
    EXPECT_NEAR(f.last - f.first, want, 1e-9);
    const Ramp q = ramp_fixed(q_dt(dt_s), 1.0);
    EXPECT_NEAR(q.last - q.first, want, kFixedRampBoundRadS);
  }
}

TEST_F(CvtCadenceRateTest, BadTickPeriodIsAFault) {
  // GIVEN instances engaged at 2 ms WHEN a tick, or a reset, carries a NaN, infinite, zero, negative, 1 s or 10 us dt THEN the callback reports a fault (the host's containment takes over) instead of running the law at a rate it was not derived for, and the next good tick steps normally
  const cvt::Estimate e = crank_at_rest();
  for (const double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(), 0.0,
        -2e-3, 1.0, 1e-5, 1e-300}) {
    SCOPED_TRACE(testing::Message() << "bad dt " << bad);
    auto f = make(Numeric::kFloat);
    ASSERT_TRUE(f);
    ASSERT_EQ(f->reset_cvt(CvtSeedFloat{{}, CvtInputFloat{e, 2e-3, 3, false}}), StepStatus::kOk);
    cvt::Command c{};
    EXPECT_EQ(f->step_cvt(CvtInputFloat{e, bad, 3, false}, c), StepStatus::kFault);
    EXPECT_EQ(f->step_cvt(CvtInputFloat{e, 2e-3, 3, false}, c), StepStatus::kOk);
    EXPECT_TRUE(std::isfinite(c.mg1_speed_target_rad_s) && std::isfinite(c.mg2_torque_target_nm));
    EXPECT_EQ(f->reset_cvt(CvtSeedFloat{{}, CvtInputFloat{e, bad, 3, false}}), StepStatus::kFault);
  }
  const fc::Estimate eq = fixed::host::to_fixed(e);
  for (const std::int32_t bad : {0, -1, -2147483647, 2147483647, 1, 42949673 /* 20 ms */}) {
    SCOPED_TRACE(testing::Message() << "bad dt word " << bad);
    auto q = make(Numeric::kFixed);
    ASSERT_TRUE(q);
    const fc::Duration d = fc::Duration::from_raw(bad);
    ASSERT_EQ(q->reset_cvt(CvtSeedFixed{{}, CvtInputFixed{eq, q_dt(2e-3), 3, false}}),
              StepStatus::kOk);
    fc::Command c{};
    EXPECT_EQ(q->step_cvt(CvtInputFixed{eq, d, 3, false}, c), StepStatus::kFault);
    EXPECT_EQ(q->step_cvt(CvtInputFixed{eq, q_dt(2e-3), 3, false}, c), StepStatus::kOk);
    EXPECT_EQ(q->reset_cvt(CvtSeedFixed{{}, CvtInputFixed{eq, d, 3, false}}), StepStatus::kFault);
  }
}

TEST_F(CvtCadenceRateTest, TickPeriodAboveTheTorqueFilterTauIsRefused) {
  // GIVEN torque_rate_tau_s = 5 ms WHEN reset or stepped with dt = 8 ms (a filter gain dt/tau of 1.6) THEN both numerics report a fault, and at 4 ms (gain 0.8) they run
  auto r = host_.create("cvt_cadence", Numeric::kFloat, {{"torque_rate_tau_s", 0.005}});
  auto rq = host_.create("cvt_cadence", Numeric::kFixed, {{"torque_rate_tau_s", 0.005}});
  ASSERT_TRUE(std::holds_alternative<std::unique_ptr<StrategyInstance>>(r));
  ASSERT_TRUE(std::holds_alternative<std::unique_ptr<StrategyInstance>>(rq));
  auto& f = std::get<std::unique_ptr<StrategyInstance>>(r);
  auto& q = std::get<std::unique_ptr<StrategyInstance>>(rq);
  const cvt::Estimate e = crank_at_rest();
  const fc::Estimate eq = fixed::host::to_fixed(e);
  EXPECT_EQ(f->reset_cvt(CvtSeedFloat{{}, CvtInputFloat{e, 8e-3, 3, false}}), StepStatus::kFault);
  EXPECT_EQ(q->reset_cvt(CvtSeedFixed{{}, CvtInputFixed{eq, q_dt(8e-3), 3, false}}),
            StepStatus::kFault);
  cvt::Command c{};
  fc::Command cq{};
  EXPECT_EQ(f->step_cvt(CvtInputFloat{e, 8e-3, 3, false}, c), StepStatus::kFault);
  EXPECT_EQ(q->step_cvt(CvtInputFixed{eq, q_dt(8e-3), 3, false}, cq), StepStatus::kFault);
  EXPECT_EQ(f->reset_cvt(CvtSeedFloat{{}, CvtInputFloat{e, 4e-3, 3, false}}), StepStatus::kOk);
  EXPECT_EQ(q->reset_cvt(CvtSeedFixed{{}, CvtInputFixed{eq, q_dt(4e-3), 3, false}}),
            StepStatus::kOk);
  EXPECT_EQ(f->step_cvt(CvtInputFloat{e, 4e-3, 3, false}, c), StepStatus::kOk);
  EXPECT_EQ(q->step_cvt(CvtInputFixed{eq, q_dt(4e-3), 3, false}, cq), StepStatus::kOk);
}

TEST_F(CvtCadenceRateTest, JitterBelowTheToleranceKeepsTheCoreLawBitForBit) {
  // GIVEN a 1 kHz ride whose dt jitters by +-0.05 % (below 1/1024) WHEN stepped THEN every output equals the core law derived for 1 ms, float bit for bit and fixed raw word for raw word
  const cvt::Estimate e = crank_at_rest();
  const fc::Estimate eq = fixed::host::to_fixed(e);
  auto f = make(Numeric::kFloat);
  auto q = make(Numeric::kFixed);
  ASSERT_TRUE(f && q);
  cvt::CadenceController law{};
  fc::CadenceController law_q(fixed::host::to_fixed(Params{}));
  law.reset(e);
  law_q.reset(eq);
  ASSERT_EQ(f->reset_cvt(CvtSeedFloat{{}, CvtInputFloat{e, 1e-3, 3, false}}), StepStatus::kOk);
  ASSERT_EQ(q->reset_cvt(CvtSeedFixed{{}, CvtInputFixed{eq, q_dt(1e-3), 3, false}}),
            StepStatus::kOk);
  for (int i = 0; i < 500; ++i) {
    const double jitter = i % 2 == 0 ? 1.0005 : 0.9995;
    cvt::Command got{};
    fc::Command got_q{};
    ASSERT_EQ(f->step_cvt(CvtInputFloat{e, 1e-3 * jitter, 3, false}, got), StepStatus::kOk);
    ASSERT_EQ(q->step_cvt(CvtInputFixed{eq, q_dt(1e-3 * jitter), 3, false}, got_q),
              StepStatus::kOk);
    const cvt::Command want = law.step(e);
    const fc::Command want_q = law_q.step(eq);
    ASSERT_EQ(got.mg1_speed_target_rad_s, want.mg1_speed_target_rad_s) << i;
    ASSERT_EQ(got.mg2_torque_target_nm, want.mg2_torque_target_nm) << i;
    ASSERT_EQ(got_q.mg1_speed_target_rad_s.raw(), want_q.mg1_speed_target_rad_s.raw()) << i;
    ASSERT_EQ(got_q.mg2_torque_target_nm.raw(), want_q.mg2_torque_target_nm.raw()) << i;
  }
}

}  // namespace
}  // namespace ebike::pluginhost
