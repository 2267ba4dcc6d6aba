// Host-only conversion between the float CVT EKF (ebike/cvt/ekf.hpp) and its fixed twin
// (ebike/fixed/cvt/ekf.hpp): every constant computed in double exactly as the float filter
// computes it, then rounded once; measurements in; state and covariance back to doubles.
// Uses doubles: never include it from core_fixed/src.
//
// Conventions: Q31.32 words for states and constants (round to nearest, saturate, NaN -> 0);
// covariance-scaled values carry 2^(c_i + c_j) (kCovScale) or 2^(2 c_y) (kChannelScale).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "ebike/cvt/ekf.hpp"
#include "ebike/cvt/signals.hpp"
#include "ebike/fixed/cvt/ekf.hpp"
#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/host_convert.hpp"

namespace ebike::fixed::host {

static_assert(fixed::cvt::kEkfStates == ebike::cvt::kEkfStates);
static_assert(fixed::cvt::ekf_fault::kBadDt == ebike::cvt::ekf_fault::kBadDt);
static_assert(fixed::cvt::ekf_fault::kGated == ebike::cvt::ekf_fault::kGated);

// round(v 2^bits) as a saturated int64 (NaN -> 0).
inline std::int64_t wide_from_double(double v, int bits) noexcept {
  if (std::isnan(v)) return 0;
  const double scaled = std::ldexp(v, bits);
  constexpr double kLimit = 9.2233720368547748e18;  // 2^63
  if (scaled >= kLimit) return INT64_MAX;
  if (scaled <= -kLimit) return -INT64_MAX;
  return static_cast<std::int64_t>(std::llround(scaled));
}
inline std::int64_t q32_from_double(double v) noexcept {
  return wide_from_double(v, fixed::cvt::kStateFrac);
}
inline double q32_to_double(std::int64_t raw) noexcept {
  return std::ldexp(static_cast<double>(raw), -fixed::cvt::kStateFrac);
}

inline fixed::cvt::EkfConstants to_fixed(const ebike::cvt::EkfConfig& c) noexcept {
  namespace fc = fixed::cvt;
  const ebike::cvt::DrivetrainParams& p = c.drivetrain;
  const ebike::cvt::MassMatrix m = ebike::cvt::mass_matrix(p);
  const double det = m.m11 * m.m22 - m.m12 * m.m12;
  const double mg = p.mass_kg * p.gravity_mps2;
  const double r = p.wheel_radius_m;
  const double cxa = p.air_density_kgpm3 * p.cx_area_m2;
  fc::EkfConstants k{};
  k.i11 = q32_from_double(m.m22 / det);
  k.i12 = q32_from_double(-m.m12 / det);
  k.i22 = q32_from_double(m.m11 / det);
  k.gs = q32_from_double(-p.rho / p.k_ring_crank);
  k.gc = q32_from_double((1.0 + p.rho) / p.k_ring_crank);
  k.inv_kms = q32_from_double(1.0 / p.k_mg1_sun);
  k.k_ms = q32_from_double(p.k_mg1_sun);
  k.wheel_radius_m = q32_from_double(r);
  k.mg_r = q32_from_double(mg * r);
  k.mg_cr_r = q32_from_double(mg * p.c_rolling * r);
  k.cv_r = q32_from_double(p.c_rolling_viscous_ns_per_m * r);
  k.cxa_r = q32_from_double(cxa * r);
  k.half_cxa_r = q32_from_double(0.5 * cxa * r);
  k.a_sun_tcyc = q32_from_double((m.m22 * -p.rho - m.m12 * (1.0 + p.rho)) / (det * p.k_ring_crank));
  k.a_carrier_tcyc =
      q32_from_double((-m.m12 * -p.rho + m.m11 * (1.0 + p.rho)) / (det * p.k_ring_crank));
  k.a_sun_mg1 = q32_from_double(m.m22 / det / p.k_mg1_sun);
  k.a_carrier_mg1 = q32_from_double(-m.m12 / det / p.k_mg1_sun);
  k.inv_static_band = q32_from_double(1.0 / c.static_band_mps);
  constexpr double kTwoPi = 6.283185307179586476925;
  k.rebase_above_rad = q32_from_double(c.rebase_above_rad);
  k.sun_per_mg1_turn = wide_from_double(kTwoPi * p.k_mg1_sun, fc::kTurnFrac);
  k.carrier_per_mg1_turn =
      wide_from_double(kTwoPi * p.rho * p.k_mg1_sun / (1.0 + p.rho), fc::kTurnFrac);
  k.carrier_per_crank_turn =
      wide_from_double(kTwoPi * p.k_ring_crank / (1.0 + p.rho), fc::kTurnFrac);
  k.carrier_from_crank = q32_from_double(p.k_ring_crank / (1.0 + p.rho));
  k.carrier_from_sun = q32_from_double(p.rho / (1.0 + p.rho));
  k.offset_from_mg1 = q32_from_double(p.k_ring_crank / (p.k_mg1_sun * p.rho));
  for (std::size_t i = 0; i < fc::kEkfStates; ++i) {
    const int s2 = 2 * fc::kCovScale[i];
    k.process_density[i] = wide_from_double(c.process_density[i], s2);
    k.initial_variance[i] = wide_from_double(c.initial_sigma[i] * c.initial_sigma[i], s2);
    k.variance_min[i] = wide_from_double(c.variance_min[i], s2);
    k.variance_max[i] = wide_from_double(c.variance_max[i], s2);
    // Angles: 2^30 rad instead of 1e9 rad, so that the crank-angle combination (|gs| + |gc| <
    // 4.2) cannot leave Q31.32; 2^30 rad is 190 days at 60 rad/s.
    k.state_limit[i] =
        q32_from_double(i < 2 ? std::fmin(c.state_limit[i], 1073741824.0) : c.state_limit[i]);
  }
  for (std::size_t y = 0; y < fc::kEkfMeasurements; ++y)
    k.measurement_variance[y] =
        wide_from_double(c.measurement_variance[y], 2 * fc::kChannelScale[y]);
  k.inv_low_speed = q32_from_double(1.0 / c.low_speed_rad_s);
  k.low_speed_speed_variance = wide_from_double(
      c.low_speed_speed_sigma_rad_s * c.low_speed_speed_sigma_rad_s, 2 * fc::kChannelScale[2]);
  k.low_speed_torque_variance = wide_from_double(
      c.low_speed_torque_sigma_nm * c.low_speed_torque_sigma_nm, 2 * fc::kChannelScale[3]);
  k.gate_nis = q32_from_double(c.gate_nis);
  k.resync_after_rejects = c.resync_after_rejects;
  k.sine_enter_nm = q32_from_double(c.sine_enter_nm);
  k.sine_exit_nm = q32_from_double(c.sine_exit_nm);
  k.sine_exit_max_s = q32_from_double(c.sine_exit_max_s);
  k.v_min_mps = q32_from_double(c.v_min_mps);
  k.phase_default_rad = q32_from_double(c.phase_default_rad);
  k.dt_nominal_s = q32_from_double(c.dt_nominal_s);
  k.dt_max_s = q32_from_double(c.dt_max_s);
  k.mg2_fitted = p.mg2_fitted;
  // The same enumerators and values in both cores (every scheme, ZOH included).
  k.scheme = static_cast<fc::Discretisation>(static_cast<std::uint8_t>(c.scheme));
  return k;
}

// A float measurement and the channels the float filter would reject (non-finite readings,
// angles outside [-0.1, 2 pi + 0.1]).
struct FixedEkfInput {
  fixed::cvt::Measurement m{};
  std::uint32_t invalid = 0;
};

inline FixedEkfInput to_fixed_ekf_input(const ebike::cvt::Measurement& m) noexcept {
  namespace fc = fixed::cvt;
  constexpr double kTwoPi = 6.283185307179586476925;
  const auto angle_ok = [](double a) { return a >= -0.1 && a <= kTwoPi + 0.1; };
  FixedEkfInput in{};
  in.m.crank_angle = angle_from_radians(m.crank_angle_rad);
  in.m.mg1_angle = angle_from_radians(m.mg1_angle_rad);
  in.m.mg1_speed_rad_s = from_double<fc::MotorSpeed>(m.mg1_speed_rad_s);
  in.m.mg1_torque_nm = from_double<fc::Torque>(m.mg1_torque_nm);
  in.m.mg2_torque_nm = from_double<fc::Torque>(m.mg2_torque_nm);
  in.m.mg2_valid = m.mg2_valid;
  in.m.dt_s = from_double<fc::Duration>(m.dt_s);  // NaN -> 0 and > 1 s saturate: both bad dt
  if (!angle_ok(m.crank_angle_rad)) in.invalid |= fc::ekf_invalid::kCrankAngle;
  if (!angle_ok(m.mg1_angle_rad)) in.invalid |= fc::ekf_invalid::kMg1Angle;
  if (!std::isfinite(m.mg1_speed_rad_s)) in.invalid |= fc::ekf_invalid::kMg1Speed;
  if (!std::isfinite(m.mg1_torque_nm)) in.invalid |= fc::ekf_invalid::kMg1Torque;
  if (!std::isfinite(m.mg2_torque_nm)) in.invalid |= fc::ekf_invalid::kMg2Torque;
  return in;
}

inline ebike::cvt::EkfVector state_to_double(const fixed::cvt::Ekf& f) noexcept {
  ebike::cvt::EkfVector x{};
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = q32_to_double(f.state()[i]);
  return x;
}

inline ebike::cvt::EkfMatrix covariance_to_double(const fixed::cvt::Ekf& f) noexcept {
  ebike::cvt::EkfMatrix p{};
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = 0; j < p.size(); ++j)
      p[i][j] = std::ldexp(static_cast<double>(f.scaled_covariance()[i][j]),
                           -(fixed::cvt::kCovScale[i] + fixed::cvt::kCovScale[j]));
  return p;
}

}  // namespace ebike::fixed::host
