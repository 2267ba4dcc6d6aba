// The float EKF of seed 002 (ebike/cvt/ekf.hpp): discretisation schemes against their dense
// definitions, unwrapping, modes and hysteresis, safeguards, and estimation against a truth
// generated here by integrating drivetrain.hpp (RK4) with a known rider torque.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "ebike/cvt/ekf.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/math/angle.hpp"
#include "ekf_truth.hpp"

namespace ebike::cvt {
namespace {

using namespace ekf_test_support;  // NOLINT: the shared truth generator

bool all_finite(const Estimate& e) {
  return std::isfinite(e.cyclist_torque_nm) && std::isfinite(e.cyclist_offset_nm) &&
         std::isfinite(e.cyclist_max_nm) && std::isfinite(e.cyclist_phase_rad) &&
         std::isfinite(e.crank_angle_rad) && std::isfinite(e.crank_speed_rad_s) &&
         std::isfinite(e.wheel_speed_rad_s) && std::isfinite(e.bike_speed_mps) &&
         std::isfinite(e.mg1_speed_rad_s) && std::isfinite(e.gradient_rad);
}

Eigen::MatrixXd to_eigen(const EkfMatrix& m) {
  Eigen::MatrixXd r(10, 10);
  for (Eigen::Index i = 0; i < 10; ++i)
    for (Eigen::Index j = 0; j < 10; ++j)
      r(i, j) = m[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  return r;
}

// Pinned states (T_max, phi outside the sine mode, T_MG2 without MG2) have zero rows by
// design: P must be positive definite (Cholesky succeeds) on the others.
bool positive_on_unpinned(const EkfMatrix& p) {
  Eigen::MatrixXd pe = to_eigen(p);
  for (Eigen::Index r = 0; r < 10; ++r)
    if (pe(r, r) == 0.0 && pe.row(r).cwiseAbs().maxCoeff() == 0.0) pe(r, r) = 1.0;
  Eigen::LLT<Eigen::MatrixXd> llt(pe);
  return llt.info() == Eigen::Success;
}

// Dense matrix exponential by scaling and squaring with a 30-term Taylor series: an
// independent reference for the block-structured ZOH of the filter.
Eigen::MatrixXd dense_expm(const Eigen::MatrixXd& a) {
  int s = 0;
  double norm = a.cwiseAbs().rowwise().sum().maxCoeff();
  while (norm > 0.25) {
    norm *= 0.5;
    ++s;
  }
  const Eigen::MatrixXd x = a / std::pow(2.0, s);
  Eigen::MatrixXd term = Eigen::MatrixXd::Identity(a.rows(), a.cols());
  Eigen::MatrixXd e = term;
  for (int k = 1; k <= 30; ++k) {
    term = term * x / static_cast<double>(k);
    e += term;
  }
  for (int i = 0; i < s; ++i) e = e * e;
  return e;
}

class EkfTest : public ::testing::Test {
 protected:
  DrivetrainParams p_{};

  static EkfVector riding_state() {
    EkfVector x{};
    x[kThetaSun] = 12.0;
    x[kThetaCarrier] = 40.0;
    x[kOmegaSun] = -5.0;
    x[kOmegaCarrier] = 16.0;
    x[kCycOffset] = 25.0;
    x[kCycMax] = 90.0;
    x[kCycPhase] = -0.4;
    x[kTorqueMg1] = 12.0;
    x[kTorqueMg2] = 10.0;
    x[kGradient] = 0.05;
    return x;
  }
};

// GIVEN a riding state and h = 1 ms WHEN each scheme discretises the Jacobian THEN its block form equals the dense definition of sec. 3.2 (I+hA, (I-hA)^-1, Tustin, e^{Ah}) and x+ = x + Gamma f equals the augmented-exponential/linear-model step
TEST_F(EkfTest, SchemesEqualTheirDenseDefinitions) {
  const EkfVector x = riding_state();
  EkfMatrix a{};
  ekf_jacobian(p_, x, 0.05, a);
  const EkfVector f = ekf_dynamics(p_, x, 0.05);
  const Eigen::MatrixXd ae = to_eigen(a);
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(10, 10);
  Eigen::VectorXd fe(10);
  for (Eigen::Index i = 0; i < 10; ++i) fe(i) = f[static_cast<std::size_t>(i)];
  for (const double h : {1e-3, 2e-2}) {
    // Augmented exponential of sec. 3.2.2: [[A, B], [0, 0]] with B u = f(x) - A x; the state
    // increment F x + G - x equals Gamma f.
    Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(11, 11);
    aug.topLeftCorner(10, 10) = ae * h;
    Eigen::VectorXd xe(10);
    for (Eigen::Index i = 0; i < 10; ++i) xe(i) = x[static_cast<std::size_t>(i)];
    aug.topRightCorner(10, 1) = (fe - ae * xe) * h;
    const Eigen::MatrixXd ex = dense_expm(aug);
    const Eigen::MatrixXd f_zoh = ex.topLeftCorner(10, 10);
    const Eigen::VectorXd dx_zoh = f_zoh * xe + ex.topRightCorner(10, 1) - xe;
    struct Case {
      Discretisation scheme;
      Eigen::MatrixXd f;
      Eigen::VectorXd dx;
    };
    const Eigen::MatrixXd ie = (eye - h * ae).inverse();
    const Eigen::MatrixXd it = (eye - 0.5 * h * ae).inverse();
    const Case cases[] = {
        {Discretisation::kExplicitEuler, eye + h * ae, h * fe},
        {Discretisation::kImplicitEuler, ie, ie * (h * fe)},
        {Discretisation::kTustin, it * (eye + 0.5 * h * ae), it * (h * fe)},
        {Discretisation::kZoh, f_zoh, dx_zoh},
    };
    for (const Case& c : cases) {
      EkfDiscrete d{};
      ekf_discretise(c.scheme, a, h, d);
      const Eigen::MatrixXd fb = to_eigen(ekf_full_transition(d));
      // Both sides are O(10) operations on entries up to |A h| ~ 10: 1e-11 relative to the
      // largest entry is a few hundred ulps, far below any algebra error (>= h^2 |A|^2).
      const double scale = std::fmax(1.0, c.f.cwiseAbs().maxCoeff());
      // The augmented reference forms B = f - A x, whose terms |A||x| h reach 1e3 while f h is
      // ~1: its cancellation error (eps |A||x| h, amplified by the squarings) sets the bound.
      const double ax = (ae.cwiseAbs() * xe.cwiseAbs()).maxCoeff() * h;
      EXPECT_LT((fb - c.f).cwiseAbs().maxCoeff(), 1e-11 * scale)
          << "scheme " << static_cast<int>(c.scheme) << " h " << h;
      Eigen::VectorXd dx = Eigen::VectorXd::Zero(10);
      for (Eigen::Index i = 0; i < 4; ++i)
        for (Eigen::Index k = 0; k < 4; ++k)
          dx(i) += d.gamma[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)] * fe(k);
      EXPECT_LT((dx - c.dx).cwiseAbs().maxCoeff(),
                1e-11 * std::fmax(1.0, std::fmax(ax, c.dx.cwiseAbs().maxCoeff())))
          << "scheme " << static_cast<int>(c.scheme) << " h " << h;
    }
  }
}

// GIVEN a linear case (T_max = 0: the constant-torque model) WHEN h is halved THEN the one-step error against exact ZOH falls 4x for both Euler schemes (local error O(h^2)) and 8x for Tustin (O(h^3))
TEST_F(EkfTest, SchemesConvergeToZohAtTheirOrder) {
  EkfVector x = riding_state();
  x[kCycMax] = 0.0;
  EkfMatrix a{};
  ekf_jacobian(p_, x, 0.05, a);
  const auto err = [&](Discretisation s, double h) {
    EkfDiscrete zoh{}, d{};
    ekf_discretise(Discretisation::kZoh, a, h, zoh);
    ekf_discretise(s, a, h, d);
    const EkfMatrix fz = ekf_full_transition(zoh), fs = ekf_full_transition(d);
    return (to_eigen(fz) - to_eigen(fs)).cwiseAbs().maxCoeff();
  };
  for (const auto s : {Discretisation::kExplicitEuler, Discretisation::kImplicitEuler}) {
    // |A h| <= 0.03 here: the next-order term shifts the ratio by a few per cent, not 10 %.
    const double r = err(s, 2e-4) / err(s, 1e-4);
    EXPECT_NEAR(r, 4.0, 0.4) << static_cast<int>(s);
  }
  const double r = err(Discretisation::kTustin, 2e-4) / err(Discretisation::kTustin, 1e-4);
  EXPECT_NEAR(r, 8.0, 0.8);
}

// GIVEN an angle advancing 3000 turns forward then 3000 back at up to 3 rad per sample WHEN unwrapped sample by sample THEN the unwrapped angle equals the truth (sec. 5.4)
TEST_F(EkfTest, UnwrapperFollowsManyTurns) {
  AngleUnwrapper u;
  double truth = 1.0;
  u.unwrap(wrap_angle_rad(truth));
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const double step = (i < 10000 ? 1.0 : -1.0) * (0.5 + 2.5 * std::fabs(std::sin(0.01 * i)));
    truth += step;
    worst = std::fmax(worst, std::fabs(u.unwrap(wrap_angle_rad(truth)) - truth));
  }
  // Each sample adds one rounding of fmod/remainder at |angle| ~ 2e4 rad: ~4e-12 rad; 20000
  // samples random-walk to well under 1e-8.
  EXPECT_LT(worst, 1e-8);
}

// GIVEN a cruise at 5 m/s with the rider pedalling 30 + 60 (0.5 sin + 0.5) N m WHEN the filter (default explicit Euler) runs 8 s THEN the crank angle follows many turns and the torque error meets the steady-state targets
TEST_F(EkfTest, EstimatesSteadyRiderTorque) {
  Ride ride(p_, 5.0, 1);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  Ekf ekf;
  double sq = 0.0, peak = 0.0, crank_worst = 0.0;
  int n = 0;
  for (int i = 0; i < 8000; ++i) {
    const Estimate e = ekf.step(ride.step(1e-3));
    ASSERT_TRUE(all_finite(e));
    if (i >= 3000) {
      const double err = e.cyclist_torque_nm - ride.rider_torque();
      sq += err * err;
      peak = std::fmax(peak, std::fabs(err));
      ++n;
      crank_worst = std::fmax(crank_worst, std::fabs(e.crank_angle_rad - ride.crank_angle()));
      EXPECT_EQ(e.mode, EstimatorMode::kSine);
    }
  }
  const double rms = std::sqrt(sq / n);
  std::printf("steady: rms %.3f N m, peak %.3f N m, crank angle worst %.4f rad\n", rms, peak,
              crank_worst);
  // Targets: RMS within 5 % of the 60 N m mean and peak within 15 % of the 90 N m peak; the
  // crank angle within one step of the 100-step sensor (0.063 rad).
  EXPECT_LT(rms, 3.0);
  EXPECT_LT(peak, 13.5);
  EXPECT_LT(crank_worst, 0.063);
}

// Wrapped difference of two angles, in [-pi, pi].
double wrapped_diff(double a, double b) { return std::remainder(a - b, kTwoPi); }

// GIVEN two filters on the same steady ride, one re-basing its angles above 40 rad (every few tenths of a second) and one with the default 2^16 rad (never, in 6 s) WHEN both run THEN on every step the wrapped crank angle, the wrapped MG1 angle theta_sun / K_ms and the rider model's phase 2 theta_crank + phi agree, every other state and P agree, no state is clamped, and the re-based angles stay within the threshold plus one step
TEST_F(EkfTest, RebasingKeepsEveryWrappedOutput) {
  Ride ride(p_, 5.0, 21);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  EkfConfig rebasing;
  rebasing.rebase_above_rad = 40.0;
  Ekf a(rebasing), b;
  // The filters differ only by rounding: b keeps angles up to ~1000 rad (ulp 1.1e-13 rad) where a
  // keeps < 41 rad, and that rounding enters every step's innovations. The filter forgets an
  // error within its slowest time constant (~2 s = 2000 steps), so the angles may drift apart by
  // up to 2000 x 1.1e-13 = 2.3e-10 rad, x 4.2 (|gs| + |gc|) on the crank angle: 1e-9 rad. The
  // slow states see an angle error through dT_cyc/dtheta <= T_max (|gs| + |gc|) = 250 N m/rad:
  // 2.5e-8 relative to 1 + |x|; P the same through the Jacobian. 1e-7 for states and P.
  constexpr double kTol = 1e-9;
  constexpr double kTolState = 1e-7;
  double worst_angle = 0.0, worst_state = 0.0;
  for (int i = 0; i < 6000; ++i) {
    const Measurement m = ride.step(1e-3);
    const Estimate ea = a.step(m), eb = b.step(m);
    ASSERT_EQ(ea.fault_bits & ekf_fault::kStateClamped, 0U) << i;
    ASSERT_EQ(ea.fault_bits, eb.fault_bits) << i;
    ASSERT_EQ(ea.valid, eb.valid) << i;
    const EkfVector& xa = a.state();
    const EkfVector& xb = b.state();
    const double crank_a = ekf_crank_angle_rad(p_, xa), crank_b = ekf_crank_angle_rad(p_, xb);
    worst_angle =
        std::fmax(worst_angle, std::fabs(wrapped_diff(ea.crank_angle_rad, eb.crank_angle_rad)));
    worst_angle = std::fmax(worst_angle, std::fabs(wrapped_diff(xa[kThetaSun] / p_.k_mg1_sun,
                                                                xb[kThetaSun] / p_.k_mg1_sun)));
    worst_angle = std::fmax(worst_angle, std::fabs(wrapped_diff(2.0 * crank_a + xa[kCycPhase],
                                                                2.0 * crank_b + xb[kCycPhase])));
    for (std::size_t s = 2; s < kEkfStates; ++s)
      worst_state = std::fmax(worst_state, std::fabs(xa[s] - xb[s]) / (1.0 + std::fabs(xb[s])));
    for (std::size_t r = 0; r < kEkfStates; ++r)
      for (std::size_t c = 0; c < kEkfStates; ++c)
        worst_state =
            std::fmax(worst_state, std::fabs(a.covariance()[r][c] - b.covariance()[r][c]) /
                                       (1e-6 + std::fabs(b.covariance()[r][c])));
    // After a step the angles are at most the threshold plus one tick's travel (< 1 rad).
    ASSERT_LE(std::fabs(xa[kThetaSun]), 41.0) << i;
    ASSERT_LE(std::fabs(xa[kThetaCarrier]), 41.0) << i;
    EXPECT_NEAR(ea.cyclist_torque_nm, eb.cyclist_torque_nm, kTolState * 100.0) << i;
  }
  std::printf(
      "re-basing: %u re-bases, worst wrapped angle difference %.3g rad, worst state/P %.3g\n",
      a.rebase_count(), worst_angle, worst_state);
  // The sun turns at ((1 + rho) w_c - K_rc w_crank) / rho = 47.6 rad/s at 5 m/s and 70 rpm, and
  // a re-base leaves it within one MG1 turn (2 pi K_ms = 1.7 rad): one per 38 rad, >= 6 in 6 s.
  EXPECT_GE(a.rebase_count(), 6U);
  EXPECT_EQ(b.rebase_count(), 0U);
  EXPECT_LT(worst_angle, kTol);
  EXPECT_LT(worst_state, kTolState);
}

// GIVEN a converged filter whose angles are moved by whole MG1 and crank turns to just below the 1e9 rad state limit (38 days at 300 rad/s), beside the same filter at its own angles WHEN both step on the same measurements THEN the far one re-bases on its first step, is never clamped, and its wrapped outputs and other states equal the near one's (within the rounding of a 1e9 rad double, ulp 1.2e-7 rad)
TEST_F(EkfTest, RebasingKeepsTheAnglesOffTheirLimit) {
  Ride ride(p_, 5.0, 22);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  Ekf near;
  for (int i = 0; i < 3000; ++i) near.step(ride.step(1e-3));
  Ekf far = near;
  EkfVector x = near.state();
  const double n_m = 5.8e8, n_k = 3.7e8;  // whole MG1 and crank turns
  const double d_sun = kTwoPi * n_m * p_.k_mg1_sun;
  x[kThetaSun] += d_sun;
  x[kThetaCarrier] += (kTwoPi * n_k * p_.k_ring_crank + p_.rho * d_sun) / (1.0 + p_.rho);
  ASSERT_GT(x[kThetaSun], 0.9e9);
  ASSERT_GT(x[kThetaCarrier], 0.9e9);
  ASSERT_LT(std::fmax(x[kThetaSun], x[kThetaCarrier]), 0.999e9);
  far.set_state(x, near.covariance(), near.mode());
  near.set_state(near.state(), near.covariance(), near.mode());
  // Rounding at 1e9 rad: the shift and the re-base are exact to ulp(1e9) = 1.2e-7 rad per angle
  // (|gs| + |gc| < 4.2 of it on the crank angle: 5e-7), and the far filter's first crank
  // prediction h(x) ~ 2.5e9 rad carries ulp 4.8e-7 into its first innovation: ~1e-6 rad on the
  // crank and MG1 angles on the re-basing step itself, 4e-6 rad (and 4e-6 x 100 N m on the
  // torque). That one-off innovation error then moves the speeds through the gains and is
  // integrated into the weakly observed angles until the filter forgets it (seconds); the
  // claim afterwards is only that nothing visible changes: 1 % of the crank sensor's step.
  constexpr double kTol = 4e-6;
  constexpr double kTolAfter = 0.01 * kTwoPi / 100.0;
  double worst = 0.0, first = 0.0;
  for (int i = 0; i < 500; ++i) {
    const Measurement m = ride.step(1e-3);
    const Estimate ef = far.step(m), en = near.step(m);
    ASSERT_EQ(ef.fault_bits & ekf_fault::kStateClamped, 0U) << i;
    ASSERT_EQ(ef.valid, en.valid) << i;
    const double d1 = std::fabs(wrapped_diff(ef.crank_angle_rad, en.crank_angle_rad));
    const double d2 = std::fabs(wrapped_diff(far.state()[kThetaSun] / p_.k_mg1_sun,
                                             near.state()[kThetaSun] / p_.k_mg1_sun));
    const double d3 = std::fabs(ef.cyclist_torque_nm - en.cyclist_torque_nm) / 100.0;
    if (i == 0) first = std::fmax(d1, std::fmax(d2, d3));
    worst = std::fmax(worst, std::fmax(d1, std::fmax(d2, d3)));
    ASSERT_LT(std::fabs(far.state()[kThetaSun]), 1e3) << i;
  }
  std::printf(
      "re-basing near the limit: %u re-bases, difference %.3g on the re-basing step, "
      "worst %.3g over 0.5 s\n",
      far.rebase_count(), first, worst);
  EXPECT_EQ(far.rebase_count(), 1U);
  EXPECT_TRUE(far.step(ride.step(1e-3)).valid);
  EXPECT_LT(first, kTol);
  EXPECT_LT(worst, kTolAfter);
}

// GIVEN a rider at 60 N m mean who stops pedalling (torque to zero in 10 ms) at speed WHEN the filter runs THEN the estimate falls below 10 N m within 150 ms and the mode leaves sine (sec. 5.3)
TEST_F(EkfTest, FollowsTheRiderStopping) {
  Ride ride(p_, 6.0, 2);
  ride.hold_speed_mps = 6.0;
  ride.rider = {30.0, 60.0, -0.5};
  Ekf ekf;
  for (int i = 0; i < 4000; ++i) ekf.step(ride.step(1e-3));
  ASSERT_EQ(ekf.mode(), EstimatorMode::kSine);
  double t_below = -1.0, peak_after = 0.0;
  for (int i = 0; i < 1500; ++i) {
    const double f = std::fmax(0.0, 1.0 - i / 10.0);
    ride.rider = {30.0 * f, 60.0 * f, -0.5};
    const Estimate e = ekf.step(ride.step(1e-3));
    if (t_below < 0.0 && std::fabs(e.cyclist_torque_nm) < 10.0) t_below = i * 1e-3;
    if (i >= 500) peak_after = std::fmax(peak_after, std::fabs(e.cyclist_torque_nm));
  }
  std::printf("transient: below 10 N m after %.3f s, peak after 0.5 s %.3f N m\n", t_below,
              peak_after);
  // The controlled freewheel needs the drop within a fraction of the 200 ms mechanical one.
  EXPECT_GE(t_below, 0.0);
  EXPECT_LT(t_below, 0.15);
  EXPECT_LT(peak_after, 5.0);
  EXPECT_EQ(ekf.mode(), EstimatorMode::kConstantTorque);
}

// GIVEN a steady climb of 0.05 rad (5 %) WHEN the filter runs 15 s THEN the equivalent gradient converges within 0.01 rad (the static model error: 0.01 rad is 9.8 N m at the wheel)
TEST_F(EkfTest, EstimatesGradientOnAHill) {
  Ride ride(p_, 4.0, 3);
  ride.gradient_rad = 0.05;
  ride.rider = {40.0, 60.0, -0.5};
  ride.mg2_nm = 15.0;
  Ekf ekf;
  double worst = 0.0;
  for (int i = 0; i < 15000; ++i) {
    const Estimate e = ekf.step(ride.step(1e-3));
    if (i >= 10000) worst = std::fmax(worst, std::fabs(e.gradient_rad - 0.05));
  }
  std::printf("hill: worst gradient error %.4f rad\n", worst);
  EXPECT_LT(worst, 0.01);
}

// GIVEN each of the four schemes WHEN the filter runs the steady ride at 1 kHz THEN every one is stable and meets the same torque target
TEST_F(EkfTest, EverySchemeIsStableAt1kHz) {
  for (const auto s : {Discretisation::kZoh, Discretisation::kExplicitEuler,
                       Discretisation::kImplicitEuler, Discretisation::kTustin}) {
    Ride ride(p_, 5.0, 4);
    ride.hold_speed_mps = 5.0;
    ride.rider = {30.0, 60.0, -0.5};
    EkfConfig cfg;
    cfg.scheme = s;
    Ekf ekf(cfg);
    double sq = 0.0;
    int n = 0;
    for (int i = 0; i < 5000; ++i) {
      const Estimate e = ekf.step(ride.step(1e-3));
      if (i >= 3000) {
        const double err = e.cyclist_torque_nm - ride.rider_torque();
        sq += err * err;
        ++n;
      }
    }
    EXPECT_LT(std::sqrt(sq / n), 3.0) << static_cast<int>(s);
    EXPECT_EQ(ekf.latched_faults() & ekf_fault::kFilterReset, 0U);
  }
}

// GIVEN a bike at rest, then riding off, then the torque dropping to 25 and 15 N m mean WHEN the filter runs THEN the modes go standstill -> constant -> sine, stay sine at 25 N m (hysteresis 20/30) and return to constant at 15 N m
TEST_F(EkfTest, ModesFollowTheStateMachineWithHysteresis) {
  Ride ride(p_, 0.0, 5);
  ride.cadence_rad_s = 0.0;
  ride.rider = {0.0, 0.0, -0.5};
  Ekf ekf;
  for (int i = 0; i < 1000; ++i) ekf.step(ride.step(1e-3));
  EXPECT_EQ(ekf.mode(), EstimatorMode::kStandstill);
  // Standstill: T_max = 0 and phi = -45 deg pinned, their covariance zero.
  EXPECT_EQ(ekf.state()[kCycMax], 0.0);
  EXPECT_NEAR(ekf.state()[kCycPhase], -kPi / 4.0, 1e-15);
  EXPECT_EQ(ekf.covariance()[kCycMax][kCycMax], 0.0);
  // No torque on the pedals: the offset, the one rider state estimated, stays near zero
  // (3 N m: the MG1 torque noise 0.03 N m maps to 0.14 N m at the crank; the rest is margin).
  EXPECT_NEAR(ekf.state()[kCycOffset], 0.0, 3.0);
  // Ride off: 50 N m mean at 70 rpm.
  ride.cadence_rad_s = 7.33;
  ride.hold_speed_mps = 5.0;
  ride.rider = {20.0, 60.0, -0.5};
  bool saw_constant = false;
  for (int i = 0; i < 8000; ++i) {
    ekf.step(ride.step(1e-3));
    saw_constant |= ekf.mode() == EstimatorMode::kConstantTorque;
  }
  EXPECT_TRUE(saw_constant);
  EXPECT_EQ(ekf.mode(), EstimatorMode::kSine);
  ride.rider = {5.0, 40.0, -0.5};  // mean 25 N m: inside the hysteresis band
  for (int i = 0; i < 3000; ++i) {
    ekf.step(ride.step(1e-3));
    EXPECT_EQ(ekf.mode(), EstimatorMode::kSine) << i;
  }
  ride.rider = {0.0, 30.0, -0.5};  // mean 15 N m
  for (int i = 0; i < 3000; ++i) ekf.step(ride.step(1e-3));
  EXPECT_EQ(ekf.mode(), EstimatorMode::kConstantTorque);
}

// GIVEN a ride WHEN every step runs THEN P is exactly symmetric after each step and positive definite (Cholesky) every 100 steps
TEST_F(EkfTest, CovarianceStaysSymmetricAndPositive) {
  Ride ride(p_, 5.0, 6);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  EkfConfig cfg;
  cfg.scheme = Discretisation::kZoh;
  Ekf ekf(cfg);
  for (int i = 0; i < 4000; ++i) {
    ekf.step(ride.step(1e-3));
    const EkfMatrix& p = ekf.covariance();
    for (std::size_t r = 0; r < kEkfStates; ++r)
      for (std::size_t c = 0; c < kEkfStates; ++c) ASSERT_EQ(p[r][c], p[c][r]);
    if (i % 100 == 0) {
      EXPECT_TRUE(positive_on_unpinned(p)) << i;
    }
  }
}

// GIVEN a covariance far above the band WHEN one step runs THEN the variances are clamped to the documented maximum, the fault bit is raised and P stays positive
TEST_F(EkfTest, ClampsVariancesToTheBand) {
  Ekf ekf;
  EkfMatrix p{};
  // 1e8 is above every band maximum but leaves the update well conditioned (round-off
  // 1e8 * eps = 1e-8 against posterior variances >= 1e-4).
  for (std::size_t i = 0; i < kEkfStates; ++i) p[i][i] = 1e8;
  p[kCycOffset][kCycMax] = p[kCycMax][kCycOffset] = 0.5e8;
  ekf.set_state(riding_state(), p, EstimatorMode::kSine);
  Ride ride(p_, 5.6, 7);
  const Estimate e = ekf.step(ride.step(1e-3));
  EXPECT_NE(e.fault_bits & ekf_fault::kVarianceClamped, 0U);
  const EkfConfig& c = ekf.config();
  for (std::size_t i = 0; i < kEkfStates; ++i) EXPECT_LE(ekf.covariance()[i][i], c.variance_max[i]);
  EXPECT_TRUE(positive_on_unpinned(ekf.covariance()));
}

// GIVEN a converged filter WHEN one MG1 speed sample is an outlier (+300 rad/s) THEN the gate rejects it (fault bit) and the speed estimate moves by less than the noise
TEST_F(EkfTest, GatingRejectsAnOutlier) {
  Ride ride(p_, 5.0, 8);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  Ekf ekf;
  for (int i = 0; i < 3000; ++i) ekf.step(ride.step(1e-3));
  const double before = ekf.state()[kOmegaSun];
  Measurement m = ride.step(1e-3);
  m.mg1_speed_rad_s += 300.0;
  const Estimate e = ekf.step(m);
  EXPECT_NE(e.fault_bits & ekf_fault::kGated, 0U);
  EXPECT_GT(ekf.last_nis()[kChMg1Speed], ekf.config().gate_nis);
  // One tick of dynamics (|alpha_sun| < 300 rad/s^2 -> 0.3 rad/s) plus the accepted channels.
  EXPECT_LT(std::fabs(ekf.state()[kOmegaSun] - before), 0.5);
}

// GIVEN NaN, inf and huge values in every measurement field and in dt WHEN the filter steps THEN the channels are skipped with fault bits and every output stays finite and bounded
TEST_F(EkfTest, RejectsNonFiniteAndHugeInputs) {
  Ride ride(p_, 5.0, 9);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  Ekf ekf;
  for (int i = 0; i < 1000; ++i) ekf.step(ride.step(1e-3));
  const double nan = std::nan("");
  const double inf = HUGE_VAL;
  const double bad[] = {nan, inf, -inf, 1e300, -1e300, 1e9};
  for (int i = 0; i < 3000; ++i) {
    Measurement m = ride.step(1e-3);
    const double v = bad[static_cast<std::size_t>(i) % 6];
    switch ((i / 6) % 6) {
      case 0:
        m.crank_angle_rad = v;
        break;
      case 1:
        m.mg1_angle_rad = v;
        break;
      case 2:
        m.mg1_speed_rad_s = v;
        break;
      case 3:
        m.mg1_torque_nm = v;
        break;
      case 4:
        m.mg2_torque_nm = v;
        break;
      default:
        m.dt_s = v;
        break;
    }
    const Estimate e = ekf.step(m);
    ASSERT_TRUE(all_finite(e)) << i;
    ASSERT_LE(std::fabs(e.cyclist_torque_nm), 2000.0);
    ASSERT_LE(std::fabs(e.bike_speed_mps), 200.0 * p_.wheel_radius_m);
    if (!std::isfinite(v)) {
      EXPECT_NE(e.fault_bits & (ekf_fault::kNonFiniteMeasurement | ekf_fault::kBadDt), 0U);
    }
  }
  // The good channels kept it on track: back to a clean stream, it is still estimating.
  for (int i = 0; i < 3000; ++i) ekf.step(ride.step(1e-3));
  EXPECT_NEAR(ekf.state()[kOmegaCarrier], ride.carrier_speed(), 0.2);
}

// GIVEN the MG2-less variant (sec. 4.3) WHEN riding THEN T_MG2 stays exactly zero with a zero covariance row, and the rider torque is still estimated
TEST_F(EkfTest, Mg2AbsentVariantPinsItsState) {
  DrivetrainParams p = p_;
  p.mg2_fitted = false;
  Ride ride(p, 5.0, 11);
  ride.hold_speed_mps = 5.0;
  ride.rider = {30.0, 60.0, -0.5};
  EkfConfig cfg;
  cfg.drivetrain = p;
  Ekf ekf(cfg);
  double sq = 0.0;
  int n = 0;
  for (int i = 0; i < 6000; ++i) {
    const Estimate e = ekf.step(ride.step(1e-3));
    ASSERT_EQ(ekf.state()[kTorqueMg2], 0.0);
    for (std::size_t j = 0; j < kEkfStates; ++j) ASSERT_EQ(ekf.covariance()[kTorqueMg2][j], 0.0);
    if (i >= 3000) {
      const double err = e.cyclist_torque_nm - ride.rider_torque();
      sq += err * err;
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(sq / n), 3.0);
}

// GIVEN a long ride with a varying rider and rolling hills (30 s in ctest; EBIKE_EKF_RIDE_S=3600 for the hour) WHEN the filter runs THEN the torque error of the last tenth is no worse than that of the second tenth (no error growth), the crank angle (wrapped: the hour re-bases whole turns) stays within one sensor step
TEST_F(EkfTest, NoErrorGrowthOverALongRide) {
  double duration_s = 30.0;
  if (const char* env = std::getenv("EBIKE_EKF_RIDE_S")) duration_s = std::atof(env);
  const int steps = static_cast<int>(duration_s * 1000.0);
  Ride ride(p_, 5.0, 12);
  Ekf ekf;
  double sq_early = 0.0, sq_late = 0.0, crank_worst = 0.0;
  int n_early = 0, n_late = 0;
  for (int i = 0; i < steps; ++i) {
    const double t = i * 1e-3;
    // Rider 40..80 N m mean over a 20 s cycle, hills +-0.03 rad over 60 s, 4..7 m/s.
    ride.rider = {20.0 + 10.0 * std::sin(0.31 * t), 50.0 + 20.0 * std::sin(0.23 * t), -0.5};
    ride.gradient_rad = 0.03 * std::sin(0.105 * t);
    ride.hold_speed_mps = 5.5 + 1.5 * std::sin(0.05 * t);
    const Estimate e = ekf.step(ride.step(1e-3));
    ASSERT_TRUE(all_finite(e));
    const double err = e.cyclist_torque_nm - ride.rider_torque();
    if (i >= steps / 10 && i < steps / 5) {
      sq_early += err * err;
      ++n_early;
    }
    if (i >= steps - steps / 10) {
      sq_late += err * err;
      ++n_late;
    }
    // Wrapped: above rebase_above_rad (an hour's ride passes it) the filter re-bases whole turns
    // out of its angles, which moves the unwrapped crank angle by whole turns and no wrapped one.
    if (i >= 3000)
      crank_worst = std::fmax(
          crank_worst,
          std::fabs(math::wrap_angle_rad(e.crank_angle_rad - ride.crank_angle() + kPi) - kPi));
  }
  const double early = std::sqrt(sq_early / n_early), late = std::sqrt(sq_late / n_late);
  std::printf(
      "long ride %.0f s: rms early %.3f late %.3f N m, crank worst %.4f rad, %u re-basings\n",
      duration_s, early, late, crank_worst, ekf.rebase_count());
  // Both windows see the same rider and hill cycles: sampling scatter of an RMS over >= 3000
  // samples of a correlated error is ~20 %, so growth is flagged above 1.5x.
  EXPECT_LT(late, 1.5 * early);
  EXPECT_LT(crank_worst, 0.063);
  EXPECT_EQ(ekf.latched_faults() & ekf_fault::kFilterReset, 0U);
}

// GIVEN the other engineer's simulator (ebike/cvt/simulator.hpp: chain freeplay, Coulomb rolling, sensor model) on its 5 % climb, MG1 commanded from the estimate to hold 70 rpm WHEN the filter runs 20 s THEN the rider torque and the gradient meet the same targets against the simulator's truth
TEST_F(EkfTest, EstimatesAgainstTheSimulatorOnTheClimb) {
  const Scenario sc = scenarios::uphill_constant();
  Simulator sim(sc);
  EkfConfig cfg;
  cfg.drivetrain = sc.drivetrain;
  cfg.static_band_mps = 0.05;
  Ekf ekf(cfg);
  Estimate e = ekf.step(sim.initial_measurement());
  double sq = 0.0, peak = 0.0, grad_worst = 0.0;
  int n = 0;
  const DrivetrainParams& p = sc.drivetrain;
  while (!sim.finished()) {
    Command c;
    // Willis: the MG1 speed that turns the crank at 70 rpm at the estimated wheel speed.
    const double wheel = e.valid ? e.wheel_speed_rad_s : sim.truth().wheel_speed_rad_s;
    c.mg1_speed_target_rad_s =
        ((1.0 + p.rho) * wheel - p.k_ring_crank * 70.0 * kTwoPi / 60.0) / (p.rho * p.k_mg1_sun);
    const SimStep st = sim.step(c);
    e = ekf.step(st.measurement);
    ASSERT_TRUE(all_finite(e));
    if (st.truth.time_s >= 5.0) {
      const double err = e.cyclist_torque_nm - st.truth.cyclist_torque_nm;
      sq += err * err;
      peak = std::fmax(peak, std::fabs(err));
      ++n;
      grad_worst = std::fmax(grad_worst, std::fabs(e.gradient_rad - st.truth.gradient_rad));
    }
  }
  const double rms = std::sqrt(sq / n);
  std::printf("simulator climb: torque rms %.3f peak %.3f N m, gradient worst %.4f rad\n", rms,
              peak, grad_worst);
  // The rider's mean here is 12 N m and peak ~20 N m: targets 5 % / 15 % of a 60 N m class
  // rider would be meaningless, so the absolute ones of the steady test apply.
  EXPECT_LT(rms, 3.0);
  EXPECT_LT(peak, 13.5);
  EXPECT_LT(grad_worst, 0.01);
}

// GIVEN the simulator's start from standstill (Deruyter shape, 30 N m peak, from rest) WHEN the filter runs the 15 s THEN the transient torque error from the first pedal stroke on stays within the targets and the filter never faults
TEST_F(EkfTest, EstimatesAgainstTheSimulatorFromStandstill) {
  const Scenario sc = scenarios::start_from_standstill();
  Simulator sim(sc);
  EkfConfig cfg;
  cfg.drivetrain = sc.drivetrain;
  Ekf ekf(cfg);
  Estimate e = ekf.step(sim.initial_measurement());
  double sq = 0.0, peak = 0.0;
  int n = 0;
  const DrivetrainParams& p = sc.drivetrain;
  while (!sim.finished()) {
    Command c;
    // Cadence follows speed up to 70 rpm (a minimal stand-in for the control law).
    const double wheel = e.wheel_speed_rad_s;
    const double cadence = std::fmin(70.0 * kTwoPi / 60.0, 2.0 * std::fmax(0.0, wheel) + 1.0);
    c.mg1_speed_target_rad_s =
        ((1.0 + p.rho) * wheel - p.k_ring_crank * cadence) / (p.rho * p.k_mg1_sun);
    const SimStep st = sim.step(c);
    e = ekf.step(st.measurement);
    ASSERT_TRUE(all_finite(e));
    if (st.truth.time_s >= 1.0) {
      const double err = e.cyclist_torque_nm - st.truth.cyclist_torque_nm;
      sq += err * err;
      peak = std::fmax(peak, std::fabs(err));
      ++n;
    }
  }
  const double rms = std::sqrt(sq / n);
  std::printf("simulator start: torque rms %.3f peak %.3f N m, end speed %.2f m/s\n", rms, peak,
              sim.truth().bike_speed_mps);
  EXPECT_LT(rms, 3.0);
  EXPECT_LT(peak, 13.5);
  EXPECT_EQ(ekf.latched_faults() & ekf_fault::kFilterReset, 0U);
}

// GIVEN the simulator cruising at 20 km/h (stop_pedalling_at_speed: the rider stops at 2 s) with
// MG1 commanded from the TRUTH for 70 rpm (so only the filter is judged) WHEN the filter starts
// cold (wheel speed unknown, seeded 0) THEN from 0.3 s on its wheel speed stays within 5 rpm /
// 3.32 of the truth: the law turns a wheel-speed error into a crank-speed error
// (1 + rho) / K_rc = 3.32 times as large, and 5 rpm is the acceptance's "at rest" (issue 5; with
// the seed's angle noise 1 rad^2/s the crank ended 9 rad/s off). The crank-speed estimate is
// printed only: the chain freeplay lets the true crank leave the ring kinematics the filter models
TEST_F(EkfTest, FollowsTheWheelFromAColdStartAtSpeed) {
  const Scenario sc = scenarios::stop_pedalling_at_speed();
  Simulator sim(sc);
  EkfConfig cfg;
  cfg.drivetrain = sc.drivetrain;
  Ekf ekf(cfg);
  Estimate e = ekf.step(sim.initial_measurement());
  const DrivetrainParams& p = sc.drivetrain;
  const double rest = 5.0 * kTwoPi / 60.0;
  const double crank_wheel = (1.0 + p.rho) / p.k_ring_crank;
  double crank_worst = 0.0, wheel_worst = 0.0;
  while (!sim.finished()) {
    Command c;
    c.mg1_speed_target_rad_s =
        ((1.0 + p.rho) * sim.truth().wheel_speed_rad_s - p.k_ring_crank * 70.0 * kTwoPi / 60.0) /
        (p.rho * p.k_mg1_sun);
    const SimStep st = sim.step(c);
    e = ekf.step(st.measurement);
    ASSERT_TRUE(all_finite(e));
    if (st.truth.time_s >= 0.3) {
      crank_worst =
          std::fmax(crank_worst, std::fabs(e.crank_speed_rad_s - st.truth.crank_speed_rad_s));
      wheel_worst =
          std::fmax(wheel_worst, std::fabs(e.wheel_speed_rad_s - st.truth.wheel_speed_rad_s));
    }
  }
  std::printf("cold start at speed: worst crank speed error %.3f rad/s, wheel %.4f rad/s\n",
              crank_worst, wheel_worst);
  EXPECT_LT(wheel_worst, rest / crank_wheel);
}

}  // namespace
}  // namespace ebike::cvt
