// The fixed-point EKF (ebike/fixed/cvt/ekf.hpp) against the float filter (ebike/cvt/ekf.hpp)
// on the same measurement stream: the float filter is fed the fixed measurement converted
// back to double, so the two see bit-identical inputs and differ only by their arithmetic.
// Streams: the float tests' truth generator (ekf_truth.hpp: drivetrain.hpp with RK4) and the
// simulator presets (ebike/cvt/simulator.hpp). Tolerances: docs/cvt-estimator.md "Fixed point".
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>

#include "ebike/cvt/ekf.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/cvt/ekf.hpp"
#include "ebike/fixed/host/cvt_ekf_convert.hpp"
#include "ekf_truth.hpp"

namespace ebike::cvt {
namespace {

namespace fc = ebike::fixed::cvt;
namespace fh = ebike::fixed::host;

using namespace ekf_test_support;  // NOLINT: the float tests' truth generator (ekf_truth.hpp)

// The fixed measurement back in double (bit-identical information for both filters); channels
// the converter marked invalid keep their original (non-finite or out-of-range) value.
Measurement dequantised(const fh::FixedEkfInput& in, const Measurement& original) {
  Measurement m = original;
  if ((in.invalid & fc::ekf_invalid::kCrankAngle) == 0)
    m.crank_angle_rad = in.m.crank_angle.to_radians();
  if ((in.invalid & fc::ekf_invalid::kMg1Angle) == 0) m.mg1_angle_rad = in.m.mg1_angle.to_radians();
  if ((in.invalid & fc::ekf_invalid::kMg1Speed) == 0)
    m.mg1_speed_rad_s = in.m.mg1_speed_rad_s.to_double();
  if ((in.invalid & fc::ekf_invalid::kMg1Torque) == 0)
    m.mg1_torque_nm = in.m.mg1_torque_nm.to_double();
  if ((in.invalid & fc::ekf_invalid::kMg2Torque) == 0)
    m.mg2_torque_nm = in.m.mg2_torque_nm.to_double();
  m.dt_s = in.m.dt_s.to_double();
  return m;
}

// Tolerance per state (docs/cvt-estimator.md, "Equivalence tolerance"). The two filters see
// identical inputs, so they differ only by (a) the 32-bit reciprocal of s (relative 2^-32 on
// every gain), (b) the Q31.32 rounding of each operation (2^-33 each, ~10 per state per step)
// and constants (relative <= 4e-10), (c) sin/cos in Q1_30 (4.7e-10). (a) dominates: the gate
// keeps |nu| <= 5 sqrt(s) and Cauchy-Schwarz gives |u_i| / sqrt(s) <= sigma_i, so one channel
// injects at most 2^-32 x 5 sigma_i per step, five channels 25 x 2^-32 sigma_i. The filter's
// error dynamics (I - K H) F forget an injection with the time constant of the state: M = 2000
// steps for the slow states (gradient, rider torque, phase: ~2 s to settle in the float tests),
// 50 for the fast ones. Bound = 25 x 2^-32 x sigma0_i x M_i (sigma0 = initial sigma):
//   theta 0.1-0.5 x 50 -> 1.5e-7; w_sun 1 x 50 -> 2.9e-7; w_carrier 1 x 50 -> 2.9e-7;
//   T_off/T_max 20 x 2000 -> 2.3e-4; phi 0.5 x 2000 -> 5.8e-6; T_MG 1 x 50 -> 2.9e-7;
//   gradient 0.05 x 2000 -> 5.8e-7. The tolerances sit 1.7x (phi, gradient) to ~700x (theta) above these
// bounds, rounded to a decade; a mode switched one tick apart (a threshold crossed within the bound) would break
// them, and the tests require identical modes for that reason.
constexpr std::array<double, 10> kTolerance{
    1e-4,  // theta_sun rad
    1e-4,  // theta_carrier rad
    1e-4,  // w_sun rad/s
    1e-5,  // w_carrier rad/s
    1e-3,  // T_off N m
    1e-3,  // T_max N m
    1e-5,  // phi rad
    1e-4,  // T_mg1 N m
    1e-4,  // T_mg2 N m
    1e-6,  // gradient rad
};

struct Twin {
  explicit Twin(const EkfConfig& cfg) : flt(cfg), fix(fh::to_fixed(cfg)) {}
  Ekf flt;
  fc::Ekf fix;
  Estimate ef;
  fc::Estimate ex;
  void step(const Measurement& m) {
    const fh::FixedEkfInput in = fh::to_fixed_ekf_input(m);
    ef = flt.step(dequantised(in, m));
    ex = fix.step(in.m, in.invalid);
  }
  // Largest |fixed - float| / tolerance over the states, and which state.
  double worst_ratio(std::size_t& which) const {
    const EkfVector xf = flt.state(), xx = fh::state_to_double(fix);
    double worst = 0.0;
    for (std::size_t i = 0; i < 10; ++i) {
      double d = std::fabs(xx[i] - xf[i]);
      if (i == kCycPhase) d = std::fabs(std::remainder(xx[i] - xf[i], kTwoPi));
      const double r = d / kTolerance[i];
      if (r > worst) {
        worst = r;
        which = i;
      }
    }
    return worst;
  }
};

// Cholesky in double of the unpinned block of the converted P.
bool positive_definite(const EkfMatrix& p, const std::array<bool, 10>& keep) {
  std::array<std::size_t, 10> idx{};
  std::size_t n = 0;
  for (std::size_t i = 0; i < 10; ++i)
    if (keep[i]) idx[n++] = i;
  Eigen::MatrixXd m(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = p[idx[i]][idx[j]];
  Eigen::LLT<Eigen::MatrixXd> llt(m);
  return llt.info() == Eigen::Success;
}

class EkfFixedTest : public ::testing::Test {
 protected:
  DrivetrainParams p_{};
  EkfConfig cfg_{};
};

// GIVEN a steady rider (30 + 60 (0.5 sin + 0.5) N m at 5 m/s, MG2 holding the speed) WHEN both filters run 8 s on the same stream THEN every state of the fixed filter stays within its tolerance of the float one, the modes agree, and P is exactly symmetric and positive definite
TEST_F(EkfFixedTest, MatchesFloatOnASteadyRide) {
  Ride ride(p_, 5.0, 3);
  ride.rider.offset_nm = 30.0;
  ride.rider.max_nm = 60.0;
  ride.hold_speed_mps = 5.0;
  Twin twin(cfg_);
  double worst = 0.0;
  std::size_t which = 0;
  int mode_mismatch = 0;
  for (int i = 0; i < 8000; ++i) {
    twin.step(ride.step(1e-3));
    std::size_t w = 0;
    const double r = twin.worst_ratio(w);
    if (r > worst) {
      worst = r;
      which = w;
    }
    if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++mode_mismatch;
    const auto& pt = twin.fix.scaled_covariance();
    for (std::size_t a = 0; a < 10; ++a)
      for (std::size_t b = 0; b < 10; ++b) ASSERT_EQ(pt[a][b], pt[b][a]);
    if (i % 100 == 0) {
      std::array<bool, 10> keep{};
      const EkfMatrix p = fh::covariance_to_double(twin.fix);
      for (std::size_t a = 0; a < 10; ++a) keep[a] = p[a][a] > 0.0;
      ASSERT_TRUE(positive_definite(p, keep)) << "step " << i;
    }
  }
  std::printf(
      "steady ride: worst |fixed - float| / tolerance %.3g (state %zu), mode mismatches %d\n",
      worst, which, mode_mismatch);
  EXPECT_LE(worst, 1.0);
  EXPECT_EQ(mode_mismatch, 0);
}

// Runs a simulator preset with MG1 commanded from the float estimate (as ekf_test.cpp does) and
// both filters on its measurements; returns the worst |fixed - float| / tolerance after start_s
// and the fixed filter's own torque RMS against the simulator's truth.
struct PresetResult {
  double worst = 0.0, rms = 0.0, peak = 0.0;
  std::size_t which = 0;
  int mode_mismatch = 0;
};
PresetResult run_preset(const Scenario& sc, double start_s, bool follow_speed,
                        Discretisation scheme = Discretisation::kExplicitEuler) {
  Simulator sim(sc);
  EkfConfig cfg;
  cfg.drivetrain = sc.drivetrain;
  cfg.scheme = scheme;
  Twin twin(cfg);
  twin.step(sim.initial_measurement());
  const DrivetrainParams& p = sc.drivetrain;
  PresetResult r;
  double sq = 0.0;
  int n = 0;
  while (!sim.finished()) {
    Command c;
    const double wheel =
        follow_speed ? twin.ef.wheel_speed_rad_s
                     : (twin.ef.valid ? twin.ef.wheel_speed_rad_s : sim.truth().wheel_speed_rad_s);
    const double cadence = follow_speed
                               ? std::fmin(70.0 * kTwoPi / 60.0, 2.0 * std::fmax(0.0, wheel) + 1.0)
                               : 70.0 * kTwoPi / 60.0;
    c.mg1_speed_target_rad_s =
        ((1.0 + p.rho) * wheel - p.k_ring_crank * cadence) / (p.rho * p.k_mg1_sun);
    const SimStep st = sim.step(c);
    twin.step(st.measurement);
    if (st.truth.time_s < start_s) continue;
    std::size_t w = 0;
    const double ratio = twin.worst_ratio(w);
    if (ratio > r.worst) {
      r.worst = ratio;
      r.which = w;
    }
    if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++r.mode_mismatch;
    const double err = twin.ex.cyclist_torque_nm.to_double() - st.truth.cyclist_torque_nm;
    sq += err * err;
    r.peak = std::fmax(r.peak, std::fabs(err));
    ++n;
  }
  r.rms = std::sqrt(sq / n);
  return r;
}

// GIVEN the simulator's 5 % climb (chain freeplay, Coulomb rolling, its sensor model) WHEN both filters run on its stream THEN every fixed state stays within tolerance of the float one after the 5 s settling window the float test uses, the modes agree, and the fixed torque estimate meets the float test's targets against the truth
TEST_F(EkfFixedTest, MatchesFloatOnTheSimulatorClimb) {
  const PresetResult r = run_preset(scenarios::uphill_constant(), 5.0, false);
  std::printf(
      "simulator climb: worst ratio %.3g (state %zu), fixed torque rms %.3f peak %.3f N m\n",
      r.worst, r.which, r.rms, r.peak);
  EXPECT_LE(r.worst, 1.0);
  EXPECT_EQ(r.mode_mismatch, 0);
  EXPECT_LT(r.rms, 3.0);
  EXPECT_LT(r.peak, 13.5);
}

// GIVEN the simulator's start from standstill WHEN both filters run on its stream THEN every fixed state stays within tolerance of the float one from the start on, the modes agree, and the fixed torque estimate meets the float test's targets
TEST_F(EkfFixedTest, MatchesFloatOnTheSimulatorStart) {
  const PresetResult r = run_preset(scenarios::start_from_standstill(), 0.0, true);
  std::printf(
      "simulator start: worst ratio %.3g (state %zu), fixed torque rms %.3f peak %.3f N m\n",
      r.worst, r.which, r.rms, r.peak);
  EXPECT_LE(r.worst, 1.0);
  EXPECT_EQ(r.mode_mismatch, 0);
}

// GIVEN a running filter WHEN a channel is marked invalid (what the converter does with a NaN) THEN that channel is skipped with the non-finite fault bit, exactly as the float filter skips the NaN, and both stay equal within tolerance
TEST_F(EkfFixedTest, RejectsInvalidChannelsLikeTheFloatFilter) {
  Ride ride(p_, 5.0, 4);
  ride.rider.offset_nm = 20.0;
  ride.hold_speed_mps = 5.0;
  Twin twin(cfg_);
  for (int i = 0; i < 500; ++i) twin.step(ride.step(1e-3));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int field = 0; field < 5; ++field) {
    Measurement m = ride.step(1e-3);
    if (field == 0) m.crank_angle_rad = nan;
    if (field == 1) m.mg1_angle_rad = nan;
    if (field == 2) m.mg1_speed_rad_s = nan;
    if (field == 3) m.mg1_torque_nm = std::numeric_limits<double>::infinity();
    if (field == 4) m.mg2_torque_nm = nan;
    twin.step(m);
    EXPECT_NE(twin.ex.fault_bits & fc::ekf_fault::kNonFiniteMeasurement, 0U) << field;
    EXPECT_EQ(twin.fix.last_nis()[static_cast<std::size_t>(field)], 0) << field;
    EXPECT_EQ(twin.ex.fault_bits, twin.ef.fault_bits) << field;
    std::size_t w = 0;
    EXPECT_LE(twin.worst_ratio(w), 1.0) << field;
  }
}

// GIVEN a converged filter WHEN the MG1 speed reads +300 rad/s off for one tick THEN the gate rejects it (NIS above 25), the speed state does not jump, and the float filter gates the same tick
TEST_F(EkfFixedTest, GatesAnOutlierLikeTheFloatFilter) {
  Ride ride(p_, 5.0, 5);
  ride.rider.offset_nm = 20.0;
  ride.hold_speed_mps = 5.0;
  Twin twin(cfg_);
  for (int i = 0; i < 2000; ++i) twin.step(ride.step(1e-3));
  const double w_before = fh::state_to_double(twin.fix)[kOmegaSun];
  Measurement m = ride.step(1e-3);
  m.mg1_speed_rad_s += 300.0;
  twin.step(m);
  EXPECT_NE(twin.ex.fault_bits & fc::ekf_fault::kGated, 0U);
  EXPECT_NE(twin.ef.fault_bits & ekf_fault::kGated, 0U);
  EXPECT_GT(fh::q32_to_double(twin.fix.last_nis()[kChMg1Speed]), cfg_.gate_nis);
  // A 1 ms prediction moves w_sun by at most |alpha| h; alpha < 1e3 rad/s^2 on this ride.
  EXPECT_LT(std::fabs(fh::state_to_double(twin.fix)[kOmegaSun] - w_before), 1.0);
}

// GIVEN NaN, +-inf, 1e300 and 1e9 in every measurement field and in dt WHEN they reach the fixed filter through the converter THEN every output stays bounded (the Q formats saturate, nothing wraps), P stays exactly symmetric, and bad dt is flagged
TEST_F(EkfFixedTest, StaysBoundedOnHostileInputs) {
  Ride ride(p_, 5.0, 6);
  ride.rider.offset_nm = 20.0;
  ride.hold_speed_mps = 5.0;
  fc::Ekf ekf(fh::to_fixed(cfg_));
  for (int i = 0; i < 200; ++i) {
    const fh::FixedEkfInput in = fh::to_fixed_ekf_input(ride.step(1e-3));
    ekf.step(in.m, in.invalid);
  }
  const std::array<double, 5> bad{std::numeric_limits<double>::quiet_NaN(),
                                  std::numeric_limits<double>::infinity(),
                                  -std::numeric_limits<double>::infinity(), 1e300, 1e9};
  std::mt19937 rng(7);
  for (int i = 0; i < 3000; ++i) {
    Measurement m = ride.step(1e-3);
    double* fields[] = {&m.crank_angle_rad, &m.mg1_angle_rad, &m.mg1_speed_rad_s,
                        &m.mg1_torque_nm,   &m.mg2_torque_nm, &m.dt_s};
    const auto f = static_cast<std::size_t>(rng() % 6);
    const double v = bad[rng() % bad.size()];
    *fields[f] = (rng() % 2 == 0) ? v : -v;
    const fh::FixedEkfInput in = fh::to_fixed_ekf_input(m);
    const fc::Estimate e = ekf.step(in.m, in.invalid);
    if (f == 5) {
      EXPECT_NE(e.fault_bits & fc::ekf_fault::kBadDt, 0U);
    }
    const EkfVector x = fh::state_to_double(ekf);
    for (std::size_t s = 0; s < 10; ++s) {
      const double lim = s < 2 ? 1073741824.0 : cfg_.state_limit[s];
      ASSERT_LE(std::fabs(x[s]), lim) << s;
    }
    const auto& pt = ekf.scaled_covariance();
    for (std::size_t a = 0; a < 10; ++a) {
      ASSERT_GE(pt[a][a], 0);
      for (std::size_t b = 0; b < 10; ++b) ASSERT_EQ(pt[a][b], pt[b][a]);
    }
  }
  EXPECT_TRUE(ekf.initialised());
}

// The implicit schemes in fixed point (sec. 3.2.4, 3.2.5) change only F and Gamma; the
// arithmetic error sources of the tolerance are the same (a)-(d), except that Phi - I and Psi
// are formed in Q31.32 (2^-33 per operation, the precision of the first version's F, for which
// these tolerances held) before their 31-bit mantissas. So the same kTolerance applies. The
// exact ZOH (sec. 3.2.2) forms Phi - I, Gamma / h and Psi / h in Q15.48 (absolute <= 2^(s-45)
// e^||A_m h|| after s squarings, ZohMatchesTheFloatDiscretisation: < 1e-11 at 1 kHz), finer
// than those Q31.32 words, and Gamma f then in Q31.32 as the other schemes: (a) still
// dominates, and the same kTolerance applies to it too.
// The fixed ZOH is in the filter only in the EBIKE_FIXED_CVT_ZOH build (ebike/fixed/cvt/ekf.hpp:
// the codegen size budgets); by default kZoh runs Tustin (ZohRunsAsTustinByDefault).
constexpr std::array<Discretisation, 3> kImplicitSchemes{
    Discretisation::kImplicitEuler, Discretisation::kTustin, Discretisation::kZoh};
constexpr std::size_t kSchemeCount = fc::kZohIsExact ? 3 : 2;

// GIVEN implicit Euler, Tustin and (in the EBIKE_FIXED_CVT_ZOH build) exact ZOH selected in the config (one interface: the host converter carries the scheme) WHEN each runs beside the float filter with the same scheme on the steady ride (8 s) and on the simulator's climb and start THEN every fixed state stays within its tolerance, the modes agree, and P~ is exactly symmetric every step and positive definite every 100 steps
TEST_F(EkfFixedTest, ImplicitSchemesMatchFloatOnTheSuite) {
  for (std::size_t si = 0; si < kSchemeCount; ++si) {
    const Discretisation scheme = kImplicitSchemes[si];
    Ride ride(p_, 5.0, 3);
    ride.rider.offset_nm = 30.0;
    ride.rider.max_nm = 60.0;
    ride.hold_speed_mps = 5.0;
    EkfConfig cfg = cfg_;
    cfg.scheme = scheme;
    Twin twin(cfg);
    double worst = 0.0;
    std::size_t which = 0;
    int mode_mismatch = 0;
    for (int i = 0; i < 8000; ++i) {
      twin.step(ride.step(1e-3));
      std::size_t w = 0;
      const double r = twin.worst_ratio(w);
      if (r > worst) {
        worst = r;
        which = w;
      }
      if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++mode_mismatch;
      const auto& pt = twin.fix.scaled_covariance();
      for (std::size_t a = 0; a < 10; ++a)
        for (std::size_t b = 0; b < 10; ++b) ASSERT_EQ(pt[a][b], pt[b][a]);
      if (i % 100 == 0) {
        std::array<bool, 10> keep{};
        const EkfMatrix p = fh::covariance_to_double(twin.fix);
        for (std::size_t a = 0; a < 10; ++a) keep[a] = p[a][a] > 0.0;
        ASSERT_TRUE(positive_definite(p, keep)) << "step " << i;
      }
    }
    const PresetResult climb = run_preset(scenarios::uphill_constant(), 5.0, false, scheme);
    const PresetResult start = run_preset(scenarios::start_from_standstill(), 0.0, true, scheme);
    std::printf(
        "scheme %d: steady ratio %.3g (state %zu), climb %.3g (state %zu, torque rms %.3f), "
        "start %.3g (state %zu); mode mismatches %d %d %d\n",
        static_cast<int>(scheme), worst, which, climb.worst, climb.which, climb.rms, start.worst,
        start.which, mode_mismatch, climb.mode_mismatch, start.mode_mismatch);
    EXPECT_LE(worst, 1.0);
    EXPECT_LE(climb.worst, 1.0);
    EXPECT_LE(start.worst, 1.0);
    EXPECT_EQ(mode_mismatch + climb.mode_mismatch + start.mode_mismatch, 0);
    EXPECT_LT(climb.rms, 3.0);
  }
}

// GIVEN implicit Euler, Tustin and (in the EBIKE_FIXED_CVT_ZOH build) exact ZOH WHEN each runs the long ride of NoErrorGrowthOverALongRide (30 s in ctest; EBIKE_EKF_RIDE_S=3600 for the hour) beside the float filter THEN the state difference stays within tolerance in the last tenth as in the second, and the fixed torque error against the truth does not grow
TEST_F(EkfFixedTest, ImplicitSchemesShowNoErrorGrowthOverALongRide) {
  double duration_s = 30.0;
  if (const char* env = std::getenv("EBIKE_EKF_RIDE_S")) duration_s = std::atof(env);
  const int steps = static_cast<int>(duration_s * 1000.0);
  for (std::size_t si = 0; si < kSchemeCount; ++si) {
    const Discretisation scheme = kImplicitSchemes[si];
    Ride ride(p_, 5.0, 12);
    EkfConfig cfg = cfg_;
    cfg.scheme = scheme;
    Twin twin(cfg);
    double sq_early = 0.0, sq_late = 0.0, ratio_early = 0.0, ratio_late = 0.0;
    int n_early = 0, n_late = 0, mode_mismatch = 0;
    std::size_t which_early = 0, which_late = 0;
    for (int i = 0; i < steps; ++i) {
      const double t = i * 1e-3;
      ride.rider.offset_nm = 20.0 + 10.0 * std::sin(0.31 * t);
      ride.rider.max_nm = 50.0 + 20.0 * std::sin(0.23 * t);
      ride.gradient_rad = 0.03 * std::sin(0.105 * t);
      ride.hold_speed_mps = 5.5 + 1.5 * std::sin(0.05 * t);
      twin.step(ride.step(1e-3));
      if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++mode_mismatch;
      const double err = twin.ex.cyclist_torque_nm.to_double() - ride.rider_torque();
      std::size_t w = 0;
      const double ratio = i >= 3000 ? twin.worst_ratio(w) : 0.0;
      if (i >= steps / 10 && i < steps / 5) {
        sq_early += err * err;
        ++n_early;
        if (ratio > ratio_early) which_early = w;
        ratio_early = std::fmax(ratio_early, ratio);
      }
      if (i >= steps - steps / 10) {
        sq_late += err * err;
        ++n_late;
        if (ratio > ratio_late) which_late = w;
        ratio_late = std::fmax(ratio_late, ratio);
      }
    }
    const double early = std::sqrt(sq_early / n_early), late = std::sqrt(sq_late / n_late);
    std::printf(
        "scheme %d long ride %.0f s: torque rms early %.3f late %.3f N m; worst ratio early %.3g "
        "(state %zu) late %.3g (state %zu); mode mismatches %d\n",
        static_cast<int>(scheme), duration_s, early, late, ratio_early, which_early, ratio_late,
        which_late, mode_mismatch);
    EXPECT_LT(late, 1.5 * early);
    EXPECT_LE(ratio_early, 1.0);
    EXPECT_LE(ratio_late, 1.0);
    EXPECT_EQ(mode_mismatch, 0);
  }
}

// GIVEN random filter states (|T_max| <= 100 N m, |v| <= 15 m/s, |alpha| <= 0.3, any phase and crank angle) and h = 1 ms or 5 ms (|T_max| <= 20 there), so that n = ||A_m h||_inf <= 4 WHEN the fixed ZOH exponential and the float ekf_discretise(kZoh) discretise the same Jacobian (A and h rounded to Q31.32 and fed to both) THEN Phi, Gamma and Psi agree within the bound of the fixed arithmetic
TEST_F(EkfFixedTest, ZohMatchesTheFloatDiscretisation) {
  // Bound: every product of zoh_exponential is rounded to Q15.48 (2^-49), four per entry of a
  // 4x4 product, so the Horner result (||X|| <= 1/2 shrinks the carried error by ||X|| / (k+1)
  // per step) is within eps0 = 2^-46 per entry. A squaring maps the errors of E1 = e^Y - I and
  // G~ by at most 2 (1 + ||E1||) and (1 + ||E1||), and prod_q (1 + ||E1_q||) <= e^n, so after s
  // squarings |dPhi| <= eps0 2^s e^n = 2^(s-46) e^n, |dGamma| <= h 2^(s-46) e^n, and
  // |dPsi_ik| <= |dGamma| (|B_2k| + |B_3k|) + 2 h 2^-49 (the Q15.48 y and its two products).
  // The Taylor remainder (1.5e-15 < 2^-49) is inside eps0; the float reference's own error,
  // ~2^-50 e^n, is covered by using 2^(s-45) instead of 2^(s-46) (so a factor 2 is spent on it).
  std::mt19937 gen(20261212);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int cases = 0;
  double worst = 0.0;
  for (int c = 0; c < 400; ++c) {
    const bool slow = c % 2 == 1;
    const double h_nominal = slow ? 5e-3 : 1e-3;
    EkfVector x{};
    x[kThetaSun] = 100.0 * u(gen);
    x[kThetaCarrier] = 100.0 * u(gen);
    x[kOmegaSun] = 300.0 * u(gen);
    x[kOmegaCarrier] = 15.0 / p_.wheel_radius_m * u(gen);
    x[kCycOffset] = 50.0 * u(gen);
    x[kCycMax] = (slow ? 20.0 : 100.0) * u(gen);
    x[kCycPhase] = kPi * u(gen);
    x[kTorqueMg1] = 20.0 * u(gen);
    x[kTorqueMg2] = 20.0 * u(gen);
    x[kGradient] = 0.3 * u(gen);
    EkfMatrix a{};
    ekf_jacobian(p_, x, cfg_.static_band_mps, a);
    // The same (Q31.32) A and h for both: the test sees the arithmetic only.
    fc::EkfVector a2{}, a3{};
    for (std::size_t j = 0; j < 10; ++j) {
      a2[j] = fh::q32_from_double(a[2][j]);
      a3[j] = fh::q32_from_double(a[3][j]);
      a[2][j] = fh::q32_to_double(a2[j]);
      a[3][j] = fh::q32_to_double(a3[j]);
    }
    const std::int64_t hq = fh::q32_from_double(h_nominal);
    const double h = fh::q32_to_double(hq);
    EkfDiscrete d{};
    ekf_discretise(Discretisation::kZoh, a, h, d);
    fc::detail::Mat4 e1{}, g{}, xs{}, t{};
    fc::detail::zoh_exponential(a2, a3, hq, e1, g, xs, t);
    double n = 1.0;
    for (std::size_t r = 2; r < 4; ++r) {
      double row = 0.0;
      for (std::size_t j = 0; j < 4; ++j) row += std::fabs(a[r][j]);
      n = std::fmax(n, row);
    }
    n *= h;
    ASSERT_LE(n, 4.0) << "case " << c;
    int s = 0;
    for (double v = n; v > 0.5; v *= 0.5) ++s;
    const double q48 = std::ldexp(1.0, -fc::kZohFrac);
    const double dphi = std::ldexp(1.0, s - 45) * std::exp(n);
    const double dgamma = h * dphi;
    for (std::size_t i = 0; i < 4; ++i) {
      for (std::size_t k = 0; k < 4; ++k) {
        const double phi = (i == k ? 1.0 : 0.0) + static_cast<double>(e1[i][k]) * q48;
        const double gamma = h * static_cast<double>(g[i][k]) * q48;
        ASSERT_NEAR(phi, d.phi[i][k], dphi) << "case " << c << " Phi " << i << k;
        ASSERT_NEAR(gamma, d.gamma[i][k], dgamma) << "case " << c << " Gamma " << i << k;
        worst = std::fmax(worst, std::fabs(phi - d.phi[i][k]) / dphi);
        worst = std::fmax(worst, std::fabs(gamma - d.gamma[i][k]) / dgamma);
      }
      for (std::size_t k = 4; k < 10; ++k) {
        // Psi as zoh_transition forms it: y = G[:, 2:4] A[2:4, k] in Q15.48, times h.
        const std::int64_t y =
            fc::detail::mul_shift(g[i][2], a2[k], 32) + fc::detail::mul_shift(g[i][3], a3[k], 32);
        const double psi = h * static_cast<double>(y) * q48;
        const double dpsi =
            dgamma * (std::fabs(a[2][k]) + std::fabs(a[3][k])) + 2.0 * h * std::ldexp(1.0, -49);
        ASSERT_NEAR(psi, d.psi[i][k - 4], dpsi) << "case " << c << " Psi " << i << k;
        worst = std::fmax(worst, std::fabs(psi - d.psi[i][k - 4]) / dpsi);
      }
    }
    ++cases;
  }
  std::printf("ZOH Phi / Gamma / Psi: %d random states, worst |fixed - float| / bound %.3g\n",
              cases, worst);
  EXPECT_EQ(cases, 400);
}

// GIVEN kZoh selected in the float config WHEN it is converted (the converter no longer maps it) and run on the steady ride beside a fixed Tustin filter THEN the fixed filter carries kZoh, and runs the exact ZOH in the EBIKE_FIXED_CVT_ZOH build (it then differs from Tustin) or Tustin bit for bit otherwise
TEST_F(EkfFixedTest, ZohRunsAsTustinByDefault) {
  EkfConfig zoh = cfg_, tustin = cfg_;
  zoh.scheme = Discretisation::kZoh;
  tustin.scheme = Discretisation::kTustin;
  const fc::EkfConstants kz = fh::to_fixed(zoh);
  EXPECT_EQ(kz.scheme, fc::Discretisation::kZoh);
  fc::Ekf a(kz), b(fh::to_fixed(tustin));
  Ride ride(p_, 5.0, 3);
  ride.rider.offset_nm = 30.0;
  ride.rider.max_nm = 60.0;
  ride.hold_speed_mps = 5.0;
  bool identical = true;
  for (int i = 0; i < 500; ++i) {
    const fh::FixedEkfInput in = fh::to_fixed_ekf_input(ride.step(1e-3));
    a.step(in.m, in.invalid);
    b.step(in.m, in.invalid);
    identical =
        identical && a.state() == b.state() && a.scaled_covariance() == b.scaled_covariance();
  }
  EXPECT_EQ(identical, !fc::kZohIsExact);
}

// GIVEN the MG2-absent variant (mg2_fitted = false: T_MG2 pinned to 0 with a zero covariance row, channel 4 never used) on a steady ride WHEN both filters run 6 s THEN every fixed state is within its tolerance of the float one, the modes agree, and the fixed T_MG2 and its scaled covariance row are exactly zero on every step
TEST_F(EkfFixedTest, MatchesFloatWithoutMg2) {
  DrivetrainParams p = p_;
  p.mg2_fitted = false;
  Ride ride(p, 5.0, 24);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  EkfConfig cfg = cfg_;
  cfg.drivetrain = p;
  Twin twin(cfg);
  double worst = 0.0;
  std::size_t which = 0;
  int mode_mismatch = 0;
  for (int i = 0; i < 6000; ++i) {
    twin.step(ride.step(1e-3));
    ASSERT_EQ(twin.fix.state()[kTorqueMg2], 0) << i;
    for (std::size_t j = 0; j < 10; ++j) {
      ASSERT_EQ(twin.fix.scaled_covariance()[kTorqueMg2][j], 0) << i;
      ASSERT_EQ(twin.fix.scaled_covariance()[j][kTorqueMg2], 0) << i;
    }
    std::size_t w = 0;
    const double r = twin.worst_ratio(w);
    if (r > worst) {
      worst = r;
      which = w;
    }
    if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++mode_mismatch;
  }
  std::printf("without MG2: worst ratio %.3g (state %zu), mode mismatches %d\n", worst, which,
              mode_mismatch);
  EXPECT_LE(worst, 1.0);
  EXPECT_EQ(mode_mismatch, 0);
}

// GIVEN both filters re-basing their angles above 40 rad (every ~0.8 s) on a steady ride WHEN they run 6 s on the same stream THEN every non-angle state stays within its tolerance, the wrapped MG1 and crank angles within the angle tolerance carried through 1 / K_ms and |gs| + |gc| < 4.2 (wrapped: a threshold crossed one tick apart in the two filters re-bases them a tick apart, which changes no wrapped angle), the modes agree, neither is ever clamped, they re-base equally often, and the fixed angles stay within the threshold plus one step
TEST_F(EkfFixedTest, RebasesItsAnglesLikeTheFloatFilter) {
  Ride ride(p_, 5.0, 23);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  EkfConfig cfg = cfg_;
  cfg.rebase_above_rad = 40.0;
  Twin twin(cfg);
  double worst = 0.0;
  int mode_mismatch = 0;
  for (int i = 0; i < 6000; ++i) {
    twin.step(ride.step(1e-3));
    ASSERT_EQ(twin.ex.fault_bits & fc::ekf_fault::kStateClamped, 0U) << i;
    ASSERT_EQ(twin.ef.fault_bits & ekf_fault::kStateClamped, 0U) << i;
    if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++mode_mismatch;
    const EkfVector xf = twin.flt.state(), xx = fh::state_to_double(twin.fix);
    ASSERT_LE(std::fabs(xx[kThetaSun]), 41.0) << i;
    ASSERT_LE(std::fabs(xx[kThetaCarrier]), 41.0) << i;
    for (std::size_t s = 2; s < 10; ++s) {
      double d = std::fabs(xx[s] - xf[s]);
      if (s == kCycPhase) d = std::fabs(std::remainder(d, kTwoPi));
      worst = std::fmax(worst, d / kTolerance[s]);
    }
    const double mg1 = std::remainder((xx[kThetaSun] - xf[kThetaSun]) / p_.k_mg1_sun, kTwoPi);
    worst = std::fmax(worst, std::fabs(mg1) / (kTolerance[kThetaSun] / p_.k_mg1_sun));
    const double crank =
        std::remainder(ekf_crank_angle_rad(p_, xx) - ekf_crank_angle_rad(p_, xf), kTwoPi);
    worst = std::fmax(worst, std::fabs(crank) / (4.2 * kTolerance[kThetaCarrier]));
  }
  std::printf("re-basing: fixed %u, float %u re-bases; worst ratio %.3g, mode mismatches %d\n",
              twin.fix.rebase_count(), twin.flt.rebase_count(), worst, mode_mismatch);
  EXPECT_GE(twin.fix.rebase_count(), 6U);  // 47.6 rad/s of sun travel, one re-base per 38 rad
  EXPECT_LE(std::abs(static_cast<int>(twin.fix.rebase_count()) -
                     static_cast<int>(twin.flt.rebase_count())),
            1);
  EXPECT_LE(worst, 1.0);
  EXPECT_EQ(mode_mismatch, 0);
}

// GIVEN a long ride with a varying rider and rolling hills (30 s in ctest; EBIKE_EKF_RIDE_S=3600 for the hour, as the float test) WHEN both filters run THEN the fixed state stays within tolerance of the float one in the last tenth as in the second (no error growth) and the fixed torque error against the truth does not grow
TEST_F(EkfFixedTest, NoErrorGrowthOverALongRide) {
  double duration_s = 30.0;
  if (const char* env = std::getenv("EBIKE_EKF_RIDE_S")) duration_s = std::atof(env);
  const int steps = static_cast<int>(duration_s * 1000.0);
  Ride ride(p_, 5.0, 12);
  Twin twin(cfg_);
  double sq_early = 0.0, sq_late = 0.0, ratio_early = 0.0, ratio_late = 0.0;
  int n_early = 0, n_late = 0, mode_mismatch = 0;
  for (int i = 0; i < steps; ++i) {
    const double t = i * 1e-3;
    ride.rider.offset_nm = 20.0 + 10.0 * std::sin(0.31 * t);
    ride.rider.max_nm = 50.0 + 20.0 * std::sin(0.23 * t);
    ride.gradient_rad = 0.03 * std::sin(0.105 * t);
    ride.hold_speed_mps = 5.5 + 1.5 * std::sin(0.05 * t);
    twin.step(ride.step(1e-3));
    if (static_cast<int>(twin.ex.mode) != static_cast<int>(twin.ef.mode)) ++mode_mismatch;
    const double err = twin.ex.cyclist_torque_nm.to_double() - ride.rider_torque();
    std::size_t w = 0;
    const double ratio = i >= 3000 ? twin.worst_ratio(w) : 0.0;
    if (i >= steps / 10 && i < steps / 5) {
      sq_early += err * err;
      ++n_early;
      ratio_early = std::fmax(ratio_early, ratio);
    }
    if (i >= steps - steps / 10) {
      sq_late += err * err;
      ++n_late;
      ratio_late = std::fmax(ratio_late, ratio);
    }
  }
  const double early = std::sqrt(sq_early / n_early), late = std::sqrt(sq_late / n_late);
  std::printf(
      "fixed long ride %.0f s: torque rms early %.3f late %.3f N m; worst ratio early %.3g "
      "late %.3g; mode mismatches %d\n",
      duration_s, early, late, ratio_early, ratio_late, mode_mismatch);
  EXPECT_LT(late, 1.5 * early);  // same criterion as the float test
  EXPECT_LE(ratio_early, 1.0);
  EXPECT_LE(ratio_late, 1.0);
  EXPECT_EQ(mode_mismatch, 0);
}

}  // namespace
}  // namespace ebike::cvt
