// Safe-mode re-entry of the CVT limiter's MG1 torque cap (ebike/cvt/limiter.hpp and its fixed
// twin ebike/fixed/cvt/limiter.hpp): the base cap b falls at once and rises at most
// mg1_max_torque_nm per safe_stop_time_s; on each entry into safe mode the stop brake is sized
// from the run out of safe mode just ended (docs/cvt-control.md "The stop brake"). Expected
// values from the rule and the parameters:
//   base cap:  b = min(limit, b_prev + T_max dt / T_safe), limit = T_max out of safe mode,
//              c = min(T_max, P_safe / |w_fw|) in it (w_fw = (1 + rho) / (rho K_ms) w_wheel)
//   out of safe mode: cap = b; the run's impulse I = sum of the caps (N·m x ticks), peak A
//   entry:     L = min(T_stop, A), R = I (saturated at T_stop W; no brake pending before)
//   safe tick: beta = min(L, R), R -= beta, cap = min(T_max, max(b, beta))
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
  double rise_step() const { return p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s; }
  int stop_ticks() const { return static_cast<int>(std::llround(p.safe_stop_time_s / p.dt_s)); }
};

// The scripted sequence of both cores: a full safe mode (window + 5 ticks, the cap down to
// P_safe / |w_fw|), then `normal_ticks` out of safe mode (the cap rising), then safe mode again.
constexpr int kNormalTicks = 5;

// GIVEN safe mode at 20 km/h long enough for the brake to be spent and the cap to fall to c = 25 W
// / |w_fw| (0.108 N·m) WHEN it leaves safe mode for 5 ticks (b = c + k x 0.06 N·m) and re-enters
// THEN the brake is the exit's peak A = c + 5 x 0.06 = 0.408 N·m until the exit's impulse I =
// 5 c + 15 x 0.06 = 1.44 N·m x ticks is spent: ceil(I / A) = 4 ticks, the last one the remainder
// I - 3 A (above c), then the safe cap c; the brake's impulse equals I (what the cap let MG1 put
// into the crank during the exit), not the re-armed T_stop x W of the old rule
TEST_F(CvtLimiterReentryTest, ReentryAfterAShortExitBrakesWithTheExitsPeakForItsImpulse) {
  const double v = 20.0 / 3.6;
  const double c = power_cap(v);
  CvtLimiter l(p);
  for (int k = 0; k < stop_ticks() + 5; ++k) l.step(in(v, true));
  ASSERT_NEAR(l.output().mg1_torque_limit_nm, c, 1e-12);
  ASSERT_FALSE(l.status().stop_window);
  double impulse = 0.0;
  for (int k = 1; k <= kNormalTicks; ++k) {
    const double cap = l.step(in(v, false)).mg1_torque_limit_nm;
    ASSERT_NEAR(cap, c + k * rise_step(), 1e-12) << "the exit ramps from the base cap, tick " << k;
    impulse += cap;
  }
  const double peak = c + kNormalTicks * rise_step();
  ASSERT_LT(peak, p.mg1_safe_stop_torque_nm) << "the exit's peak, not T_stop, is the level";
  const int n = static_cast<int>(std::ceil(impulse / peak));
  ASSERT_EQ(n, 4);
  double spent = 0.0;
  for (int k = 1; k <= n; ++k) {
    const double cap = l.step(in(v, true)).mg1_torque_limit_nm;
    const double beta = k < n ? peak : impulse - (n - 1) * peak;
    ASSERT_GT(beta, c);
    ASSERT_NEAR(cap, beta, 1e-12) << "brake tick " << k;
    ASSERT_TRUE(l.status().stop_window) << k;
    spent += l.status().mg1_brake_nm;
  }
  EXPECT_NEAR(spent, impulse, 1e-12) << "the brake's impulse is the exit's";
  for (int k = 0; k < stop_ticks(); ++k) {
    const double cap = l.step(in(v, true)).mg1_torque_limit_nm;
    ASSERT_NEAR(cap, c, 1e-12) << "after the brake, tick " << k;
    ASSERT_FALSE(l.status().stop_window) << k;
  }
}

// GIVEN the same leave / re-enter sequence at 9 speeds from standstill to 34 km/h, both ways,
// and after 1..40 ticks out of safe mode WHEN safe mode re-enters THEN its first tick's cap is
// min(T_max, max(c, min(T_stop, A))) with A = min(T_max, c + k x step) the exit's peak (the full
// 12 N·m at standstill, where MG1 does no work), and the whole brake's impulse is the exit's
// I = sum of its caps (saturated at T_stop W)
TEST_F(CvtLimiterReentryTest, FirstBrakeTickIsTheExitsPeakAtEverySpeed) {
  for (const double kmh : {0.0, 0.5, 2.0, 5.0, 12.0, 20.0, 25.0, 34.0, -8.0}) {
    const double v = kmh / 3.6;
    const double c = power_cap(v);
    for (const int out_ticks : {1, 3, 10, 40}) {
      CvtLimiter l(p);
      for (int k = 0; k < stop_ticks() + 5; ++k) l.step(in(v, true));
      double impulse = 0.0;
      for (int k = 1; k <= out_ticks; ++k) {
        l.step(in(v, false));
        impulse += std::min(p.mg1_max_torque_nm, c + k * rise_step());
      }
      const double peak = std::min(p.mg1_max_torque_nm, c + out_ticks * rise_step());
      const double level = std::min(p.mg1_safe_stop_torque_nm, peak);
      const double cap = l.step(in(v, true)).mg1_torque_limit_nm;
      // 1e-12: the limiter writes P_safe / |w_fw| as (P_safe / 14.6) / |w_wheel|, and sums.
      EXPECT_NEAR(cap, std::min(p.mg1_max_torque_nm, std::max(c, level)), 1e-12)
          << kmh << " km/h, " << out_ticks << " ticks out";
      double spent = l.status().mg1_brake_nm;
      while (l.status().stop_window) {
        l.step(in(v, true));
        spent += l.status().mg1_brake_nm;
      }
      EXPECT_NEAR(spent, std::min(impulse, p.mg1_safe_stop_torque_nm * stop_ticks()), 1e-9)
          << kmh << " km/h, " << out_ticks << " ticks out";
    }
  }
}

// GIVEN the fixed twin on the same sequences, its parameters converted by the host (the float
// limiter's exact doubles against their Q words) WHEN safe mode re-enters THEN the first brake
// tick agrees with float within the exit peak's error: the cap target's conversion error
// (T_max / P') |dP'| + 2^-24 (|dP'| <= 2^-16, the Q16_15 word of P' = P_safe rho K_ms / (1 +
// rho)) plus the step word's error per exit tick (docs/cvt-control.md "Fixed point"); at
// standstill both carry the exact 12 N·m word
TEST_F(CvtLimiterReentryTest, FixedTwinReentersLikeFloat) {
  const fixed::cvt::CvtLimiterParams q = fixed::host::to_fixed(p);
  const double p_prime = p.safe_drive_power_w / freewheel_mg1_per_wheel(d);
  const double d_step = std::fabs(q.mg1_cap_step_nm.to_double() - rise_step());
  const double tol =
      p.mg1_max_torque_nm / p_prime * 0x1p-16 + 0x1p-24 + kNormalTicks * (d_step + 0x1p-50);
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
    EXPECT_EQ(x.status().stop_window, f.status().stop_window) << kmh;
    EXPECT_NEAR(b.to_double(), a, tol) << kmh << " km/h";
    if (kmh == 0.0) {
      EXPECT_EQ(b, q.mg1_max_torque_nm);
    }
  }
}

// GIVEN safe mode entered at standstill with the estimate invalid (the base cap falls to 0: no
// drive power can be bounded; the cap is the brake's T_stop = 3 N·m) WHEN the estimate turns
// valid on the window's 21st tick (the base cap's limit becomes min(12, P_safe / 0) = 12 N·m:
// MG1 does no work at standstill) THEN the cap does not jump to 12 in one tick: the base cap
// rises from 0 by T_max dt / T_safe per tick under the brake, so the cap is max(T_stop, min(12,
// k x 0.06)); the brake ends on time (W = 200 ticks after the entry) and the rise goes on
TEST_F(CvtLimiterReentryTest, ARiseInsideTheWindowIsSlewed) {
  CvtLimiter l(p);
  constexpr int kValidFrom = 20;
  for (int k = 0; k < kValidFrom; ++k) {
    const double c = l.step(in(0.0, true, false)).mg1_torque_limit_nm;
    ASSERT_EQ(c, p.mg1_safe_stop_torque_nm) << "window tick " << k << ", estimate invalid";
    ASSERT_TRUE(l.status().stop_window);
    ASSERT_EQ(l.status().mg1_base_cap_nm, 0.0);
  }
  ASSERT_EQ(power_cap(0.0), p.mg1_max_torque_nm);
  const int rise_ticks = static_cast<int>(std::llround(p.mg1_max_torque_nm / rise_step()));
  double prev = p.mg1_safe_stop_torque_nm;
  for (int k = 1; k <= rise_ticks + 5; ++k) {
    const double c = l.step(in(0.0, true)).mg1_torque_limit_nm;
    ASSERT_EQ(l.status().stop_window, kValidFrom + k <= stop_ticks()) << k;
    // 1e-12: the float sum of k steps of 0.06 (a few ulp each).
    ASSERT_NEAR(c,
                std::max(p.mg1_safe_stop_torque_nm, std::min(p.mg1_max_torque_nm, k * rise_step())),
                1e-12)
        << "valid for " << k << " ticks";
    ASSERT_LE(c - prev, rise_step() + 1e-12) << k;
    prev = c;
  }
}

// GIVEN the fixed twin on the same mid-window sequence WHEN the estimate turns valid THEN its
// cap rises by its step word per tick like float's, within the step word's rounding summed
// over the ticks, k x 2^-24 N·m (the Q8_23 word of 0.06 N·m is within half an LSB; 3 and 12 are
// exact words), never more than one step above the previous tick, and the brake ends on the
// same tick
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
  for (int k = 1; k <= 205; ++k) {
    const double a = f.step(in(0.0, true)).mg1_torque_limit_nm;
    const fixed::cvt::Torque b = x.step(fixed::host::to_fixed(in(0.0, true))).mg1_torque_limit_nm;
    ASSERT_EQ(x.status().stop_window, f.status().stop_window) << k;
    ASSERT_NEAR(b.to_double(), a, k * 0x1p-24) << k;
    ASSERT_LE(b.raw() - prev.raw(), q.mg1_cap_step_nm.raw()) << k;
    prev = b;
  }
}

}  // namespace
}  // namespace ebike::cvt
