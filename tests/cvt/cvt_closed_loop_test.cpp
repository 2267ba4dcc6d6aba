// Closed-loop scenario tests: the CVT simulator (ebike/cvt/simulator.hpp) driven by the cadence /
// support law, float (ebike/cvt/control.hpp) and fixed (ebike/fixed/cvt/control.hpp), fed with
// Estimates built from the simulator's TRUTH (CvtClosedLoopTest: judges the law) and from the
// float EKF ebike/cvt/ekf.hpp (CvtClosedLoopEkfTest: the acceptance of issue 5 with the
// estimator in the loop). Short simulated rides (<= 15 s) to keep ctest fast under ASan.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "cvt_truth_estimate.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/ekf.hpp"
#include "ebike/cvt/limiter.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/cvt/limiter.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"

namespace ebike::cvt {
namespace {

using test_support::estimate_from;

enum class Numeric { kFloat, kFixed };

// One law of either numeric behind one call.
class Law {
 public:
  Law(Numeric n, const CadenceControlParams& p)
      : numeric_(n), flt_(p), fix_(fixed::host::to_fixed(p)) {}
  void reset(const Estimate& e) {
    flt_.reset(e);
    fix_.reset(fixed::host::to_fixed(e));
  }
  Command step(const Estimate& e) {
    if (numeric_ == Numeric::kFloat) return flt_.step(e);
    return fixed::host::to_double(fix_.step(fixed::host::to_fixed(e)));
  }

 private:
  Numeric numeric_;
  CadenceController flt_;
  fixed::cvt::CadenceController fix_;
};

// A ride's trace, sampled every tick.
struct Ride {
  std::vector<Truth> truth;
  std::vector<Command> command;
};

// The bike's speed over a coast, term by term, from the carrier's equation of motion
// (docs/cvt-model.md; ebike/cvt/drivetrain.hpp mass_matrix / generalised_forces). The carrier's
// generalised momentum is m12 w_sun + m22 w_carrier = J_car w_carrier + (1 + rho) J_crank
// w_crank / K_rc (J_car = carrier_inertia_kgm2; the ring speed is K_rc w_crank), and its
// generalised force is (1 + rho) / K_rc T_cyc + T_MG2 - T_load. MG1 does not appear: its torque
// reaches the carrier only through the crank's motion (with a slack chain the ring is free and
// carries nothing). Integrated over the window:
//   J_car dv / r_w = int(T_MG2 - T_load) dt + (1 + rho) / K_rc (int T_cyc dt - J_crank dw_crank).
// So a coasting bike whose motors and rider do not drive it loses at most what the road load
// takes, and at least that minus the momentum the crank gives back as it comes to rest. The
// road load is the plant's own over the window (Truth::load_torque_nm, end-of-tick samples);
// a sampled integral of a function monotone within each tick is off by at most dt x its change
// over that tick (`sampling_mps`). After a cut MG2's current loop (first order, tau =
// Mg2Params::time_constant_s) still delivers T_MG2(0) tau: the only drive the coast allows.
struct CoastBudget {
  double loss_mps = 0.0;        // v(from) - v(to), measured
  double road_mps = 0.0;        // what the road load takes
  double crank_push_mps = 0.0;  // what the crank's momentum gives the wheel as it slows
  double mg2_tail_mps = 0.0;    // MG2's current-loop tail after a cut
  double sampling_mps = 0.0;    // bound on the sampling error of the load integral
};

CoastBudget coast_budget(const std::vector<Truth>& t, std::size_t from, std::size_t to,
                         const Scenario& s) {
  const DrivetrainParams& d = s.drivetrain;
  const double per_nm_s = d.wheel_radius_m / carrier_inertia_kgm2(d);  // m/s per N·m·s
  CoastBudget b;
  double load_change = 0.0;
  for (std::size_t i = from + 1; i <= to; ++i) {
    const double dt = t[i].time_s - t[i - 1].time_s;
    b.road_mps += per_nm_s * t[i].load_torque_nm * dt;
    load_change += std::fabs(t[i].load_torque_nm - t[i - 1].load_torque_nm) * dt;
  }
  b.sampling_mps = per_nm_s * load_change;
  b.crank_push_mps = per_nm_s * (1.0 + d.rho) / d.k_ring_crank * d.j_crank_kgm2 *
                     (t[from].crank_speed_rad_s - t[to].crank_speed_rad_s);
  b.mg2_tail_mps = per_nm_s * std::fmax(t[from].mg2_torque_nm, 0.0) * s.plant.mg2.time_constant_s;
  b.loss_mps = t[from].bike_speed_mps - t[to].bike_speed_mps;
  return b;
}

// The coast: no more lost than the road load takes (a freewheeling bike's loss), no less than
// that minus the crank's returned momentum and MG2's tail: the law's MG2 and the rider may
// brake the bike (the law regenerates on a negative rider torque, the resting legs drag) but
// neither drives it.
void expect_coasts(const CoastBudget& b, const char* what) {
  EXPECT_LE(b.loss_mps, b.road_mps + b.sampling_mps) << what;
  EXPECT_GE(b.loss_mps, b.road_mps - b.crank_push_mps - b.mg2_tail_mps - b.sampling_mps) << what;
}

Ride ride(const Scenario& s, Numeric n, const CadenceControlParams& p = {}) {
  Simulator sim(s);
  Law law(n, p);
  Ride r;
  Truth t = sim.truth();
  law.reset(estimate_from(t));
  const auto ticks = static_cast<std::size_t>(std::llround(s.duration_s / s.dt_s));
  r.truth.reserve(ticks);
  r.command.reserve(ticks);
  for (std::size_t i = 0; i < ticks; ++i) {
    const Command c = law.step(estimate_from(t));
    t = sim.step(c).truth;
    r.truth.push_back(t);
    r.command.push_back(c);
  }
  return r;
}

// The truth is a perfect torque sensor: the truth-fed rides enable the crank hold, which is
// off by default (control.hpp) because the EKF's standstill torque is not trustworthy.
CadenceControlParams truth_params() {
  CadenceControlParams p{};
  p.hold_torque_max_nm = 25.0;
  return p;
}

class CvtClosedLoopTest : public ::testing::TestWithParam<Numeric> {
 protected:
  CadenceControlParams p = truth_params();
  static void expect_bounded(const Ride& r, const CadenceControlParams& p) {
    for (const Command& c : r.command) {
      ASSERT_TRUE(std::isfinite(c.mg1_speed_target_rad_s));
      ASSERT_TRUE(std::isfinite(c.mg2_torque_target_nm));
      // + half an LSB of Q12_19: the fixed law's quantised bound.
      ASSERT_LE(std::fabs(c.mg1_speed_target_rad_s),
                p.mg1_speed_saturation * p.mg1_max_speed_rad_s + 0x1p-20);
      ASSERT_LE(std::fabs(c.mg2_torque_target_nm), p.mg2_max_torque_nm);
    }
  }
  static std::size_t tick_at(double t_s) {
    return static_cast<std::size_t>(std::llround(t_s / 1e-3));
  }
};

// GIVEN start_from_standstill (rest, then a Deruyter stroke of 30 + 5 N·m from 0.5 s) WHEN the
// law rides it THEN the pedals stay put until the rider pushes, the bike gets under way in the
// fixed gear, the crank turns forward near or above omega_opt once at speed, and the bike is
// past v_switch (fixed gear over) well before the end of the 15 s ride
TEST_P(CvtClosedLoopTest, StartFromStandstillRidesUpToSpeed) {
  const Scenario s = scenarios::start_from_standstill();
  const Ride r = ride(s, GetParam(), p);
  expect_bounded(r, p);
  const double angle0 = s.initial.crank_angle_rad;
  for (std::size_t i = 0; i < tick_at(0.5); ++i) {
    EXPECT_LE(std::fabs(r.truth[i].crank_angle_rad - angle0), s.plant.chain_freeplay_rad) << i;
  }
  std::size_t past_switch = r.truth.size();
  for (std::size_t i = 0; i < r.truth.size(); ++i) {
    if (r.truth[i].bike_speed_mps > p.v_switch_mps) {
      past_switch = i;
      break;
    }
  }
  EXPECT_LT(r.truth[past_switch].time_s, 5.0);
  double crank_sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = tick_at(s.duration_s - 5.0); i < r.truth.size(); ++i, ++n) {
    crank_sum += r.truth[i].crank_speed_rad_s;
  }
  EXPECT_GT(crank_sum / static_cast<double>(n), 0.9 * p.omega_opt_rad_s);
  EXPECT_GT(r.truth.back().bike_speed_mps, 2.0 * p.v_switch_mps);
  std::printf(
      "start: v %.2f m/s at %.0f s, past v_switch at %.2f s, mean crank last 5 s %.2f rad/s\n",
      r.truth.back().bike_speed_mps, s.duration_s, r.truth[past_switch].time_s,
      crank_sum / static_cast<double>(n));
}

// GIVEN cruising at 20 km/h at 70 rpm with a rider torque that keeps C_T = 1 (the preset's rider,
// 8 N·m mean Wilberts stroke instead of 3.4 so that the law asks for omega_opt) WHEN the rider
// stops pedalling at 2 s THEN the crank is at rest (< 5 rpm and staying there) within 500 ms,
// and the bike only loses what the road load takes
TEST_P(CvtClosedLoopTest, StopPedallingAtSpeedFreewheels) {
  Scenario s = scenarios::stop_pedalling_at_speed();
  s.program.segments[0].shape.magnitude_nm = 8.0;
  const Ride r = ride(s, GetParam(), p);
  expect_bounded(r, p);
  const std::size_t stop = tick_at(2.0);
  // Before the stop the law holds the crank near omega_opt.
  EXPECT_NEAR(r.truth[stop - 1].crank_speed_rad_s, p.omega_opt_rad_s, 0.15 * p.omega_opt_rad_s);
  const double rest = 5.0 * 2.0 * 3.14159265358979323846 / 60.0;
  std::size_t last_moving = stop;
  for (std::size_t i = stop; i < r.truth.size(); ++i) {
    if (std::fabs(r.truth[i].crank_speed_rad_s) >= rest) last_moving = i;
  }
  const double stop_time_s = r.truth[last_moving].time_s - r.truth[stop].time_s + 1e-3;
  EXPECT_LE(stop_time_s, 0.5);
  // Bike speed over the 0.5 s after the stop: between the road load's take and that minus the
  // crank's returned momentum (coast_budget). coast_loss, the load at v_stop over 0.5 s, is for
  // the printout.
  const DrivetrainParams& d = s.drivetrain;
  const double v_stop = r.truth[stop].bike_speed_mps;
  const double m_eq = carrier_inertia_kgm2(d) / (d.wheel_radius_m * d.wheel_radius_m);
  const double coast_loss = load_torque_nm(d, v_stop, 0.0) / d.wheel_radius_m / m_eq * 0.5;
  const double v_after = r.truth[stop + tick_at(0.5)].bike_speed_mps;
  expect_coasts(coast_budget(r.truth, stop, stop + tick_at(0.5), s), "truth-fed stop");
  std::printf(
      "stop: crank < 5 rpm for good after %.0f ms; speed %.3f -> %.3f m/s in 0.5 s "
      "(road load alone: -%.3f)\n",
      1e3 * stop_time_s, v_stop, v_after, coast_loss);
}

// GIVEN standstill, brake held, a foot resting on the forward pedal (about 20 N·m) WHEN the law
// holds THEN MG1 is commanded exactly 0; the crank yields at the first touch only as far as
// MG1's speed loop lets it (below), and after 0.5 s it does not move at all
TEST_P(CvtClosedLoopTest, StandstillFootOnPedalCrankStill) {
  const Scenario s = scenarios::standstill_foot_on_pedal();
  const Ride r = ride(s, GetParam(), p);
  expect_bounded(r, p);
  const double angle0 = s.initial.crank_angle_rad;
  // A speed loop holds position only through its integral: to react T_mg1 = k T_cyc
  // (k = K_ms rho / K_rc) MG1 must lag by T_mg1 / K_i rad, i.e. the crank by k^2 T_cyc / K_i.
  // A step load on such a second-order loop peaks at most at twice its final deflection.
  const DrivetrainParams& d = s.drivetrain;
  const double k = d.k_mg1_sun * d.rho / d.k_ring_crank;
  const double foot_nm = s.program.segments[0].stand_force_n * s.rider.crank_length_m;
  const double yield = 2.0 * k * k * foot_nm / s.plant.mg1.ki_nm_per_rad;
  double settled = r.truth[tick_at(0.5)].crank_angle_rad;
  double worst = 0.0;
  for (std::size_t i = 0; i < r.truth.size(); ++i) {
    ASSERT_EQ(r.command[i].mg1_speed_target_rad_s, 0.0) << i;
    ASSERT_LE(std::fabs(r.truth[i].crank_angle_rad - angle0), yield) << i;
    if (i >= tick_at(0.5)) worst = std::max(worst, std::fabs(r.truth[i].crank_angle_rad - settled));
  }
  EXPECT_LT(worst, 1e-3);
  std::printf(
      "foot: crank yields %.4f rad at first touch (bound %.4f), then %.2e rad after 0.5 s\n",
      std::fabs(settled - angle0), yield, worst);
}

// GIVEN cruising at 20 km/h WHEN the rider pushes backwards (15 N·m from 2 s) THEN once the
// transition is over the pedals are held (< 5 rpm) while the bike is still above 1 m/s, MG2 is
// commanded to regenerate (negative torque), its work falls (energy back to the battery) and the
// bike slows down
TEST_P(CvtClosedLoopTest, BackpedalAtSpeedRegenerates) {
  const Scenario s = scenarios::backpedal_at_speed();
  const Ride r = ride(s, GetParam(), p);
  expect_bounded(r, p);
  const double rest = 5.0 * 2.0 * 3.14159265358979323846 / 60.0;
  const std::size_t from = tick_at(2.75);
  std::size_t to = from;
  while (to + 1 < r.truth.size() && r.truth[to].bike_speed_mps > 1.0) ++to;
  ASSERT_GT(to, from + 500);
  for (std::size_t i = from; i < to; ++i) {
    EXPECT_LT(std::fabs(r.truth[i].crank_speed_rad_s), rest) << i;
    EXPECT_LT(r.command[i].mg2_torque_target_nm, 0.0) << i;
  }
  EXPECT_LT(r.truth[to].mg2_work_j, r.truth[from].mg2_work_j);
  EXPECT_LT(r.truth[to].bike_speed_mps, r.truth[from].bike_speed_mps);
  double worst_crank = 0.0;
  for (std::size_t i = tick_at(2.0); i < from; ++i) {
    worst_crank = std::max(worst_crank, std::fabs(r.truth[i].crank_speed_rad_s));
  }
  std::printf(
      "backpedal: held from 2.75 s to %.2f s, MG2 regenerated %.0f J, crank transient "
      "up to %.2f rad/s in 2.0-2.75 s\n",
      r.truth[to].time_s, r.truth[from].mg2_work_j - r.truth[to].mg2_work_j, worst_crank);
}

// --- The safety limiter in the loop (ebike/cvt/limiter.hpp and its fixed twin) ------------

// Law -> limiter -> simulator, both of the same numeric; safe mode forced over [safe_from, safe_to).
Ride ride_limited(const Scenario& s, Numeric n, const CadenceControlParams& p,
                  const CvtLimiterParams& lp, double safe_from_s, double safe_to_s) {
  Simulator sim(s);
  Law law(n, p);
  CvtLimiter flt(lp);
  fixed::cvt::CvtLimiter fix(fixed::host::to_fixed(lp));
  Ride r;
  Truth t = sim.truth();
  law.reset(estimate_from(t));
  const auto ticks = static_cast<std::size_t>(std::llround(s.duration_s / s.dt_s));
  for (std::size_t i = 0; i < ticks; ++i) {
    CvtLimiterInput in{};
    in.estimate = estimate_from(t);
    in.command = law.step(in.estimate);
    in.assist_level = 3;
    in.force_safe = t.time_s >= safe_from_s && t.time_s < safe_to_s;
    const Command c = n == Numeric::kFloat
                          ? flt.step(in)
                          : fixed::host::to_double(fix.step(fixed::host::to_fixed(in)));
    t = sim.step(c).truth;
    r.truth.push_back(t);
    r.command.push_back(c);
  }
  return r;
}

// GIVEN cruising at 20 km/h with the 8 N·m Wilberts rider WHEN safe mode is forced at 2 s, the
// tick the rider stops pedalling, and held THEN MG2 is 0 from that tick, the crank is at rest
// (< 5 rpm for good) within safe_stop_time_s = 200 ms, and the bike rolls on losing no more than
// the road load takes in 1 s (plus 50 % for the transient), as a freewheeling bike would.
// AND GIVEN safe mode forced at 1 s while the rider keeps pushing THEN the bike keeps rolling
// (it does not brake). His crank is not held: MG1's torque cap lets the pedals spin rather than
// react his push onto the wheel (docs/cvt-control.md "MG1 torque cap"); the motors' work in that
// case is bounded in cvt_safe_mode_test.cpp.
TEST_P(CvtClosedLoopTest, ForcedSafeModeStopsCrankBikeRollsOn) {
  const CvtLimiterParams lp{};
  const double rest = 5.0 * 2.0 * 3.14159265358979323846 / 60.0;
  for (const double safe_at : {2.0, 1.0}) {
    Scenario s = scenarios::stop_pedalling_at_speed();
    s.program.segments[0].shape.magnitude_nm = 8.0;
    s.duration_s = safe_at + 1.0;
    const Ride r = ride_limited(s, GetParam(), p, lp, safe_at, s.duration_s);
    const std::size_t from = tick_at(safe_at);
    ASSERT_GT(std::fabs(r.truth[from - 1].crank_speed_rad_s), 0.5 * p.omega_opt_rad_s);
    std::size_t last_moving = from;
    for (std::size_t i = from; i < r.truth.size(); ++i) {
      ASSERT_EQ(r.command[i].mg2_torque_target_nm, 0.0) << i;
      ASSERT_TRUE(std::isfinite(r.command[i].mg1_speed_target_rad_s)) << i;
      if (std::fabs(r.truth[i].crank_speed_rad_s) >= rest) last_moving = i;
    }
    const double stop_s = r.truth[last_moving].time_s - r.truth[from].time_s + 1e-3;
    // A rider who stops: at rest within safe_stop_time_s.
    if (safe_at == 2.0) {
      EXPECT_LE(stop_s, lp.safe_stop_time_s);
    }
    const DrivetrainParams& d = s.drivetrain;
    const double v0 = r.truth[from].bike_speed_mps;
    const double v1 = r.truth.back().bike_speed_mps;
    const double m_eq = carrier_inertia_kgm2(d) / (d.wheel_radius_m * d.wheel_radius_m);
    const double coast_loss = load_torque_nm(d, v0, 0.0) / d.wheel_radius_m / m_eq * 1.0;
    EXPECT_GT(v1, 0.8 * v0) << safe_at;
    if (safe_at == 2.0) {
      expect_coasts(coast_budget(r.truth, from, r.truth.size() - 1, s), "safe mode, rider stops");
    }
    std::printf(
        "safe mode at %.1f s (%s): crank < 5 rpm for good after %.0f ms; v %.3f -> %.3f "
        "m/s in 1 s (road load alone -%.3f)\n",
        safe_at, safe_at == 2.0 ? "rider stops" : "rider pushing", 1e3 * stop_s, v0, v1,
        coast_loss);
  }
}

// --- The same rides with the EKF in the loop (ebike/cvt/ekf.hpp, float) ----------------------

struct EkfRide {
  Ride ride;
  std::vector<Estimate> estimate;
};

EkfRide ride_with_ekf(const Scenario& s, Numeric n, const CadenceControlParams& p = {}) {
  Simulator sim(s);
  EkfConfig cfg{};
  cfg.drivetrain = s.drivetrain;
  Ekf ekf(cfg);
  Law law(n, p);
  EkfRide r;
  const auto ticks = static_cast<std::size_t>(std::llround(s.duration_s / s.dt_s));
  Measurement m = sim.initial_measurement();
  Estimate e = ekf.step(m);
  law.reset(e);
  for (std::size_t i = 0; i < ticks; ++i) {
    const Command c = law.step(e);
    const SimStep st = sim.step(c);
    e = ekf.step(st.measurement);
    r.ride.truth.push_back(st.truth);
    r.ride.command.push_back(c);
    r.estimate.push_back(e);
  }
  return r;
}

// RMS and peak of the rider-torque estimate's error over [from, to) s.
struct TorqueError {
  double rms = 0.0;
  double peak = 0.0;
};
TorqueError torque_error(const EkfRide& r, double from_s, double to_s) {
  TorqueError out;
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.estimate.size(); ++i) {
    const double t = r.ride.truth[i].time_s;
    if (t < from_s || t >= to_s) continue;
    const double err = r.estimate[i].cyclist_torque_nm - r.ride.truth[i].cyclist_torque_nm;
    sum += err * err;
    out.peak = std::max(out.peak, std::fabs(err));
    ++n;
  }
  out.rms = n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
  return out;
}

// The EKF rides use the law's defaults (crank hold off).
class CvtClosedLoopEkfTest : public CvtClosedLoopTest {
 protected:
  void SetUp() override { p = CadenceControlParams{}; }
  // Prints the rider-torque estimation error of a ride (docs/cvt-control.md records them).
  static void report(const char* name, const EkfRide& r, double steady_from, double steady_to,
                     double transient_from, double transient_to) {
    const TorqueError steady = torque_error(r, steady_from, steady_to);
    const TorqueError trans = torque_error(r, transient_from, transient_to);
    std::printf(
        "ekf %-26s rider torque error: steady [%.1f, %.1f) s RMS %.2f peak %.2f N m; "
        "transient [%.1f, %.1f) s RMS %.2f peak %.2f N m\n",
        name, steady_from, steady_to, steady.rms, steady.peak, transient_from, transient_to,
        trans.rms, trans.peak);
  }
};

// GIVEN start_from_standstill with the EKF (cold start at rest) feeding the law WHEN riding it
// THEN as with the truth: pedals still until the push, past v_switch within 5 s, crank near or
// above omega_opt at speed
TEST_P(CvtClosedLoopEkfTest, StartFromStandstillRidesUpToSpeed) {
  const Scenario s = scenarios::start_from_standstill();
  const EkfRide r = ride_with_ekf(s, GetParam(), p);
  expect_bounded(r.ride, p);
  const double angle0 = s.initial.crank_angle_rad;
  double before_push = 0.0;
  for (std::size_t i = 0; i < tick_at(0.5); ++i) {
    before_push = std::max(before_push, std::fabs(r.ride.truth[i].crank_angle_rad - angle0));
  }
  EXPECT_LE(before_push, s.plant.chain_freeplay_rad);
  std::size_t past_switch = r.ride.truth.size() - 1;
  for (std::size_t i = 0; i < r.ride.truth.size(); ++i) {
    if (r.ride.truth[i].bike_speed_mps > p.v_switch_mps) {
      past_switch = i;
      break;
    }
  }
  EXPECT_LT(r.ride.truth[past_switch].time_s, 5.0);
  double crank_sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = tick_at(s.duration_s - 5.0); i < r.ride.truth.size(); ++i, ++n) {
    crank_sum += r.ride.truth[i].crank_speed_rad_s;
  }
  EXPECT_GT(crank_sum / static_cast<double>(n), 0.9 * p.omega_opt_rad_s);
  EXPECT_GT(r.ride.truth.back().bike_speed_mps, 2.0 * p.v_switch_mps);
  std::printf(
      "ekf start: crank moved %.4f rad before the push; past v_switch at %.2f s, v %.2f m/s at "
      "%.0f s, mean crank last 5 s %.2f rad/s\n",
      before_push, r.ride.truth[past_switch].time_s, r.ride.truth.back().bike_speed_mps,
      s.duration_s, crank_sum / static_cast<double>(n));
  report(s.name, r, 8.0, 15.0, 0.5, 2.5);
}

// GIVEN cruising at 20 km/h with the EKF (cold start at speed) and a steady 12 N m rider (the
// torque the estimator's constant-torque mode models below 20-30 N m, seed 002 sec. 5.3; 6.4 N m
// after the cadence feedback at 70 rpm, so C_T = 1) WHEN the rider stops pedalling at 2 s THEN
// the crank is at rest (< 5 rpm for good) within 500 ms and the bike loses only what the road
// load takes, as with the truth
TEST_P(CvtClosedLoopEkfTest, StopPedallingAtSpeedFreewheels) {
  Scenario s = scenarios::stop_pedalling_at_speed();
  s.program.segments[0].shape = ShapeParams{TorqueShape::kConstant, 0.0, 12.0, 0.0};
  const EkfRide r = ride_with_ekf(s, GetParam(), p);
  expect_bounded(r.ride, p);
  const std::size_t stop = tick_at(2.0);
  EXPECT_NEAR(r.ride.truth[stop - 1].crank_speed_rad_s, p.omega_opt_rad_s,
              0.15 * p.omega_opt_rad_s);
  const double rest = 5.0 * 2.0 * 3.14159265358979323846 / 60.0;
  std::size_t last_moving = stop;
  for (std::size_t i = stop; i < r.ride.truth.size(); ++i) {
    if (std::fabs(r.ride.truth[i].crank_speed_rad_s) >= rest) last_moving = i;
  }
  const double stop_time_s = r.ride.truth[last_moving].time_s - r.ride.truth[stop].time_s + 1e-3;
  EXPECT_LE(stop_time_s, 0.5);
  const DrivetrainParams& d = s.drivetrain;
  const double v_stop = r.ride.truth[stop].bike_speed_mps;
  const double m_eq = carrier_inertia_kgm2(d) / (d.wheel_radius_m * d.wheel_radius_m);
  const double coast_loss = load_torque_nm(d, v_stop, 0.0) / d.wheel_radius_m / m_eq * 0.5;
  const double v_after = r.ride.truth[stop + tick_at(0.5)].bike_speed_mps;
  expect_coasts(coast_budget(r.ride.truth, stop, stop + tick_at(0.5), s), s.name);
  // The estimate the law acts on: the bike speed within 2 % of the truth around the stop.
  for (std::size_t i = stop - tick_at(0.5); i < stop + tick_at(1.0); ++i) {
    ASSERT_NEAR(r.estimate[i].bike_speed_mps, r.ride.truth[i].bike_speed_mps,
                0.02 * r.ride.truth[i].bike_speed_mps)
        << i;
  }
  std::printf(
      "ekf stop: crank < 5 rpm for good after %.0f ms; speed %.3f -> %.3f m/s in 0.5 s "
      "(road load alone: -%.3f)\n",
      1e3 * stop_time_s, v_stop, v_after, coast_loss);
  report(s.name, r, 1.0, 2.0, 2.0, 2.5);
}

// GIVEN standstill, brake held, a foot on the forward pedal, with the EKF WHEN the law holds
// THEN MG1 is commanded exactly 0 once the estimate is valid, and the crank does not move: it
// yields at most MG1's speed-loop bound at the first touch (as with the truth) and < 1e-3 rad
// after 0.5 s
TEST_P(CvtClosedLoopEkfTest, StandstillFootOnPedalCrankStill) {
  const Scenario s = scenarios::standstill_foot_on_pedal();
  const EkfRide r = ride_with_ekf(s, GetParam(), p);
  expect_bounded(r.ride, p);
  const double angle0 = s.initial.crank_angle_rad;
  const DrivetrainParams& d = s.drivetrain;
  const double k = d.k_mg1_sun * d.rho / d.k_ring_crank;
  const double foot_nm = s.program.segments[0].stand_force_n * s.rider.crank_length_m;
  const double yield = 2.0 * k * k * foot_nm / s.plant.mg1.ki_nm_per_rad;
  const double settled = r.ride.truth[tick_at(0.5)].crank_angle_rad;
  double worst = 0.0;
  for (std::size_t i = 0; i < r.ride.truth.size(); ++i) {
    ASSERT_EQ(r.ride.command[i].mg1_speed_target_rad_s, 0.0) << i;
    ASSERT_LE(std::fabs(r.ride.truth[i].crank_angle_rad - angle0), yield) << i;
    if (i >= tick_at(0.5)) {
      worst = std::max(worst, std::fabs(r.ride.truth[i].crank_angle_rad - settled));
    }
  }
  EXPECT_LT(worst, 1e-3);
  std::printf("ekf foot: crank yields %.4f rad (bound %.4f), then %.2e rad after 0.5 s\n",
              std::fabs(settled - angle0), yield, worst);
  report(s.name, r, 1.0, 5.0, 0.0, 1.0);
}

// GIVEN cruising at 20 km/h with the EKF WHEN the rider pushes backwards (15 N m from 2 s) THEN
// as with the truth: from 2.75 s until the bike is below 1 m/s the pedals are held (< 5 rpm),
// MG2 regenerates (negative torque, work falls) and the bike slows down
TEST_P(CvtClosedLoopEkfTest, BackpedalAtSpeedRegenerates) {
  const Scenario s = scenarios::backpedal_at_speed();
  const EkfRide r = ride_with_ekf(s, GetParam(), p);
  expect_bounded(r.ride, p);
  const double rest = 5.0 * 2.0 * 3.14159265358979323846 / 60.0;
  const std::size_t from = tick_at(2.75);
  std::size_t to = from;
  while (to + 1 < r.ride.truth.size() && r.ride.truth[to].bike_speed_mps > 1.0) ++to;
  ASSERT_GT(to, from + 500);
  for (std::size_t i = from; i < to; ++i) {
    EXPECT_LT(std::fabs(r.ride.truth[i].crank_speed_rad_s), rest) << i;
    EXPECT_LT(r.ride.command[i].mg2_torque_target_nm, 0.0) << i;
  }
  EXPECT_LT(r.ride.truth[to].mg2_work_j, r.ride.truth[from].mg2_work_j);
  EXPECT_LT(r.ride.truth[to].bike_speed_mps, r.ride.truth[from].bike_speed_mps);
  std::printf("ekf backpedal: held from 2.75 s to %.2f s, MG2 regenerated %.0f J\n",
              r.ride.truth[to].time_s, r.ride.truth[from].mg2_work_j - r.ride.truth[to].mg2_work_j);
  report(s.name, r, 1.0, 2.0, 2.0, 3.0);
}

// GIVEN starting at 20 km/h with the EKF (cold start at speed) and the 8 N·m Wilberts stroke rider
// of the truth-fed test (4.3 N·m mean after the cadence feedback at 70 rpm, dipping to 1.1 N·m at
// the dead centres; the EKF stays in constant-torque mode and reports the instantaneous torque)
// WHEN the rider pedals 5 s (the cold start's spin-up and the 2 s build-up are over; the bike is
// at about 31 km/h, above the MG2 cut-off, so the crank stop is MG1's alone) and stops
// THEN the stroke envelope holds C_T = 1 through the dips, so the crank runs at omega_opt +- 15 %
// over the last turn before the stop; the crank is at rest (< 5 rpm for good) within 500 ms of the
// stop; and the bike loses only what the road load takes
TEST_P(CvtClosedLoopEkfTest, StopPedallingWilbertsRiderFreewheels) {
  Scenario s = scenarios::stop_pedalling_at_speed();
  s.program.segments[0].shape.magnitude_nm = 8.0;
  s.program.segments[1].start_s = 5.0;
  s.duration_s = 6.0;
  const EkfRide r = ride_with_ekf(s, GetParam(), p);
  expect_bounded(r.ride, p);
  const std::size_t stop = tick_at(5.0);
  const auto turn =
      static_cast<std::size_t>(2.0 * 3.14159265358979323846 / p.omega_opt_rad_s / 1e-3);
  double lo = 1e9;
  double hi = -1e9;
  for (std::size_t i = stop - turn; i < stop; ++i) {
    lo = std::min(lo, r.ride.truth[i].crank_speed_rad_s);
    hi = std::max(hi, r.ride.truth[i].crank_speed_rad_s);
  }
  EXPECT_GT(lo, 0.85 * p.omega_opt_rad_s);
  EXPECT_LT(hi, 1.15 * p.omega_opt_rad_s);
  const double rest = 5.0 * 2.0 * 3.14159265358979323846 / 60.0;
  std::size_t last_moving = stop;
  for (std::size_t i = stop; i < r.ride.truth.size(); ++i) {
    if (std::fabs(r.ride.truth[i].crank_speed_rad_s) >= rest) last_moving = i;
  }
  const double stop_time_s = r.ride.truth[last_moving].time_s - r.ride.truth[stop].time_s + 1e-3;
  EXPECT_LE(stop_time_s, 0.5);
  const DrivetrainParams& d = s.drivetrain;
  const double v_stop = r.ride.truth[stop].bike_speed_mps;
  const double m_eq = carrier_inertia_kgm2(d) / (d.wheel_radius_m * d.wheel_radius_m);
  const double coast_loss = load_torque_nm(d, v_stop, 0.0) / d.wheel_radius_m / m_eq * 0.5;
  const double v_after = r.ride.truth[stop + tick_at(0.5)].bike_speed_mps;
  expect_coasts(coast_budget(r.ride.truth, stop, stop + tick_at(0.5), s), s.name);
  std::printf(
      "ekf wilberts stop: crank %.2f..%.2f rad/s over the last turn; < 5 rpm for good after "
      "%.0f ms; speed %.3f -> %.3f m/s in 0.5 s (road load alone: -%.3f)\n",
      lo, hi, 1e3 * stop_time_s, v_stop, v_after, coast_loss);
  report(s.name, r, 3.0, 5.0, 5.0, 5.5);
}

// GIVEN uphill_constant (5 %, 12 km/h, 12 N m mean Deruyter rider) with the EKF (cold start)
// feeding the law WHEN riding it THEN after 5 s the estimated gradient is within 0.01 rad of
// the truth (about 10 N m at the wheel, the accuracy docs/cvt-estimator.md states) and the
// bike keeps going uphill
TEST_P(CvtClosedLoopEkfTest, UphillGradientEstimated) {
  Scenario s = scenarios::uphill_constant();
  s.duration_s = 12.0;
  const EkfRide r = ride_with_ekf(s, GetParam(), p);
  expect_bounded(r.ride, p);
  double worst = 0.0;
  for (std::size_t i = tick_at(5.0); i < r.ride.truth.size(); ++i) {
    worst = std::max(worst, std::fabs(r.estimate[i].gradient_rad - r.ride.truth[i].gradient_rad));
    ASSERT_GT(r.ride.truth[i].bike_speed_mps, 1.0) << i;
  }
  EXPECT_LT(worst, 0.01);
  std::printf("ekf uphill: gradient %.4f rad, worst estimate error after 5 s %.4f rad\n",
              r.ride.truth.back().gradient_rad, worst);
  report(s.name, r, 5.0, 12.0, 0.0, 5.0);
}

INSTANTIATE_TEST_SUITE_P(Numerics, CvtClosedLoopEkfTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const ::testing::TestParamInfo<Numeric>& param_info) {
                           return param_info.param == Numeric::kFloat ? std::string("Float")
                                                                      : std::string("Fixed");
                         });

INSTANTIATE_TEST_SUITE_P(Numerics, CvtClosedLoopTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const ::testing::TestParamInfo<Numeric>& param_info) {
                           return param_info.param == Numeric::kFloat ? std::string("Float")
                                                                      : std::string("Fixed");
                         });

}  // namespace
}  // namespace ebike::cvt
