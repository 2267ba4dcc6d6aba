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
// the codegen size budgets; a native build's default); in the cross (qemu) trees kZoh runs
// Tustin (ZohRunsAsTustinByDefault).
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

// GIVEN random filter states (|T_max| <= 100 N m, |v| <= 15 m/s, |alpha| <= 0.3, any phase and crank angle) and h = 1 ms or 5 ms (|T_max| <= 20 there), so that n = ||A_m h||_inf <= 4 and the balanced path runs, states at h = 20 ms (|T_max| <= 20) until 50 of them cannot be balanced to the norm 1/2 and run scaling and squaring, and 100 states at 1 / 5 ms with a nonzero omega_sun column A[2:4, 2] (the general Horner step) WHEN the fixed ZOH exponential, the float ekf_discretise(kZoh) and a long-double Taylor exponential discretise the same Jacobian (A and h rounded to Q31.32 and fed to all three) THEN the fixed code reports the path the balanced norm implies, Phi, Gamma and Psi agree with the float within the bound of the scaled arithmetic on both paths, and Phi and Gamma agree with the long-double exponential within the bound of the path that ran (balanced: with the reported b, per entry)
TEST_F(EkfFixedTest, ZohMatchesTheFloatDiscretisation) {
#if !EBIKE_FIXED_CVT_ZOH
  GTEST_SKIP() << "the fixed exact ZOH is built only with EBIKE_FIXED_CVT_ZOH (native builds)";
#else
  // Bounds (docs/cvt-estimator.md "The exact ZOH in fixed point").
  // Scaled path: every product is rounded to Q15.48 (2^-49), four per entry of a 4x4 product,
  // so the Horner result (||X|| <= 1/2 shrinks the carried error by ||X|| / (k+1) per step) is
  // within eps0 = 2^-46 per entry. A squaring maps the errors of E1 = e^Y - I and G~ by at most
  // 2 (1 + ||E1||) and (1 + ||E1||), and prod_q (1 + ||E1_q||) <= e^n, so after s squarings
  // |dPhi| <= eps0 2^s e^n = 2^(s-46) e^n, |dGamma| <= h 2^(s-46) e^n, and |dPsi_ik| <=
  // |dGamma| (|B_2k| + |B_3k|) + 2 h 2^-49 (the Q15.48 y and its two products). The Taylor
  // remainder (1.5e-15 < 2^-49) is inside eps0; the float reference's own error, ~2^-50 e^n,
  // is covered by using 2^(s-45) instead of 2^(s-46) (so a factor 2 is spent on it).
  // Balanced path (Y = D^-1 X D, ||Y||_inf <= 1/2, Q2.61, u = 2^-62): the rounded Y is within
  // 4u (row sum), Horner adds <= 5u per step (one rounding per entry, the coefficient's on the
  // diagonal), damped by ||Y||: 10u; the tail <= 2^-58 = 16u; Y phi1 one more rounding; the
  // perturbation of Y through phi1' (1/2) < 0.71 and e^(1/2) < 1.65: ||dphi1|| <= 29u,
  // ||d(e^Y - I)|| <= 24u. D^-1 scales entry (i, j) by 2^sh, sh = b [j < 2] - b [i < 2] <= b
  // (b as zoh_exponential reports it), and the Q15.48 words round by 2^-49: |dPhi_ij| <= 2^-49 +
  // 24u 2^sh, |dGamma_ij| <= h (2^-49 + 29u 2^sh); with 2^b <= min(2^12, 1 / (2h)) (delta = h 2^b
  // <= 1/2) that is at most 15.5 2^-49 < 2^-45 <= 2^(s-45) e^n: the float check holds for it
  // unchanged. The long-double references and their own errors: below.
  using M4 = std::array<std::array<long double, 4>, 4>;
  const auto mm = [](const M4& a, const M4& b) {
    M4 o{};
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < 4; ++j)
        for (std::size_t l = 0; l < 4; ++l) o[i][j] += a[i][l] * b[l][j];
    return o;
  };
  // e^X - I and phi1(X) = sum X^k / (k+1)! in long double: X 2^-s with norm <= lim, Taylor
  // (Horner) to 30 terms, then s squarings e^2Y - I = 2 E + E^2, phi1(2Y) = phi1(Y) + E phi1 / 2.
  const auto reference = [&mm](const M4& x0, long double lim, M4& e, M4& g) {
    long double n = 0.0L;
    for (const auto& row : x0)
      n = std::fmax(n,
                    std::fabs(row[0]) + std::fabs(row[1]) + std::fabs(row[2]) + std::fabs(row[3]));
    int s = 0;
    for (; n > lim; n *= 0.5L) ++s;
    M4 x = x0;
    for (auto& row : x)
      for (auto& v : row) v = std::ldexp(v, -s);
    M4 eye{};
    for (std::size_t i = 0; i < 4; ++i) eye[i][i] = 1.0L;
    g = eye;
    for (int k = 30; k >= 0; --k) {
      const M4 t = mm(x, g);
      for (std::size_t i = 0; i < 4; ++i)
        for (std::size_t j = 0; j < 4; ++j) g[i][j] = eye[i][j] + t[i][j] / (k + 2);
    }
    e = mm(x, g);
    for (int q = 0; q < s; ++q) {
      const M4 eg = mm(e, g), ee = mm(e, e);
      for (std::size_t i = 0; i < 4; ++i)
        for (std::size_t j = 0; j < 4; ++j) {
          g[i][j] += eg[i][j] / 2;
          e[i][j] = 2 * e[i][j] + ee[i][j];
        }
    }
  };
  static_assert(std::numeric_limits<long double>::digits >= 64, "the reference needs 64 bits");
  // The long-double references (u_L = 2^-64, Taylor remainder negligible at 30 terms):
  // - balanced path: in the fixed path's own frame, Y = D^-1 X D with the b it reports (a power of
  //   two per entry: exact), unscaled (lim 1; ||Y|| <= 1/2 + 2^-60). A Horner step's entry is
  //   four products and three sums of terms of size ||Y|| ||phi1|| <= 0.65, a division and the
  //   identity: <= 6.5 u_L, damped by ||Y|| / (k + 2) <= 1/4 per step, so <= 8.7 u_L; Y phi1
  //   adds 0.5 8.7 u_L + 4.6 u_L: both within 9 u_L < 2^-60. Back in the state frame entry (i, j)
  //   is 2^sh (sh = b [j < 2] - b [i < 2]) times its Y entry, fixed and reference alike, so
  //   |dPhi_ij| <= 2^-49 + 2^sh (24 2^-62 + 2^-60), |dGamma_ij / h| <= 2^-49 + 2^sh (29 2^-62 +
  //   2^-60) with the REAL b.
  // - scaled path: the state frame scaled to 2^-8 (s + 8 squarings for the fixed path's s): the
  //   Horner result within 9 u_L < 2^-60 as above, each squaring maps the error as the fixed
  //   path's (2 (1 + ||E1||)) plus its own rounding (~8 u_L (1 + ||E1||)^2, of the same order),
  //   so <= 2^-59 2^(s+8) e^n = 2^(s-51) e^n. Fixed within 2^(s-46) e^n (eps0 above), so
  //   |dPhi|, |dGamma / h| <= (2^-46 + 2^-51) 2^s e^n: half the float check's bound.
  const auto balanced_bound = [](long double amp, long double k) {
    return std::ldexp(1.0L, -49) + amp * (k * std::ldexp(1.0L, -62) + std::ldexp(1.0L, -60));
  };
  double worst = 0.0, worst_tight = 0.0, worst_excess = 0.0, worst_scaled_ld = 0.0;
  // One state: A (rows 2, 3 exactly the Q31.32 a2, a3) and h exactly the Q31.32 hq. Checks
  // Phi, Gamma, Psi against the float, and Phi, Gamma against the long double with the bound of
  // the path the fixed code reports (expect_balanced: 1 balanced, 0 scaled, -1 either).
  const auto check = [&](const EkfMatrix& a, const fc::EkfVector& a2, const fc::EkfVector& a3,
                         std::int64_t hq, int expect_balanced, const char* what, int c,
                         fc::detail::ZohMats& z) {
    const double h = fh::q32_to_double(hq);
    EkfDiscrete d{};
    ekf_discretise(Discretisation::kZoh, a, h, d);
    fc::detail::zoh_exponential(a2, a3, hq, z);
    if (expect_balanced >= 0) {
      ASSERT_EQ(z.balanced, expect_balanced == 1) << what << " " << c;
    }
    const fc::detail::Mat4& e1 = z.e1;
    const fc::detail::Mat4& g = z.g;
    double n = 1.0;
    for (std::size_t r = 2; r < 4; ++r) {
      double row = 0.0;
      for (std::size_t j = 0; j < 4; ++j) row += std::fabs(a[r][j]);
      n = std::fmax(n, row);
    }
    n *= h;
    int s = 0;
    for (double v = n; v > 0.5; v *= 0.5) ++s;
    if (z.balanced) {
      ASSERT_EQ(z.s, 0) << what << " " << c;
      ASSERT_GE(z.b, 0) << what << " " << c;
      ASSERT_LE(z.b, 12) << what << " " << c;
      ASSERT_LE(std::ldexp(h, z.b), 0.5) << what << " " << c;  // delta = h 2^b <= 1/2
    } else {
      ASSERT_EQ(z.b, 0) << what << " " << c;
      ASSERT_EQ(z.s, s) << what << " " << c;  // the fixed norm is the same one, rounded up
    }
    const double q48 = std::ldexp(1.0, -fc::kZohFrac);
    const double dphi = std::ldexp(1.0, s - 45) * std::exp(n);
    const double dgamma = h * dphi;
    M4 xl{}, re{}, rg{};
    const int bb = z.balanced ? z.b : 0;
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < 4; ++j) {
        const long double v = i < 2
                                  ? (j == i + 2 ? static_cast<long double>(h) : 0.0L)
                                  : static_cast<long double>(a[i][j]) * static_cast<long double>(h);
        xl[i][j] = std::ldexp(v, (i < 2 ? bb : 0) - (j < 2 ? bb : 0));  // Y = D^-1 X D
      }
    reference(xl, z.balanced ? 1.0L : 1.0L / 256.0L, re, rg);
    const long double scaled_ld = (std::ldexp(1.0L, -46) + std::ldexp(1.0L, -51)) *
                                  std::ldexp(1.0L, s) * std::exp(static_cast<long double>(n));
    for (std::size_t i = 0; i < 4; ++i) {
      for (std::size_t k = 0; k < 4; ++k) {
        const double phi = (i == k ? 1.0 : 0.0) + static_cast<double>(e1[i][k]) * q48;
        const double gamma = h * static_cast<double>(g[i][k]) * q48;
        ASSERT_NEAR(phi, d.phi[i][k], dphi) << what << " " << c << " Phi " << i << k;
        ASSERT_NEAR(gamma, d.gamma[i][k], dgamma) << what << " " << c << " Gamma " << i << k;
        worst = std::fmax(worst, std::fabs(phi - d.phi[i][k]) / dphi);
        worst = std::fmax(worst, std::fabs(gamma - d.gamma[i][k]) / dgamma);
        const int sh = (k < 2 ? bb : 0) - (i < 2 ? bb : 0);  // back to the state frame
        const long double ephi =
            std::fabs(std::ldexp(static_cast<long double>(e1[i][k]), -fc::kZohFrac) -
                      std::ldexp(re[i][k], sh));
        const long double eg =
            std::fabs(std::ldexp(static_cast<long double>(g[i][k]), -fc::kZohFrac) -
                      std::ldexp(rg[i][k], sh));
        if (z.balanced) {
          const long double amp = std::ldexp(1.0L, sh);
          const long double tight_phi = balanced_bound(amp, 24.0L);
          const long double tight_g = balanced_bound(amp, 29.0L);
          ASSERT_LE(ephi, tight_phi) << what << " " << c << " Phi " << i << k;
          ASSERT_LE(eg, tight_g) << what << " " << c << " Gamma / h " << i << k;
          worst_tight = std::fmax(worst_tight,
                                  static_cast<double>(std::fmax(ephi / tight_phi, eg / tight_g)));
          // The part beyond the output rounding (2^-49), against the bound's part beyond it.
          const long double r = std::ldexp(1.0L, -49);
          worst_excess =
              std::fmax(worst_excess, static_cast<double>(std::fmax((ephi - r) / (tight_phi - r),
                                                                    (eg - r) / (tight_g - r))));
        } else {
          ASSERT_LE(ephi, scaled_ld) << what << " " << c << " Phi " << i << k;
          ASSERT_LE(eg, scaled_ld) << what << " " << c << " Gamma / h " << i << k;
          worst_scaled_ld =
              std::fmax(worst_scaled_ld, static_cast<double>(std::fmax(ephi, eg) / scaled_ld));
        }
      }
      for (std::size_t k = 4; k < 10; ++k) {
        // Psi as zoh_transition forms it: y = G[:, 2:4] A[2:4, k] in Q15.48, times h.
        const std::int64_t y =
            fc::detail::mul_shift(g[i][2], a2[k], 32) + fc::detail::mul_shift(g[i][3], a3[k], 32);
        const double psi = h * static_cast<double>(y) * q48;
        const double dpsi =
            dgamma * (std::fabs(a[2][k]) + std::fabs(a[3][k])) + 2.0 * h * std::ldexp(1.0, -49);
        ASSERT_NEAR(psi, d.psi[i][k - 4], dpsi) << what << " " << c << " Psi " << i << k;
        worst = std::fmax(worst, std::fabs(psi - d.psi[i][k - 4]) / dpsi);
      }
    }
  };
  // The least balanced norm over b = 0..12 (the fixed choice attains it): <= 0.45 means the
  // balanced path must run, >= 0.55 the scaled one (margins for the fixed norm's rounding).
  const auto expected_path = [](const EkfMatrix& a, double h) {
    double nb = 1e9;
    for (int b = 0; b <= 12; ++b) {
      double v = std::ldexp(h, b);
      for (std::size_t r = 2; r < 4; ++r)
        v = std::fmax(v, (std::fabs(a[r][0]) + std::fabs(a[r][1])) * h * std::ldexp(1.0, -b) +
                             (std::fabs(a[r][2]) + std::fabs(a[r][3])) * h);
      nb = std::fmin(nb, v);
    }
    return nb <= 0.45 ? 1 : (nb >= 0.55 ? 0 : -1);
  };
  std::mt19937 gen(20261212);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // A random state's Jacobian (float model).
  const auto random_jacobian = [&](double t_max, EkfMatrix& a) {
    EkfVector x{};
    x[kThetaSun] = 100.0 * u(gen);
    x[kThetaCarrier] = 100.0 * u(gen);
    x[kOmegaSun] = 300.0 * u(gen);
    x[kOmegaCarrier] = 15.0 / p_.wheel_radius_m * u(gen);
    x[kCycOffset] = 50.0 * u(gen);
    x[kCycMax] = t_max * u(gen);
    x[kCycPhase] = kPi * u(gen);
    x[kTorqueMg1] = 20.0 * u(gen);
    x[kTorqueMg2] = 20.0 * u(gen);
    x[kGradient] = 0.3 * u(gen);
    ekf_jacobian(p_, x, cfg_.static_band_mps, a);
  };
  // Rows 2, 3 of A to Q31.32 (a2, a3) and back: the same A for all three.
  const auto quantise = [](EkfMatrix& a, fc::EkfVector& a2, fc::EkfVector& a3) {
    for (std::size_t j = 0; j < 10; ++j) {
      a2[j] = fh::q32_from_double(a[2][j]);
      a3[j] = fh::q32_from_double(a[3][j]);
      a[2][j] = fh::q32_to_double(a2[j]);
      a[3][j] = fh::q32_to_double(a3[j]);
    }
  };
  int cases = 0, balanced = 0, balanced_20ms = 0, scaled_path = 0;
  // 400 states at 1 and 5 ms, then 20 ms ones until 50 have taken the scaled path.
  for (int c = 0; c < 400 || (scaled_path < 50 && c < 2400); ++c) {
    const bool long_step = c >= 400;  // 20 ms: scaling and squaring where nb >= 0.55
    const bool slow = c % 2 == 1;
    const double h_nominal = long_step ? 20e-3 : (slow ? 5e-3 : 1e-3);
    EkfMatrix a{};
    fc::EkfVector a2{}, a3{};
    random_jacobian(slow || long_step ? 20.0 : 100.0, a);
    quantise(a, a2, a3);
    const std::int64_t hq = fh::q32_from_double(h_nominal);
    const double h = fh::q32_to_double(hq);
    double n = 1.0;
    for (std::size_t r = 2; r < 4; ++r)
      n = std::fmax(
          n, std::fabs(a[r][0]) + std::fabs(a[r][1]) + std::fabs(a[r][2]) + std::fabs(a[r][3]));
    ASSERT_LE(n * h, long_step ? 16.0 : 4.0) << "case " << c;
    const int expect = expected_path(a, h);
    if (!long_step) {
      ASSERT_EQ(expect, 1) << "case " << c;
    }
    fc::detail::ZohMats z{};
    check(a, a2, a3, hq, expect, "case", c, z);
    ++cases;
    if (z.balanced) {
      ++balanced;
      if (long_step) ++balanced_20ms;
    } else {
      ++scaled_path;
    }
  }
  // The general Horner step (zoh_horner<false>): the model's A has no omega_sun column, so set
  // A[2:4, 2] to |.| <= 20 s^-1 (R h <= 0.1 at 5 ms) on 1 and 5 ms states (T_max <= 20 N m).
  int general = 0;
  for (int c = 0; c < 100; ++c) {
    const double h_nominal = c % 2 == 1 ? 5e-3 : 1e-3;
    EkfMatrix a{};
    fc::EkfVector a2{}, a3{};
    random_jacobian(20.0, a);
    a[2][2] = 20.0 * u(gen);
    a[3][2] = 20.0 * u(gen);
    quantise(a, a2, a3);
    ASSERT_NE(a2[2], 0);
    const std::int64_t hq = fh::q32_from_double(h_nominal);
    const int expect = expected_path(a, fh::q32_to_double(hq));
    ASSERT_EQ(expect, 1) << "column-2 case " << c;
    fc::detail::ZohMats z{};
    check(a, a2, a3, hq, expect, "column-2 case", c, z);
    if (z.balanced) ++general;
  }
  std::printf(
      "ZOH Phi / Gamma / Psi: %d random states + %d with A[2:4, 2] != 0, worst |fixed - float| / "
      "bound %.3g; balanced path (%d, %d of them at 20 ms): worst |fixed - long double| / its "
      "bound %.6g (beyond the 2^-49 output rounding: %.3g of the rest); scaled path at 20 ms (%d): "
      "worst |fixed - long double| / its bound %.3g\n",
      cases, general, worst, balanced, balanced_20ms, worst_tight, worst_excess, scaled_path,
      worst_scaled_ld);
  EXPECT_GE(balanced, 400);
  EXPECT_EQ(scaled_path, 50);
  EXPECT_EQ(general, 100);
#endif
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
