// The EKF tests' truth generator, shared by ekf_test.cpp (float filter) and ekf_fixed_test.cpp
// (fixed vs float): drivetrain.hpp integrated with RK4, MG1 on a PI speed loop holding a
// cadence, MG2 a torque or holding a speed, the rider in the filter's own shape with known
// (T_off, T_max, phi), the sensors quantised and noisy as in seed 002 sec. 5.1.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/sensors.hpp"
#include "ebike/cvt/signals.hpp"
#include "ebike/sim/rider.hpp"

namespace ebike::cvt::ekf_test_support {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

using sim::wrap_angle_rad;

// The rider: the filter's own shape with time-varying parameters, so that the truth's
// (T_off, T_max, phi) are known exactly.
struct RiderTruth {
  double offset_nm = 0.0;
  double max_nm = 0.0;
  double phase_rad = -0.5;
};

// Truth: drivetrain.hpp integrated with RK4 (10 substeps per tick), MG1 on a PI speed loop
// that holds a cadence target (seed 002 sec. 3.3: MG1 speed-controlled), MG2 a torque.
class Ride {
 public:
  explicit Ride(DrivetrainParams p, double speed_mps, std::uint32_t seed) : p_(p), rng_(seed) {
    wc_ = speed_mps / p_.wheel_radius_m;
    ws_ = sun_for_cadence(cadence_rad_s);
  }

  double cadence_rad_s = 7.33;  // 70 rpm
  double gradient_rad = 0.0;
  double mg2_nm = 0.0;
  RiderTruth rider;
  bool noise = true;
  // > 0: MG2 holds this speed (feed-forward of the load and the rider's mean torque plus a
  // proportional term), so long rides stay at a realistic speed; MG2's torque is measured.
  double hold_speed_mps = 0.0;

  double sun_for_cadence(double cadence) const {
    return ((1.0 + p_.rho) * wc_ - p_.k_ring_crank * cadence) / p_.rho;
  }
  double crank_angle() const { return ((1.0 + p_.rho) * tc_ - p_.rho * ts_) / p_.k_ring_crank; }
  double rider_torque() const {
    return rider.offset_nm +
           rider.max_nm * (0.5 * std::sin(2.0 * crank_angle() + rider.phase_rad) + 0.5);
  }
  double speed_mps() const { return wc_ * p_.wheel_radius_m; }
  double mg1_torque() const { return tmg1_; }

  Measurement step(double dt) {
    // MG1 PI speed loop at the MG1 shaft, torque-limited to 40 N m.
    const double target = sun_for_cadence(cadence_rad_s) / p_.k_mg1_sun;
    const double err = target - ws_ / p_.k_mg1_sun;
    integ_ += err * dt;
    tmg1_ = std::fmax(-40.0, std::fmin(40.0, 0.8 * err + 20.0 * integ_));
    if (hold_speed_mps > 0.0) {
      const double mean = rider.offset_nm + 0.5 * rider.max_nm;
      mg2_nm = load_torque_nm(p_, speed_mps(), gradient_rad) -
               (1.0 + p_.rho) / p_.k_ring_crank * mean + 200.0 * (hold_speed_mps - speed_mps());
      mg2_nm = std::fmax(-300.0, std::fmin(300.0, mg2_nm));
    }
    const int n = 10;
    const double h = dt / n;
    for (int i = 0; i < n; ++i) rk4(h);
    Measurement m;
    m.dt_s = dt;
    m.crank_angle_rad = quantise_angle(crank_angle(), 100);  // the plant's sensor model
    m.mg1_angle_rad = quantise_angle(ts_ / p_.k_mg1_sun, 48);
    m.mg1_speed_rad_s = ws_ / p_.k_mg1_sun + (noise ? 0.316 * g_(rng_) : 0.0);
    m.mg1_torque_nm = tmg1_ + (noise ? 0.0316 * g_(rng_) : 0.0);
    m.mg2_torque_nm = mg2_nm + (noise ? 0.0316 * g_(rng_) : 0.0);
    m.mg2_valid = p_.mg2_fitted;
    return m;
  }

 private:
  std::array<double, 4> deriv(const std::array<double, 4>& s) const {
    const double crank = ((1.0 + p_.rho) * s[1] - p_.rho * s[0]) / p_.k_ring_crank;
    const double tcyc =
        rider.offset_nm + rider.max_nm * (0.5 * std::sin(2.0 * crank + rider.phase_rad) + 0.5);
    const DriveTorques t{tmg1_, tcyc, p_.mg2_fitted ? mg2_nm : 0.0,
                         load_torque_nm(p_, s[3] * p_.wheel_radius_m, gradient_rad)};

    const auto acc = accelerations(p_, t);
    return {s[2], s[3], acc[0], acc[1]};
  }
  void rk4(double h) {
    const std::array<double, 4> s{ts_, tc_, ws_, wc_};
    const auto k1 = deriv(s);
    std::array<double, 4> s2{}, s3{}, s4{};
    for (std::size_t i = 0; i < 4; ++i) s2[i] = s[i] + 0.5 * h * k1[i];
    const auto k2 = deriv(s2);
    for (std::size_t i = 0; i < 4; ++i) s3[i] = s[i] + 0.5 * h * k2[i];
    const auto k3 = deriv(s3);
    for (std::size_t i = 0; i < 4; ++i) s4[i] = s[i] + h * k3[i];
    const auto k4 = deriv(s4);
    ts_ += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]);
    tc_ += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]);
    ws_ += h / 6.0 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]);
    wc_ += h / 6.0 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]);
  }

  DrivetrainParams p_;
  std::mt19937 rng_;
  std::normal_distribution<double> g_{0.0, 1.0};
  double ts_ = 0.0, tc_ = 0.0, ws_ = 0.0, wc_ = 0.0;
  double tmg1_ = 0.0, integ_ = 0.0;

 public:
  double sun_angle() const { return ts_; }
  double sun_speed() const { return ws_; }
  double carrier_speed() const { return wc_; }
};

// The stress ride of the fixed filter's bit-identity tests (ekf_simd_test.cpp, whole-filter
// runs; ekf_digest_test.cpp): over `steps` samples a light start (the first fifth), a hard sine
// (to 5/8), coasting, dt jitter of +-10 % around 1 ms, MG2 invalid on every 7th sample, and
// from 4/5 on one field per sample replaced by NaN, +-inf, +-1e300 or +-1e9.
class StressRide {
 public:
  StressRide(const DrivetrainParams& p, int steps) : ride_(p, 0.2, 11), steps_(steps) {
    ride_.hold_speed_mps = 5.0;
  }
  Measurement next() {
    const int i = i_++;
    const bool light = i < steps_ / 5, hard = !light && i < steps_ * 5 / 8;
    ride_.rider.offset_nm = light ? 5.0 : (hard ? 30.0 : 2.0);
    ride_.rider.max_nm = hard ? 60.0 : 0.0;
    const double dt = 1e-3 * (1.0 + 0.05 * static_cast<double>(i % 5 - 2));
    Measurement m = ride_.step(dt);
    if (i % 7 == 3) m.mg2_valid = false;
    if (i >= steps_ * 4 / 5) {
      constexpr std::array<double, 5> kBad{std::numeric_limits<double>::quiet_NaN(),
                                           std::numeric_limits<double>::infinity(),
                                           -std::numeric_limits<double>::infinity(), 1e300, 1e9};
      double* fields[] = {&m.crank_angle_rad, &m.mg1_angle_rad, &m.mg1_speed_rad_s,
                          &m.mg1_torque_nm,   &m.mg2_torque_nm, &m.dt_s};
      const double v = kBad[rng_() % kBad.size()];
      *fields[rng_() % 6] = rng_() % 2 == 0 ? v : -v;
    }
    return m;
  }

 private:
  Ride ride_;
  int steps_;
  int i_ = 0;
  std::mt19937 rng_{3};
};

}  // namespace ebike::cvt::ekf_test_support
