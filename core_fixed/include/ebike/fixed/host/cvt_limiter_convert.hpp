// Host-only conversion between the float CVT limiter's types (ebike/cvt/limiter.hpp) and its
// fixed twin's (ebike/fixed/cvt/limiter.hpp). Uses doubles: include it only from host targets
// that link both cores; never from core_fixed/src.
//
// Conventions: parameters via from_double, the derived per-tick steps computed here in double
// exactly as the float limiter's constructor computes them; a float parameter set the float
// limiter would reject (non-finite, non-positive, ...) gives config_ok = false, so both cores
// refuse it. Commands and estimates via from_measurement (NaN -> +max, out of every range).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ebike/cvt/limiter.hpp"
#include "ebike/fixed/cvt/limiter.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host_convert.hpp"

namespace ebike::fixed::host {

// The two cores' fault words must mean the same bits (telemetry reads either).
static_assert(fixed::cvt::kCvtLimLatchedMask == ebike::cvt::kCvtLimLatchedMask);
static_assert(static_cast<std::uint32_t>(fixed::cvt::kCvtLimForcedSafe) ==
              static_cast<std::uint32_t>(ebike::cvt::kCvtLimForcedSafe));
static_assert(static_cast<std::uint32_t>(fixed::cvt::kCvtLimBadMg1Command) ==
              static_cast<std::uint32_t>(ebike::cvt::kCvtLimBadMg1Command));
static_assert(static_cast<std::uint32_t>(fixed::cvt::kCvtLimBadMg2Command) ==
              static_cast<std::uint32_t>(ebike::cvt::kCvtLimBadMg2Command));
static_assert(static_cast<std::uint32_t>(fixed::cvt::kCvtLimBadConfig) ==
              static_cast<std::uint32_t>(ebike::cvt::kCvtLimBadConfig));
static_assert(static_cast<std::uint32_t>(fixed::cvt::kCvtLimMg1Slew) ==
              static_cast<std::uint32_t>(ebike::cvt::kCvtLimMg1Slew));
static_assert(static_cast<std::uint32_t>(fixed::cvt::kCvtLimMg1TorqueCap) ==
              static_cast<std::uint32_t>(ebike::cvt::kCvtLimMg1TorqueCap));
static_assert(fixed::cvt::kMg1TorqueNoCap.to_double() == ebike::cvt::kMg1TorqueNoCapNm);

inline fixed::cvt::CvtLimiterParams to_fixed(const ebike::cvt::CvtLimiterParams& p) noexcept {
  namespace fc = fixed::cvt;
  const ebike::cvt::DrivetrainParams& d = p.drivetrain;
  fc::CvtLimiterParams o{};
  // The float limiter's own verdict, so that the two cores accept exactly the same sets.
  o.config_ok = !ebike::cvt::CvtLimiter(p).latched();
  o.assist_cutoff_speed_mps = from_double<fc::BikeSpeed>(p.assist_cutoff_speed_mps);
  o.inv_fade = from_double<fc::Q5_26>(1.0 / p.cutoff_fade_mps);
  o.mg2_max_torque_nm = from_double<fc::Torque>(p.mg2_max_torque_nm);
  o.mg2_max_power_w = from_double<Q16_15>(p.mg2_max_power_w);
  o.mg2_step_nm = from_double<fc::Torque>(p.mg2_max_rate_nm_s * p.dt_s);
  o.mg1_max_speed_rad_s = from_double<fc::MotorSpeed>(p.mg1_max_speed_rad_s);
  o.mg1_step_rad_s = from_double<fc::MotorSpeed>(p.mg1_max_accel_rad_s2 * p.dt_s);
  o.safe_step_rad_s = from_double<fc::MotorSpeed>(
      std::max(1.25 * 2.0 * p.mg1_max_speed_rad_s / p.safe_stop_time_s, p.mg1_max_accel_rad_s2) *
      p.dt_s);
  o.willis_wheel = from_double<fc::Q5_26>(ebike::cvt::freewheel_mg1_per_wheel(d));
  o.wheel_radius_m = from_double<Q0_31>(d.wheel_radius_m);
  o.mg1_fault_rad_s = from_double<fc::MotorSpeed>(p.fault_range_factor * p.mg1_max_speed_rad_s);
  o.mg2_fault_nm = from_double<fc::Torque>(p.fault_range_factor * p.mg2_max_torque_nm);
  o.max_bike_speed_mps = from_double<fc::BikeSpeed>(p.max_bike_speed_mps);
  o.max_wheel_speed_rad_s = from_double<fc::ShaftSpeed>(p.max_wheel_speed_rad_s);
  o.mg1_max_torque_nm = from_double<fc::Torque>(p.mg1_max_torque_nm);
  o.mg1_safe_stop_torque_nm = from_double<fc::Torque>(p.mg1_safe_stop_torque_nm);
  o.safe_cap_wheel_w =
      from_double<Q16_15>(p.safe_drive_power_w / ebike::cvt::freewheel_mg1_per_wheel(d));
  o.mg1_cap_step_nm = from_double<fc::Torque>(p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s);
  // As the float constructor (whole ticks, the same rounding).
  o.stop_ticks = o.config_ok ? ebike::cvt::stop_window_ticks(p.safe_stop_time_s, p.dt_s) : 0u;
  return o;
}

inline fixed::cvt::Command to_fixed(const ebike::cvt::Command& c) noexcept {
  // The cap too, failing closed as the plant does (NaN -> 0 = MG1 free), although the limiter
  // ignores a law's cap.
  const double cap = std::isnan(c.mg1_torque_limit_nm) ? 0.0 : c.mg1_torque_limit_nm;
  return fixed::cvt::Command{from_measurement<fixed::cvt::MotorSpeed>(c.mg1_speed_target_rad_s),
                             from_measurement<fixed::cvt::Torque>(c.mg2_torque_target_nm),
                             from_measurement<fixed::cvt::Torque>(cap)};
}

inline fixed::cvt::CvtLimiterInput to_fixed(const ebike::cvt::CvtLimiterInput& in) noexcept {
  fixed::cvt::CvtLimiterInput o{};
  o.command = to_fixed(in.command);
  o.estimate = to_fixed(in.estimate);
  o.assist_level = in.assist_level;
  o.brake = in.brake;
  o.force_safe = in.force_safe;
  return o;
}

inline ebike::cvt::CvtLimiterStatus to_double(const fixed::cvt::CvtLimiterStatus& s) noexcept {
  ebike::cvt::CvtLimiterStatus o{};
  o.fault_bits = s.fault_bits;
  o.safe_mode = s.safe_mode;
  o.speed_cut = s.speed_cut;
  o.power_limited = s.power_limited;
  o.rate_limited = s.rate_limited;
  o.estimate_ok = s.estimate_ok;
  o.freewheel_mg1_rad_s = s.freewheel_mg1_rad_s.to_double();
  o.mg2_bound_nm = s.mg2_bound_nm.to_double();
  o.mg1_torque_cap_nm = s.mg1_torque_cap_nm.to_double();
  o.mg1_base_cap_nm = s.mg1_base_cap_nm.to_double();
  o.mg1_brake_nm = s.mg1_brake_nm.to_double();
  o.stop_window = s.stop_window;
  return o;
}

}  // namespace ebike::fixed::host
