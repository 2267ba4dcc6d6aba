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

#include <cstdint>
#include <limits>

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
  double mean_torque_nm = 30.0;                 // RectifiedSine, Wilberts
  double cadence_rad_s = 30.0 * 2.0 * 3.14159265358979323846 / 60.0;  // Fixed: 30 cpm
  double initial_crank_angle_rad = 1.0;         // off dead centre so a geared start can push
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

[[nodiscard]] double ho_rectified_sine_nm(double mean_torque_nm, double crank_angle_rad) noexcept;
[[nodiscard]] double wilberts_sine_nm(double mean_torque_nm, double crank_angle_rad) noexcept;
[[nodiscard]] double wrap_angle_rad(double angle_rad) noexcept;  // to [0, 2π)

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
  [[nodiscard]] double crank_angle_unwrapped_rad() const noexcept;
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

}  // namespace ebike::sim
