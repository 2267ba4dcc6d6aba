#include "ebike/sim/rider.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
}  // namespace

double wrap_angle_rad(double angle_rad) noexcept {
  double a = std::fmod(angle_rad, kTwoPi);
  if (a < 0.0) a += kTwoPi;
  if (a >= kTwoPi) a = 0.0;  // fmod of a tiny negative can round up to 2π
  return a;
}

double ho_rectified_sine_nm(double mean_torque_nm, double crank_angle_rad) noexcept {
  // Ho eq (1): |F·R·sin θ|; the mean of |sin| is 2/π, so peak = mean·π/2.
  return mean_torque_nm * 0.5 * kPi * std::abs(std::sin(crank_angle_rad));
}

double wilberts_sine_nm(double mean_torque_nm, double crank_angle_rad) noexcept {
  // Wilberts (in Heidbuchel sec. 2.1): peaks at 90° and 270°, 26 % of the mean at the dead centres.
  return mean_torque_nm * (1.0 + 0.74 * std::sin(2.0 * crank_angle_rad - 0.5 * kPi));
}

Rider::Rider(const RiderParams& params) noexcept
    : params_(params), crank_rad_(wrap_angle_rad(params.initial_crank_angle_rad)) {
  turns_ = static_cast<std::int64_t>(std::floor(params.initial_crank_angle_rad / kTwoPi));
}

double Rider::crank_angle_unwrapped_rad() const noexcept {
  return static_cast<double>(turns_) * kTwoPi + crank_rad_;
}

void Rider::update(const RiderContext& ctx, double dt_s) noexcept {
  if (ctx.backpedal) {
    cadence_rad_s_ = params_.backpedal_cadence_rad_s;
    torque_nm_ = 0.0;  // the freewheel transmits nothing backwards
    mean_nm_ = 0.0;
    return;
  }
  if (!ctx.pedalling) {
    cadence_rad_s_ = 0.0;  // sudden stop: legs still, the wheel freewheels
    torque_nm_ = 0.0;
    mean_nm_ = 0.0;
    return;
  }
  // Geared: an engaged crank turns with the pedal wheel; it never turns backwards with it.
  cadence_rad_s_ = params_.cadence_mode == CadenceMode::Fixed
                       ? params_.cadence_rad_s
                       : std::max(0.0, ctx.pedal_wheel_speed_rad_s * ctx.crank_to_wheel_torque_ratio);

  const double theta = crank_rad_;
  switch (params_.model) {
    case RiderModel::RectifiedSine:
      mean_nm_ = std::min(params_.mean_torque_nm, params_.max_mean_torque_nm);
      torque_nm_ = ho_rectified_sine_nm(mean_nm_, theta);
      break;
    case RiderModel::Wilberts:
      mean_nm_ = std::min(params_.mean_torque_nm, params_.max_mean_torque_nm);
      torque_nm_ = wilberts_sine_nm(mean_nm_, theta);
      break;
    case RiderModel::FanPowerLimited: {
      // Fan sec. 5.5.1: power-limited, so torque falls as the cadence rises; below the
      // 20 rpm end of the quoted range the rider is torque-limited instead.
      const double power_w = ctx.slope_rad > params_.uphill_threshold_rad ? params_.uphill_power_w
                                                                           : params_.flat_power_w;
      const double cadence = std::max(cadence_rad_s_, params_.min_cadence_for_power_rad_s);
      mean_nm_ = std::min(power_w / cadence, params_.max_mean_torque_nm);
      torque_nm_ = ho_rectified_sine_nm(mean_nm_, theta);  // one half-sine per stroke
      break;
    }
    case RiderModel::HoldSpeed: {
      const double error_mps = params_.target_speed_mps - ctx.speed_mps;
      const double p_nm = params_.kp_nm_per_mps * error_mps;
      // Conditional integration: freeze the integrator while the output is saturated and the
      // error would push it further (anti-windup).
      const double trial = integral_nm_ + params_.ki_nm_per_m * error_mps * dt_s;
      const double unclamped = p_nm + trial;
      if ((unclamped < params_.max_mean_torque_nm || error_mps < 0.0) && (unclamped > 0.0 || error_mps > 0.0)) {
        integral_nm_ = std::clamp(trial, 0.0, params_.max_mean_torque_nm);
      }
      mean_nm_ = std::clamp(p_nm + integral_nm_, 0.0, params_.max_mean_torque_nm);
      torque_nm_ = ho_rectified_sine_nm(mean_nm_, theta);
      break;
    }
  }
  torque_nm_ = std::max(0.0, torque_nm_);
}

void Rider::advance(const RiderContext& ctx, double dt_s) noexcept {
  crank_rad_ += cadence_rad_s_ * dt_s;
  // One tick never turns the crank by a whole turn, so one correction suffices.
  if (crank_rad_ >= kTwoPi) {
    crank_rad_ -= kTwoPi;
    ++turns_;
  } else if (crank_rad_ < 0.0) {
    crank_rad_ += kTwoPi;
    --turns_;
    if (crank_rad_ >= kTwoPi) crank_rad_ = 0.0;  // −tiny + 2π rounds to 2π
  }
  update(ctx, dt_s);
}

}  // namespace ebike::sim
