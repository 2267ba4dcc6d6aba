// Safe-mode re-entry of the CVT limiter's MG1 torque cap (ebike/cvt/limiter.hpp and its fixed
// twin ebike/fixed/cvt/limiter.hpp): the cap falls at once, rises at most mg1_max_torque_nm per
// safe_stop_time_s when safe mode ends (a bumpless exit), and a stop window that opens while the
// cap is still rising gets its stopping torque on its first tick (docs/cvt-control.md "The MG1
// torque cap", rule "Re-entry"), and a rise inside the window (the estimate turning valid
// mid-window) is slewed like any other. Expected values from the rule and the parameters:
//   stop window: target = min(T_max, max(T_stop, P_safe / |w_fw|)), w_fw = (1 + rho) / (rho K_ms) w_wheel
//                cap = min(target, max(previous + T_max dt / T_safe, T_stop))
//   after it:    cap = min(T_max, P_safe / |w_fw|, previous + T_max dt / T_safe)
//   normal:      cap = min(T_max, previous + T_max dt / T_safe)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ebike/cvt/limiter.hpp"
#include "ebike/fixed/cvt/limiter.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"

namespace ebike::cvt {
namespace {

class CvtLimiterReentryTest : public ::testing::Test {
 protected:
  CvtLimiterParams p{};
  const DrivetrainParams& d = p.drivetrain;

  CvtLimiterInput in(double v_mps, bool safe, bool valid = true) const {
    CvtLimiterInput i{};
    i.estimate.valid = valid;
    i.estimate.mode = EstimatorMode::kSine;
    i.estimate.bike_speed_mps = v_mps;
    i.estimate.wheel_speed_rad_s = v_mps / d.wheel_radius_m;
    i.command = Command{0.0, 0.0};
    i.assist_level = 3;
    i.force_safe = safe;
    return i;
  }
  // Willis with the crank still (seed 002 sec. 2.1.2): rho K_ms w_mg1 = (1 + rho) w_wheel.
  double w_fw(double v_mps) const {
    return (1.0 + d.rho) * (v_mps / d.wheel_radius_m) / (d.rho * d.k_mg1_sun);
  }
  double power_cap(double v_mps) const {
    const double w = std::fabs(w_fw(v_mps));
    return w > 0.0 ? std::min(p.mg1_max_torque_nm, p.safe_drive_power_w / w) : p.mg1_max_torque_nm;
  }
  double window_cap(double v_mps) const {
    return std::min(p.mg1_max_torque_nm, std::max(p.mg1_safe_stop_torque_nm, power_cap(v_mps)));
  }
  double rise_step() const { return p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s; }
  int stop_ticks() const { return static_cast<int>(std::llround(p.safe_stop_time_s / p.dt_s)); }
};

// The scripted sequence of both cores: a full safe mode (window + 5 ticks, the cap down to
// P_safe / |w_fw|), then `normal_ticks` out of safe mode (the cap rising), then safe mode again.
constexpr int kNormalTicks = 5;

// GIVEN safe mode at 20 km/h long enough for the cap to fall to 25 W / |w_fw| (0.108 N·m) WHEN it
// leaves safe mode for 5 ticks (the cap rising by T_max dt / T_safe per tick) and re-enters THEN
// the first tick of the new window carries min(12, max(T_stop, P_safe / |w_fw|)) = 3 N·m, not
// the slewed 0.108 + 6 x 0.06 = 0.468 N·m of the old rule, and keeps it for the whole window
TEST_F(CvtLimiterReentryTest, ReentryWhileTheCapRisesGetsTheStopTorqueAtOnce) {
  const double v = 20.0 / 3.6;
  CvtLimiter l(p);
  for (int k = 0; k < stop_ticks() + 5; ++k) l.step(in(v, true));
  ASSERT_NEAR(l.output().mg1_torque_limit_nm, power_cap(v), 1e-12);
  for (int k = 1; k <= kNormalTicks; ++k) {
    const double c = l.step(in(v, false)).mg1_torque_limit_nm;
    ASSERT_NEAR(c, power_cap(v) + k * rise_step(), 1e-12) << "the exit still ramps, tick " << k;
    ASSERT_LT(c, p.mg1_safe_stop_torque_nm) << "still below the stop torque: a re-entry case";
  }
  const Command first = l.step(in(v, true));
  EXPECT_EQ(first.mg1_torque_limit_nm, window_cap(v));
  EXPECT_EQ(window_cap(v), p.mg1_safe_stop_torque_nm) << "at 20 km/h the stop torque binds";
  EXPECT_TRUE(l.status().stop_window);
  for (int k = 1; k < stop_ticks(); ++k) {
    const Command c = l.step(in(v, true));
    ASSERT_EQ(c.mg1_torque_limit_nm, window_cap(v)) << "window tick " << k;
    ASSERT_TRUE(l.status().stop_window) << k;
  }
  const Command after = l.step(in(v, true));
  EXPECT_NEAR(after.mg1_torque_limit_nm, power_cap(v), 1e-12) << "the window ends on time";
  EXPECT_FALSE(l.status().stop_window);
}

// GIVEN the same leave / re-enter sequence at 9 speeds from standstill to 34 km/h, both ways,
// and after 1..40 ticks out of safe mode WHEN safe mode re-enters THEN its first tick's cap is
// min(12, max(T_stop, P_safe / |w_fw|)) every time (the full 12 N·m at standstill, where MG1
// does no work), never the slewed value
TEST_F(CvtLimiterReentryTest, FirstWindowTickIsTheWindowCapAtEverySpeed) {
  for (const double kmh : {0.0, 0.5, 2.0, 5.0, 12.0, 20.0, 25.0, 34.0, -8.0}) {
    const double v = kmh / 3.6;
    for (const int out_ticks : {1, 3, 10, 40}) {
      CvtLimiter l(p);
      for (int k = 0; k < stop_ticks() + 5; ++k) l.step(in(v, true));
      for (int k = 0; k < out_ticks; ++k) l.step(in(v, false));
      const double c = l.step(in(v, true)).mg1_torque_limit_nm;
      // 1e-12: the limiter writes P_safe / |w_fw| as (P_safe / 14.6) / |w_wheel|.
      EXPECT_NEAR(c, window_cap(v), 1e-12) << kmh << " km/h, " << out_ticks << " ticks out";
    }
  }
}

// GIVEN the fixed twin on the same sequences, its parameters converted by the host (the float
// limiter's exact doubles against their Q words) WHEN safe mode re-enters THEN the first window
// tick carries the stop torque's word exactly (3 N·m is exact in Q8_23) at 20 km/h, and at every
// speed the two cores agree within the cap target's conversion error, (T_max / P') |dP'| + 2^-24
// with |dP'| <= 2^-16 (the Q16_15 word of P' = P_safe rho K_ms / (1 + rho)): <= 1.1e-4 N·m
// (docs/cvt-control.md "Fixed point"); the slew does not bind on this first window tick (the
// cap rose from P_safe / |w_fw| and lies above the target, or below T_stop, which the window
// lifts it to at once), so no step error adds up
TEST_F(CvtLimiterReentryTest, FixedTwinReentersLikeFloat) {
  const fixed::cvt::CvtLimiterParams q = fixed::host::to_fixed(p);
  const double p_prime = p.safe_drive_power_w / freewheel_mg1_per_wheel(d);
  const double tol = p.mg1_max_torque_nm / p_prime * 0x1p-16 + 0x1p-24;
  for (const double kmh : {0.0, 0.5, 2.0, 5.0, 12.0, 20.0, 25.0, 34.0, -8.0}) {
    const double v = kmh / 3.6;
    CvtLimiter f(p);
    fixed::cvt::CvtLimiter x(q);
    for (int k = 0; k < stop_ticks() + 5; ++k) {
      f.step(in(v, true));
      x.step(fixed::host::to_fixed(in(v, true)));
    }
    for (int k = 0; k < kNormalTicks; ++k) {
      f.step(in(v, false));
      x.step(fixed::host::to_fixed(in(v, false)));
    }
    const double a = f.step(in(v, true)).mg1_torque_limit_nm;
    const fixed::cvt::Torque b = x.step(fixed::host::to_fixed(in(v, true))).mg1_torque_limit_nm;
    EXPECT_TRUE(x.status().stop_window) << kmh;
    EXPECT_NEAR(b.to_double(), a, tol) << kmh << " km/h";
    EXPECT_NEAR(b.to_double(), window_cap(v), tol) << kmh << " km/h";
    if (kmh == 20.0) {
      EXPECT_EQ(b, q.mg1_safe_stop_torque_nm);
    }
  }
}

// GIVEN safe mode entered at standstill with the estimate invalid (the window cap is T_stop = 3
// N·m: no drive power can be bounded, only the stop torque is let through) WHEN the estimate
// turns valid on the window's 21st tick (target min(12, max(3, P_safe / 0)) = 12 N·m: MG1 does no
// work at standstill) THEN the cap does not jump to 12 in one tick (the old rule's kick) but
// rises from T_stop by exactly T_max dt / T_safe per tick, 3 + k x 0.06 N·m, until 12
TEST_F(CvtLimiterReentryTest, ARiseInsideTheWindowIsSlewed) {
  CvtLimiter l(p);
  constexpr int kValidFrom = 20;
  for (int k = 0; k < kValidFrom; ++k) {
    const double c = l.step(in(0.0, true, false)).mg1_torque_limit_nm;
    ASSERT_EQ(c, p.mg1_safe_stop_torque_nm) << "window tick " << k << ", estimate invalid";
    ASSERT_TRUE(l.status().stop_window);
  }
  ASSERT_EQ(window_cap(0.0), p.mg1_max_torque_nm);
  const int rise_ticks = static_cast<int>(
      std::llround((p.mg1_max_torque_nm - p.mg1_safe_stop_torque_nm) / rise_step()));
  ASSERT_LT(kValidFrom + rise_ticks, stop_ticks()) << "the whole rise inside the window";
  for (int k = 1; k <= rise_ticks + 5; ++k) {
    const double c = l.step(in(0.0, true)).mg1_torque_limit_nm;
    ASSERT_TRUE(l.status().stop_window) << k;
    // 1e-12: the float sum of k steps of 0.06 (a few ulp each).
    ASSERT_NEAR(c, std::min(p.mg1_max_torque_nm, p.mg1_safe_stop_torque_nm + k * rise_step()),
                1e-12)
        << "valid for " << k << " ticks";
  }
}

// GIVEN the fixed twin on the same mid-window sequence WHEN the estimate turns valid THEN its
// cap rises by its step word per tick like float's, within the step word's rounding summed
// over the ticks, k x 2^-24 N·m (the Q8_23 word of 0.06 N·m is within half an LSB; 3 and 12 are
// exact words), never more than one step above the previous tick
TEST_F(CvtLimiterReentryTest, FixedTwinSlewsARiseInsideTheWindowLikeFloat) {
  const fixed::cvt::CvtLimiterParams q = fixed::host::to_fixed(p);
  CvtLimiter f(p);
  fixed::cvt::CvtLimiter x(q);
  for (int k = 0; k < 20; ++k) {
    f.step(in(0.0, true, false));
    const fixed::cvt::Torque b =
        x.step(fixed::host::to_fixed(in(0.0, true, false))).mg1_torque_limit_nm;
    ASSERT_EQ(b, q.mg1_safe_stop_torque_nm) << k;
  }
  fixed::cvt::Torque prev = q.mg1_safe_stop_torque_nm;
  for (int k = 1; k <= 155; ++k) {
    const double a = f.step(in(0.0, true)).mg1_torque_limit_nm;
    const fixed::cvt::Torque b = x.step(fixed::host::to_fixed(in(0.0, true))).mg1_torque_limit_nm;
    ASSERT_TRUE(x.status().stop_window) << k;
    ASSERT_NEAR(b.to_double(), a, k * 0x1p-24) << k;
    ASSERT_LE(b.raw() - prev.raw(), q.mg1_cap_step_nm.raw()) << k;
    prev = b;
  }
}

}  // namespace
}  // namespace ebike::cvt
