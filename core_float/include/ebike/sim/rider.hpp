// Rider models: the true pedal torque, crank angle and cadence.
//
// Conventions
// - Crank angle 0 = right crank at top dead centre, increasing when pedalling forward,
//   wrapped to [0, 2π). The rider owns the true crank angle; sensors only observe it.
// - Cadence positive forward (rad/s). Backward pedalling: negative cadence, zero torque
//   (a freewheel transmits nothing backwards).
// - Torque: pedal_torque_nm is at the crank axle (both legs), ≥ 0.
// - Cadence modes: Fixed (Ho: 30 cpm, the crank turns regardless of the wheel — Ho's
//   simulation assumption) or Geared (the crank follows the pedal wheel through the
//   drivetrain while pedalling; after a stop it stays still: the freewheel lets the wheel
//   overrun the crank, the crank never drives the wheel).
// - Rate: advance() once per tick of dt_s; never allocates.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "ebike/math/angle.hpp"

namespace ebike::sim {

enum class RiderModel {
  RectifiedSine,    // Ho eq (1): T = T_mean·(π/2)·|sin θ| (mean of |sin| = 2/π)
  Wilberts,         // T = T_mean·(1 + 0.74·sin(2θ − π/2))
  FanPowerLimited,  // Fan sec. 5.5.1: half-sine per stroke, mean torque = P / cadence
  HoldSpeed,        // PI on speed scales a rectified sine (Ho's experiment at 15.88 rad/s)
};

enum class CadenceMode { Fixed, Geared };

struct RiderParams {
  RiderModel model = RiderModel::RectifiedSine;
  CadenceMode cadence_mode = CadenceMode::Fixed;
  double mean_torque_nm = 30.0;                                       // RectifiedSine, Wilberts
  double cadence_rad_s = 30.0 * 2.0 * 3.14159265358979323846 / 60.0;  // Fixed: 30 cpm
  double initial_crank_angle_rad = 1.0;  // off dead centre so a geared start can push
  // FanPowerLimited
  double flat_power_w = 37.3;
  double uphill_power_w = 74.6;
  double uphill_threshold_rad = 0.5 * 3.14159265358979323846 / 180.0;
  double min_cadence_for_power_rad_s = 20.0 * 2.0 * 3.14159265358979323846 / 60.0;  // 20 rpm
  // HoldSpeed
  double target_speed_mps = 15.88 * 0.35;  // Ho: ω_w = 15.88 rad/s on R_w = 0.35 m
  double kp_nm_per_mps = 40.0;
  double ki_nm_per_m = 10.0;
  // Every model: the rider's mean torque never exceeds this.
  double max_mean_torque_nm = 60.0;
  // Cadence used while back-pedalling (negative).
  double backpedal_cadence_rad_s = -3.0;
};

// What the rider perceives of the world at the current tick.
struct RiderContext {
  double time_s = 0.0;
  double speed_mps = 0.0;
  double pedal_wheel_speed_rad_s = 0.0;
  double crank_to_wheel_torque_ratio = 1.0;
  double slope_rad = 0.0;
  bool pedalling = true;   // false after a sudden stop or during a pause
  bool backpedal = false;  // overrides pedalling
};

namespace rider_detail {
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;
}  // namespace rider_detail

// Inline: evaluated once per simulator tick.
[[nodiscard]] inline double ho_rectified_sine_nm(double mean_torque_nm,
                                                 double crank_angle_rad) noexcept {
  // Ho eq (1): |F·R·sin θ|; the mean of |sin| is 2/π, so peak = mean·π/2.
  return mean_torque_nm * 0.5 * rider_detail::kPi * std::abs(std::sin(crank_angle_rad));
}
[[nodiscard]] inline double wilberts_sine_nm(double mean_torque_nm,
                                             double crank_angle_rad) noexcept {
  // Wilberts (in Heidbuchel sec. 2.1): peaks at 90° and 270°, 26 % of the mean at the dead centres.
  return mean_torque_nm * (1.0 + 0.74 * std::sin(2.0 * crank_angle_rad - 0.5 * rider_detail::kPi));
}
using math::wrap_angle_rad;  // to [0, 2π) (ebike/math/angle.hpp)

class Rider {
 public:
  explicit Rider(const RiderParams& params) noexcept;

  // Recompute cadence and torque for the current crank angle without moving it
  // (used once at the start).
  void update(const RiderContext& ctx, double dt_s) noexcept;
  // Turn the crank by the current cadence over dt_s, then update() for the new context.
  void advance(const RiderContext& ctx, double dt_s) noexcept;

  [[nodiscard]] double torque_nm() const noexcept { return torque_nm_; }
  [[nodiscard]] double cadence_rad_s() const noexcept { return cadence_rad_s_; }
  [[nodiscard]] double crank_angle_rad() const noexcept { return crank_rad_; }
  [[nodiscard]] double crank_angle_unwrapped_rad() const noexcept {
    return static_cast<double>(turns_) * rider_detail::kTwoPi + crank_rad_;
  }
  [[nodiscard]] std::int64_t crank_turns() const noexcept { return turns_; }
  [[nodiscard]] double mean_torque_nm() const noexcept { return mean_nm_; }
  [[nodiscard]] const RiderParams& params() const noexcept { return params_; }

 private:
  RiderParams params_;
  // The angle is kept wrapped (sin of a small argument is exact and fast) with whole turns apart.
  double crank_rad_;
  std::int64_t turns_ = 0;
  double cadence_rad_s_ = 0.0;
  double torque_nm_ = 0.0;
  double mean_nm_ = 0.0;
  double integral_nm_ = 0.0;
};

// update() and advance() are inline: called once per simulator tick, so that they are inlined
// into Simulator::step.
inline void Rider::update(const RiderContext& ctx, double dt_s) noexcept {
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
  cadence_rad_s_ =
      params_.cadence_mode == CadenceMode::Fixed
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
      if ((unclamped < params_.max_mean_torque_nm || error_mps < 0.0) &&
          (unclamped > 0.0 || error_mps > 0.0)) {
        integral_nm_ = std::clamp(trial, 0.0, params_.max_mean_torque_nm);
      }
      mean_nm_ = std::clamp(p_nm + integral_nm_, 0.0, params_.max_mean_torque_nm);
      torque_nm_ = ho_rectified_sine_nm(mean_nm_, theta);
      break;
    }
  }
  torque_nm_ = std::max(0.0, torque_nm_);
}

inline void Rider::advance(const RiderContext& ctx, double dt_s) noexcept {
  crank_rad_ += cadence_rad_s_ * dt_s;
  // One tick never turns the crank by a whole turn, so one correction suffices.
  if (crank_rad_ >= rider_detail::kTwoPi) {
    crank_rad_ -= rider_detail::kTwoPi;
    ++turns_;
  } else if (crank_rad_ < 0.0) {
    crank_rad_ += rider_detail::kTwoPi;
    --turns_;
    if (crank_rad_ >= rider_detail::kTwoPi) crank_rad_ = 0.0;  // −tiny + 2π rounds to 2π
  }
  update(ctx, dt_s);
}

}  // namespace ebike::sim
