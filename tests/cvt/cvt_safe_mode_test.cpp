// Closed-loop tests of the CVT limiter's drive-free safe mode (ebike/cvt/limiter.hpp, the MG1
// torque cap Command::mg1_torque_limit_nm): law -> limiter -> simulator (ebike/cvt/simulator.hpp),
// truth-fed, float and fixed law + limiter. The bounds are derived in docs/cvt-control.md ("CVT
// safety limiter", "The MG1 torque cap"): with massless gears the gear set puts (1 + rho) /
// (rho K_ms) T_mg1 on the wheel, so MG1's torque cap bounds the drive power at the wheel to
// cap x |w_fw| (w_fw the freewheel MG1 speed), whoever pushes. Rides of 2-3 s (fast under ASan).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <vector>

#include "cvt_truth_estimate.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/limiter.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/cvt/limiter.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"

namespace ebike::cvt {
namespace {

enum class Numeric { kFloat, kFixed };

constexpr double kPi = 3.14159265358979323846;
constexpr double kRestRadS = 5.0 * 2.0 * kPi / 60.0;  // "stopped": below 5 rpm

using test_support::estimate_from;

struct Ride {
  std::vector<Truth> truth;  // at the end of each tick
  std::vector<Command> command;
  std::vector<PlantState> state;
  PlantState state0{};  // at the start of the safe mode
  std::size_t safe_from = 0;
};

// Cruise at 20 km/h with the 8 N·m Wilberts rider (stop_pedalling_at_speed, as the closed-loop
// tests), safe mode forced from safe_at_s to the end; at safe_at_s the rider switches to `after`.
Ride ride(Numeric n, const CvtLimiterParams& lp, const RiderSegment& after, double safe_at_s,
          double duration_s) {
  Scenario s = scenarios::stop_pedalling_at_speed();
  s.program.segments[0].shape.magnitude_nm = 8.0;
  s.program.segments[1] = after;
  s.program.segments[1].start_s = safe_at_s;
  s.duration_s = duration_s;
  CadenceControlParams cp{};
  Simulator sim(s);
  CadenceController flaw(cp);
  fixed::cvt::CadenceController xlaw(fixed::host::to_fixed(cp));
  CvtLimiter flim(lp);
  fixed::cvt::CvtLimiter xlim(fixed::host::to_fixed(lp));
  Truth t = sim.truth();
  flaw.reset(estimate_from(t));
  xlaw.reset(fixed::host::to_fixed(estimate_from(t)));
  Ride r;
  const auto ticks = static_cast<std::size_t>(std::llround(duration_s / s.dt_s));
  r.safe_from = static_cast<std::size_t>(std::llround(safe_at_s / s.dt_s));
  for (std::size_t i = 0; i < ticks; ++i) {
    if (i == r.safe_from) r.state0 = sim.plant().state();
    CvtLimiterInput in{};
    in.estimate = estimate_from(t);
    in.assist_level = 3;
    in.force_safe = i >= r.safe_from;
    Command c{};
    if (n == Numeric::kFloat) {
      in.command = flaw.step(in.estimate);
      c = flim.step(in);
    } else {
      const fixed::cvt::Estimate e = fixed::host::to_fixed(in.estimate);
      fixed::cvt::CvtLimiterInput xi = fixed::host::to_fixed(in);
      xi.command = xlaw.step(e);
      c = fixed::host::to_double(xlim.step(xi));
    }
    t = sim.step(c).truth;
    r.truth.push_back(t);
    r.command.push_back(c);
    r.state.push_back(sim.plant().state());
  }
  return r;
}

RiderSegment coast() {
  RiderSegment s;
  s.action = RiderAction::kCoast;
  s.transition_s = 0.0;
  return s;
}

// The rider keeps pushing 30 N·m on the pedals (with his cadence feedback once they turn).
RiderSegment push_30nm() {
  RiderSegment s;
  s.action = RiderAction::kPedal;
  s.shape = ShapeParams{TorqueShape::kConstant, 0.0, 30.0, 0.0};
  s.transition_s = 0.0;
  return s;
}

// The cap disabled: safe mode keeps MG1's full torque, as before the cap existed.
CvtLimiterParams uncapped() {
  CvtLimiterParams lp{};
  lp.mg1_safe_stop_torque_nm = lp.mg1_max_torque_nm;
  lp.safe_drive_power_w = 1e6;
  return lp;
}

// Energy over the first second of safe mode, from the plant's ledger, and the bound derived in
// docs/cvt-control.md:
// - MG1: |T| <= cap and the cap is T_stop for safe_stop_time_s, then P_safe / |w_fw|; with the
//   crank driven forward MG1 turns at most at w_fw, so W_mg1 <= T_stop w_fw T_s + P_safe (1 s - T_s),
//   w_fw taken at the fastest bike speed of the second (+ 1 %: the PI may overshoot its target).
// - MG2: 0 from the first safe tick, its 2 ms lag lets the torque it had decay:
//   <= |T_mg2(0)| |w_wheel| tau.
// - The wheel gets the gear set's (1 + rho) / (rho K_ms) (T_mg1 - J_mg1 a_mg1) (drivetrain.hpp),
//   i.e. power (T_mg1 - J_mg1 a_mg1) w_fw: beyond the cap's share, MG1's rotor slowing down under
//   the rider's push adds at most J_mg1 |dw_mg1| w_fw <= J_mg1 w_fw^2 (the rotor brought from
//   w_fw to rest). The bike's kinetic energy gain is then at most that drive minus what the road
//   load and friction took (the ledger's load_work_j and friction_work_j, <= 0).
struct Ledger {
  double motors_j = 0.0;      // MG1 + MG2 work over the second
  double bound_j = 0.0;       // the derived bound on it
  double ke_gain_j = 0.0;     // carrier (bike + wheels) kinetic energy gained
  double ke_bound_j = 0.0;    // what the drive bound and the road load allow it
  double v0 = 0.0, v1 = 0.0;  // bike speed at the start and after 1 s
  double v1_bound = 0.0;      // the speed that ke_bound_j gives
};

Ledger ledger(const Ride& r, const CvtLimiterParams& lp) {
  const DrivetrainParams d{};
  const Mg2Params mg2{};
  const std::size_t end = r.safe_from + 1000 - 1;
  const PlantState& a = r.state0;
  const PlantState& b = r.state[end];
  Ledger l;
  l.motors_j = (b.mg1_work_j - a.mg1_work_j) + (b.mg2_work_j - a.mg2_work_j);
  double w_max = 0.0;
  for (std::size_t i = r.safe_from; i <= end; ++i)
    w_max = std::max(w_max, std::fabs(r.truth[i].wheel_speed_rad_s));
  w_max = std::max(w_max, std::fabs(a.carrier_rad_s));
  const double w_fw = freewheel_mg1_per_wheel(d) * w_max * 1.01;
  const double t_s = lp.safe_stop_time_s;
  const double mg1_j =
      lp.mg1_safe_stop_torque_nm * w_fw * t_s + lp.safe_drive_power_w * (1.0 - t_s);
  const double mg2_j = std::fabs(a.mg2_torque_nm) * w_max * mg2.time_constant_s;
  l.bound_j = mg1_j + mg2_j;
  const double j_c = carrier_inertia_kgm2(d);
  l.ke_gain_j = 0.5 * j_c * (b.carrier_rad_s * b.carrier_rad_s - a.carrier_rad_s * a.carrier_rad_s);
  const double resist_j = (b.load_work_j - a.load_work_j) + (b.friction_work_j - a.friction_work_j);
  l.ke_bound_j = l.bound_j + d.j_mg1_kgm2 * w_fw * w_fw + resist_j;
  l.v0 = a.carrier_rad_s * d.wheel_radius_m;
  l.v1 = b.carrier_rad_s * d.wheel_radius_m;
  const double w1_sq = a.carrier_rad_s * a.carrier_rad_s + 2.0 * l.ke_bound_j / j_c;
  l.v1_bound = std::sqrt(std::max(0.0, w1_sq)) * d.wheel_radius_m;
  return l;
}

class CvtSafeModeTest : public ::testing::TestWithParam<Numeric> {
 protected:
  static const char* name() { return GetParam() == Numeric::kFloat ? "float" : "fixed"; }
};

// GIVEN cruising at 20 km/h with the 8 N·m Wilberts rider WHEN safe mode is forced on the tick the
// rider stops pedalling THEN MG2 is 0 and the MG1 cap is the stop torque from that tick, the crank
// is at rest (< 5 rpm for good) within safe_stop_time_s, and MG1's torque never exceeds its cap
TEST_P(CvtSafeModeTest, RiderStopsCrankStopsWithinStopTime) {
  const CvtLimiterParams lp{};
  const Ride r = ride(GetParam(), lp, coast(), 2.0, 3.0);
  ASSERT_GT(std::fabs(r.truth[r.safe_from - 1].crank_speed_rad_s), 0.5 * 7.33);
  std::size_t last_moving = r.safe_from;
  for (std::size_t i = r.safe_from; i < r.truth.size(); ++i) {
    ASSERT_EQ(r.command[i].mg2_torque_target_nm, 0.0) << i;
    ASSERT_LE(r.command[i].mg1_torque_limit_nm, lp.mg1_safe_stop_torque_nm + 1e-6) << i;
    ASSERT_LE(std::fabs(r.truth[i].mg1_torque_nm), r.command[i].mg1_torque_limit_nm + 1e-12) << i;
    if (std::fabs(r.truth[i].crank_speed_rad_s) >= kRestRadS) last_moving = i;
  }
  const double stop_s = r.truth[last_moving].time_s - r.truth[r.safe_from].time_s + 1e-3;
  EXPECT_LE(stop_s, lp.safe_stop_time_s);
  const Ledger l = ledger(r, lp);
  EXPECT_LE(l.motors_j, l.bound_j);
  std::printf(
      "%s, rider stops: crank < 5 rpm for good after %.0f ms; motors %.1f J (bound %.1f); "
      "v %.3f -> %.3f m/s in 1 s\n",
      name(), 1e3 * stop_s, l.motors_j, l.bound_j, l.v0, l.v1);
}

// GIVEN cruising at 20 km/h WHEN safe mode is forced on the tick the rider starts pushing 30 N·m on
// the pedals THEN over the next second the motors' work (MG1 + MG2, the plant's ledger) stays
// within the derived bound T_stop w_fw T_s + P_safe (1 s - T_s) + MG2's lag, and the bike gains no
// more kinetic energy than that bound (plus MG1's rotor) minus the road load allows
TEST_P(CvtSafeModeTest, RiderPushingCannotMakeTheMotorsDrive) {
  const CvtLimiterParams lp{};
  const Ride r = ride(GetParam(), lp, push_30nm(), 2.0, 3.0);
  for (std::size_t i = r.safe_from; i < r.truth.size(); ++i) {
    ASSERT_EQ(r.command[i].mg2_torque_target_nm, 0.0) << i;
    ASSERT_LE(std::fabs(r.truth[i].mg1_torque_nm), r.command[i].mg1_torque_limit_nm + 1e-12) << i;
  }
  const Ledger l = ledger(r, lp);
  EXPECT_LE(l.motors_j, l.bound_j);
  EXPECT_LE(l.ke_gain_j, l.ke_bound_j);
  EXPECT_LE(l.v1, l.v1_bound);
  std::printf(
      "%s, rider pushing 30 N m: motors %.1f J in 1 s (bound %.1f J); v %.3f -> %.3f m/s "
      "(bound %.3f)\n",
      name(), l.motors_j, l.bound_j, l.v0, l.v1, l.v1_bound);
}

// GIVEN the same push with the cap disabled (stop torque = max, P_safe = 1 MW: safe mode as it was
// before the cap) WHEN ridden THEN the same checks fail: MG1 reacts the rider's torque at the
// freewheel speed and drives the bike (the 450 W finding of docs/cvt-control.md), so the checks
// above can fail
TEST_P(CvtSafeModeTest, WithoutTheCapTheSameChecksFail) {
  const CvtLimiterParams lp{};
  const Ride r = ride(GetParam(), uncapped(), push_30nm(), 2.0, 3.0);
  const Ledger l = ledger(r, lp);  // the bound of the capped defaults
  EXPECT_GT(l.motors_j, 2.0 * l.bound_j);
  EXPECT_GT(l.v1, l.v1_bound);
  std::printf(
      "%s, cap disabled, rider pushing 30 N m: motors %.1f J in 1 s (capped bound %.1f J); "
      "v %.3f -> %.3f m/s\n",
      name(), l.motors_j, l.bound_j, l.v0, l.v1);
}

INSTANTIATE_TEST_SUITE_P(BothNumerics, CvtSafeModeTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const ::testing::TestParamInfo<Numeric>& param_info) {
                           return param_info.param == Numeric::kFloat ? "Float" : "Fixed";
                         });

}  // namespace
}  // namespace ebike::cvt
