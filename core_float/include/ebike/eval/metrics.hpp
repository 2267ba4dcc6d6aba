// Ride metrics of Ho et al. Tables 3 and 4, computed from a per-tick trace.
//
// Conventions
// - One sample per control tick, SI units; wheel speed and acceleration in rad/s and rad/s²
//   as in Ho's tables.
// - Ripples are measured over a trailing window (default: the last 5 s of the run, an
//   integer number of pedal strokes at Ho's 30 cpm): acceleration ripple = peak-to-peak of
//   α_w; speed ripple = peak-to-peak of ω_w after removing its least-squares line over the
//   window (the bike is still accelerating at 30 s, so the raw peak-to-peak would measure
//   the trend, not the ripple the rider feels).
// - Mean acceleration = (ω_end − ω_start) / duration, as Ho's Table 4 implies
//   (time to 15 rad/s = 15 / mean acceleration).
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

namespace ebike::eval {

struct TraceSample {
  double time_s = 0.0;
  double pedal_torque_nm = 0.0;  // true rider torque at the crank
  double motor_torque_nm = 0.0;  // actual motor torque (after the motor's lag)
  double wheel_speed_rad_s = 0.0;
  double wheel_accel_rad_s2 = 0.0;
  double speed_mps = 0.0;
  double rider_energy_j = 0.0;    // cumulative
  double battery_energy_j = 0.0;  // cumulative
  double distance_m = 0.0;        // cumulative
};

struct RideMetrics {
  double duration_s = 0.0;
  double mean_pedal_torque_nm = 0.0;
  double max_pedal_torque_nm = 0.0;
  double mean_motor_torque_nm = 0.0;
  double max_motor_torque_nm = 0.0;
  double speed_ripple_rad_s = 0.0;
  double mean_speed_rad_s = 0.0;
  double accel_ripple_rad_s2 = 0.0;
  double mean_accel_rad_s2 = 0.0;
  std::optional<double> time_to_target_s;  // first time ω_w ≥ target; empty if never
  double rider_energy_j = 0.0;
  double battery_energy_j = 0.0;
  double distance_m = 0.0;
};

struct MetricsOptions {
  double ripple_window_s = 5.0;
  double target_wheel_speed_rad_s = 15.0;  // Ho Table 4
};

RideMetrics compute_metrics(const std::vector<TraceSample>& trace,
                            const MetricsOptions& options = {});

}  // namespace ebike::eval
