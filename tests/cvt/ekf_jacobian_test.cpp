// The analytic Jacobian of the EKF's process model (ebike/cvt/ekf.hpp) against central finite
// differences of ekf_dynamics(), which itself is built on drivetrain.hpp's accelerations() and
// load_torque_nm(): so this also checks the hand-differentiated load against the lead's model.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ebike/cvt/ekf.hpp"

namespace ebike::cvt {
namespace {

class EkfJacobianTest : public ::testing::Test {
 protected:
  DrivetrainParams p_{};
  double band_ = 0.05;

  // Central difference with an absolute step d = 1e-5 on every state. Truncation error is
  // d^2/6 |f'''|: the worst third derivative is that of the sine term in the angles,
  // 8 T_max gc^3 |dalpha/dT| ~ 8 * 150 * 36 * 7.4 ~ 3e5, giving 5e-6. Round-off: the sine's
  // argument (theta_crank up to ~4000 rad) carries eps * 4000 ~ 1e-12 rad, times
  // dalpha/dtheta ~ 1e3, over 2d: 5e-5. So 1e-4 absolute + 1e-6 relative covers both and still
  // catches a wrong coefficient (the smallest structural entries are ~0.3).
  void expect_matches_fd(const EkfVector& x) const {
    EkfMatrix a{};
    EkfVector f{};
    ekf_model(p_, x, band_, f, a);
    // The filter's fused f is drivetrain.hpp's model written out: equal to ekf_dynamics() to
    // a few ulps of the largest term (the sums differ only in association order).
    const EkfVector f_ref = ekf_dynamics(p_, x, band_);
    for (std::size_t i = 0; i < kEkfStates; ++i)
      EXPECT_NEAR(f[i], f_ref[i], 1e-12 * (1.0 + std::fabs(f_ref[i])) + 1e-10) << "f_" << i;
    for (std::size_t j = 0; j < kEkfStates; ++j) {
      const double d = 1e-5;
      EkfVector xp = x, xm = x;
      xp[j] += d;
      xm[j] -= d;
      const EkfVector fp = ekf_dynamics(p_, xp, band_);
      const EkfVector fm = ekf_dynamics(p_, xm, band_);
      for (std::size_t i = 0; i < kEkfStates; ++i) {
        const double fd = (fp[i] - fm[i]) / (2.0 * d);
        EXPECT_NEAR(a[i][j], fd, 1e-4 + 1e-6 * std::fabs(fd)) << "d f_" << i << " / d x_" << j;
      }
    }
  }

  EkfVector random_state(std::mt19937& rng) const {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    EkfVector x{};
    x[kThetaSun] = 500.0 * u(rng);
    x[kThetaCarrier] = 500.0 * u(rng);
    x[kOmegaSun] = 100.0 * u(rng);
    x[kOmegaCarrier] = 30.0 * u(rng);
    x[kCycOffset] = 60.0 * u(rng);
    x[kCycMax] = 150.0 * u(rng);
    x[kCycPhase] = 3.14159 * u(rng);
    x[kTorqueMg1] = 30.0 * u(rng);
    x[kTorqueMg2] = 40.0 * u(rng);
    x[kGradient] = 0.3 * u(rng);
    // Keep clear of the static-rolling kink at |v| = band (the load is only C0 there).
    const double v = x[kOmegaCarrier] * p_.wheel_radius_m;
    if (std::fabs(std::fabs(v) - band_) < 1e-3) x[kOmegaCarrier] += 0.1;
    return x;
  }
};

// GIVEN 200 random states over the operating range WHEN the analytic Jacobian is evaluated THEN every entry matches the central finite difference
TEST_F(EkfJacobianTest, MatchesFiniteDifferencesOnRandomStates) {
  std::mt19937 rng(12345);
  for (int n = 0; n < 200; ++n) expect_matches_fd(random_state(rng));
}

// GIVEN the MG2-less variant (seed 002 sec. 4.3) WHEN differentiated THEN the same model holds with mg2_fitted = false
TEST_F(EkfJacobianTest, MatchesWithoutMg2) {
  p_.mg2_fitted = false;
  std::mt19937 rng(7);
  for (int n = 0; n < 50; ++n) expect_matches_fd(random_state(rng));
}

// GIVEN the rider-torque phase at the wrap (phi = +-pi) and crank angles at multiples of pi WHEN differentiated THEN the Jacobian is continuous and matches
TEST_F(EkfJacobianTest, MatchesAtPhaseWrap) {
  for (const double phi : {3.14159265358979, -3.14159265358979, 0.0}) {
    for (const double turns : {0.0, 0.5, 1.0, 1000.25}) {
      EkfVector x{};
      // theta_crank = turns * 2 pi with theta_sun = 0: theta_carrier = K_rc theta_crank/(1+rho).
      x[kThetaCarrier] = p_.k_ring_crank * turns * 6.283185307179586 / (1.0 + p_.rho);
      x[kOmegaCarrier] = 15.0;
      x[kCycOffset] = 10.0;
      x[kCycMax] = 80.0;
      x[kCycPhase] = phi;
      expect_matches_fd(x);
    }
  }
}

// GIVEN zero speed (inside the static-rolling band, where the load is linear in v) WHEN differentiated THEN the steep static-friction slope mg c_r / band is matched
TEST_F(EkfJacobianTest, MatchesAtZeroSpeed) {
  EkfVector x{};
  x[kCycOffset] = 20.0;
  x[kCycPhase] = -0.785;
  expect_matches_fd(x);
  EkfMatrix a{};
  ekf_jacobian(p_, x, band_, a);
  // d alpha_carrier / d w_carrier = -i22 * dL/dw: at v = 0 the only speed terms are the static
  // band slope mg c_r / band and the viscous c_v, both times r^2.
  const MassMatrix m = mass_matrix(p_);
  const double i22 = m.m11 / (m.m11 * m.m22 - m.m12 * m.m12);
  const double dl =
      (p_.mass_kg * p_.gravity_mps2 * p_.c_rolling / band_ + p_.c_rolling_viscous_ns_per_m) *
      p_.wheel_radius_m * p_.wheel_radius_m;
  EXPECT_NEAR(a[kOmegaCarrier][kOmegaCarrier], -i22 * dl, 1e-12 * i22 * dl);
}

// GIVEN a steep gradient (0.5 rad up and down) WHEN differentiated THEN the gravity/rolling partials match
TEST_F(EkfJacobianTest, MatchesOnSteepGradient) {
  for (const double g : {0.5, -0.5, 0.79}) {
    EkfVector x{};
    x[kOmegaCarrier] = 8.0;
    x[kCycOffset] = 40.0;
    x[kCycMax] = 60.0;
    x[kGradient] = g;
    expect_matches_fd(x);
  }
}

// GIVEN any state WHEN differentiated THEN the structure assumed by the discretisation holds: rows 0-1 are [0 I 0], rows 4-9 are zero
TEST_F(EkfJacobianTest, HasTheBlockStructureTheSchemesRelyOn) {
  std::mt19937 rng(99);
  for (int n = 0; n < 20; ++n) {
    EkfMatrix a{};
    ekf_jacobian(p_, random_state(rng), band_, a);
    for (std::size_t j = 0; j < kEkfStates; ++j) {
      EXPECT_EQ(a[kThetaSun][j], j == kOmegaSun ? 1.0 : 0.0);
      EXPECT_EQ(a[kThetaCarrier][j], j == kOmegaCarrier ? 1.0 : 0.0);
      for (std::size_t i = 4; i < kEkfStates; ++i) EXPECT_EQ(a[i][j], 0.0);
    }
  }
}

}  // namespace
}  // namespace ebike::cvt
