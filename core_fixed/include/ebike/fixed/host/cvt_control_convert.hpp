// Host-only conversion between the float CVT control law's types (ebike/cvt/control.hpp,
// ebike/cvt/signals.hpp) and their fixed twins (ebike/fixed/cvt/). Uses doubles: include it
// only from host targets that link both cores (tests, benchmarks, simulator, daemon); never
// from core_fixed/src.
//
// Conventions: parameters via from_double (round to nearest, saturate, NaN -> 0), the derived
// constants computed here in double exactly as the float law's constructor computes them;
// measurements and estimates via from_measurement (NaN -> +max, which the fixed law's
// plausibility bounds reject, so a NaN faults both laws); angles via angle_from_radians.
#pragma once

#include <cstddef>

#include "ebike/cvt/control.hpp"
#include "ebike/cvt/signals.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/host_convert.hpp"

namespace ebike::fixed::host {

static_assert(fixed::cvt::kSupportNodes == ebike::cvt::kSupportNodes);

inline fixed::cvt::CadenceControlParams to_fixed(
    const ebike::cvt::CadenceControlParams& p) noexcept {
  namespace fc = fixed::cvt;
  const ebike::cvt::DrivetrainParams& d = p.drivetrain;
  const double slope = p.mg1_stall_torque_nm / p.mg1_max_speed_rad_s;
  fc::CadenceControlParams o{};
  o.omega_opt_rad_s = from_double<fc::ShaftSpeed>(p.omega_opt_rad_s);
  o.inv_v_switch = from_double<fc::Q5_26>(1.0 / p.v_switch_mps);
  o.v_fix_mps = from_double<fc::BikeSpeed>(p.v_fix_mps);
  o.torque_threshold_nm = from_double<fc::Torque>(p.torque_threshold_nm);
  o.inv_torque_span = from_double<fc::Q5_26>(1.0 / (p.torque_full_nm - p.torque_threshold_nm));
  o.stop_torque_nm = from_double<fc::Torque>(p.stop_torque_nm);
  o.stop_alpha = from_double<fc::Fraction>(ebike::cvt::detail::stop_filter_alpha(p));
  o.rise_step = from_double<fc::CrankState>(p.omega_opt_rad_s *
                                            ebike::cvt::detail::velocity_scaling(p, p.v_fix_mps) /
                                            p.build_up_time_s * p.dt_s);
  o.fall_step = from_double<fc::CrankState>(p.omega_opt_rad_s / p.stop_time_s * p.dt_s);
  o.standstill_speed_mps = from_double<fc::BikeSpeed>(p.standstill_speed_mps);
  o.mg1_dead_zone_rad_s = from_double<fc::MotorSpeed>(p.mg1_dead_zone_rad_s);
  o.hold_torque_max_nm = from_double<fc::Torque>(p.hold_torque_max_nm);
  o.hold_damping_nm_per_mps = from_double<fc::Q12_19>(p.hold_damping_nm_per_mps);
  o.mg1_target_max_rad_s =
      from_double<fc::MotorSpeed>(p.mg1_speed_saturation * p.mg1_max_speed_rad_s);
  o.mg1_stall_torque_nm = from_double<fc::Torque>(p.mg1_stall_torque_nm);
  o.mg1_max_speed_rad_s = from_double<fc::MotorSpeed>(p.mg1_max_speed_rad_s);
  o.mg1_rated_power_w = from_double<Q16_15>(d.mg1_rated_power_w);
  o.torque_slope = from_double<Q1_30>(slope);
  o.inv_stall_torque = from_double<Q1_30>(1.0 / p.mg1_stall_torque_nm);
  o.step_through_trip = from_double<fc::Fraction>(p.step_through_trip);
  o.inv_target_fraction = from_double<fc::Fraction>(1.0 / p.step_through_target);
  o.fallback_step = from_double<fc::MotorSpeed>(p.step_through_fallback_rad_s2 * p.dt_s);
  o.willis_wheel = from_double<fc::Q5_26>(ebike::cvt::freewheel_mg1_per_wheel(d));
  o.willis_crank = from_double<fc::Q5_26>(d.k_ring_crank / (d.rho * d.k_mg1_sun));
  o.crank_wheel = from_double<fc::Q5_26>((1.0 + d.rho) / d.k_ring_crank);
  o.crank_mg1 = from_double<Q0_31>(d.rho * d.k_mg1_sun / d.k_ring_crank);
  o.wheel_per_crank_torque = from_double<fc::Q5_26>((1.0 + d.rho) / d.k_ring_crank);
  o.mg1_per_crank_torque = from_double<Q0_31>(d.k_mg1_sun * d.rho / d.k_ring_crank);
  o.mg2_max_torque_nm = from_double<fc::Torque>(p.mg2_max_torque_nm);
  o.mg2_fitted = d.mg2_fitted;
  const auto table = ebike::cvt::detail::support_table(p);
  for (std::size_t i = 0; i < table.size(); ++i)
    o.support_table[i] = from_double<fc::Q5_26>(table[i]);
  o.inv_support_step = from_double<fc::Q5_26>(1.0 / p.support_step_mps);
  o.diff_support_s = from_double<fc::Q5_26>(p.diff_support_s);
  o.filter_alpha = from_double<fc::Fraction>(p.dt_s / p.torque_rate_tau_s);
  o.inv_tau = from_double<Q8_23>(1.0 / p.torque_rate_tau_s);
  o.max_torque_rate = from_double<fc::TorqueRate>(p.max_torque_rate_nm_s);
  o.regen_factor = from_double<fc::Q5_26>(p.regen_factor);
  o.inv_regen_fade = from_double<fc::Q5_26>(1.0 / p.regen_fade_speed_mps);
  o.max_bike_speed_mps = from_double<fc::BikeSpeed>(p.max_bike_speed_mps);
  o.max_wheel_speed_rad_s = from_double<fc::ShaftSpeed>(p.max_wheel_speed_rad_s);
  o.max_crank_speed_rad_s = from_double<fc::ShaftSpeed>(p.max_crank_speed_rad_s);
  o.max_mg1_speed_rad_s = from_double<fc::MotorSpeed>(p.max_mg1_speed_rad_s);
  o.max_torque_nm = from_double<fc::Torque>(p.max_torque_nm);
  return o;
}

inline fixed::cvt::Estimate to_fixed(const ebike::cvt::Estimate& e) noexcept {
  namespace fc = fixed::cvt;
  fc::Estimate o{};
  o.cyclist_torque_nm = from_measurement<fc::Torque>(e.cyclist_torque_nm);
  o.cyclist_offset_nm = from_measurement<fc::Torque>(e.cyclist_offset_nm);
  o.cyclist_max_nm = from_measurement<fc::Torque>(e.cyclist_max_nm);
  o.cyclist_phase_rad = from_measurement<fc::Phase>(e.cyclist_phase_rad);
  o.crank_angle = angle_from_radians(e.crank_angle_rad);
  o.crank_speed_rad_s = from_measurement<fc::ShaftSpeed>(e.crank_speed_rad_s);
  o.wheel_speed_rad_s = from_measurement<fc::ShaftSpeed>(e.wheel_speed_rad_s);
  o.bike_speed_mps = from_measurement<fc::BikeSpeed>(e.bike_speed_mps);
  o.mg1_speed_rad_s = from_measurement<fc::MotorSpeed>(e.mg1_speed_rad_s);
  o.gradient_rad = from_measurement<fc::Gradient>(e.gradient_rad);
  o.mode = static_cast<fc::EstimatorMode>(e.mode);
  o.valid = e.valid;
  o.fault_bits = e.fault_bits;
  return o;
}

// The Estimate the fixed law sees, back in doubles (what an equivalence test feeds the float
// law, so that both laws start from bit-identical inputs).
inline ebike::cvt::Estimate to_double(const fixed::cvt::Estimate& e) noexcept {
  ebike::cvt::Estimate o{};
  o.cyclist_torque_nm = e.cyclist_torque_nm.to_double();
  o.cyclist_offset_nm = e.cyclist_offset_nm.to_double();
  o.cyclist_max_nm = e.cyclist_max_nm.to_double();
  o.cyclist_phase_rad = e.cyclist_phase_rad.to_double();
  o.crank_angle_rad = e.crank_angle.to_radians();
  o.crank_speed_rad_s = e.crank_speed_rad_s.to_double();
  o.wheel_speed_rad_s = e.wheel_speed_rad_s.to_double();
  o.bike_speed_mps = e.bike_speed_mps.to_double();
  o.mg1_speed_rad_s = e.mg1_speed_rad_s.to_double();
  o.gradient_rad = e.gradient_rad.to_double();
  o.mode = static_cast<ebike::cvt::EstimatorMode>(e.mode);
  o.valid = e.valid;
  o.fault_bits = e.fault_bits;
  return o;
}

// The MG1 torque cap included: a law leaves it at kMg1TorqueNoCap (250 N·m, exact in both
// cores), the limiter sets it, and what reaches the motors must carry it.
inline ebike::cvt::Command to_double(const fixed::cvt::Command& c) noexcept {
  return ebike::cvt::Command{c.mg1_speed_target_rad_s.to_double(),
                             c.mg2_torque_target_nm.to_double(), c.mg1_torque_limit_nm.to_double()};
}

}  // namespace ebike::fixed::host
