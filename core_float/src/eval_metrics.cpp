#include <algorithm>
#include <cstddef>
#include <limits>

#include "ebike/eval/metrics.hpp"

namespace ebike::eval {

RideMetrics compute_metrics(const std::vector<TraceSample>& trace, const MetricsOptions& options) {
  RideMetrics m;
  if (trace.empty()) return m;
  const auto n = static_cast<double>(trace.size());
  const TraceSample& first = trace.front();
  const TraceSample& last = trace.back();
  m.duration_s = last.time_s - first.time_s;

  double sum_pedal = 0.0, sum_motor = 0.0, sum_speed = 0.0;
  m.max_pedal_torque_nm = -std::numeric_limits<double>::infinity();
  m.max_motor_torque_nm = -std::numeric_limits<double>::infinity();
  for (const TraceSample& s : trace) {
    sum_pedal += s.pedal_torque_nm;
    sum_motor += s.motor_torque_nm;
    sum_speed += s.wheel_speed_rad_s;
    m.max_pedal_torque_nm = std::max(m.max_pedal_torque_nm, s.pedal_torque_nm);
    m.max_motor_torque_nm = std::max(m.max_motor_torque_nm, s.motor_torque_nm);
    if (!m.time_to_target_s && s.wheel_speed_rad_s >= options.target_wheel_speed_rad_s) {
      m.time_to_target_s = s.time_s - first.time_s;
    }
  }
  m.mean_pedal_torque_nm = sum_pedal / n;
  m.mean_motor_torque_nm = sum_motor / n;
  m.mean_speed_rad_s = sum_speed / n;
  if (m.duration_s > 0.0) {
    m.mean_accel_rad_s2 = (last.wheel_speed_rad_s - first.wheel_speed_rad_s) / m.duration_s;
  }
  m.rider_energy_j = last.rider_energy_j - first.rider_energy_j;
  m.battery_energy_j = last.battery_energy_j - first.battery_energy_j;
  m.distance_m = last.distance_m - first.distance_m;

  // Trailing window for the ripples.
  const double window_start = last.time_s - options.ripple_window_s;
  const auto begin = std::find_if(trace.begin(), trace.end(),
                                  [&](const TraceSample& s) { return s.time_s >= window_start; });
  const auto count = static_cast<double>(std::distance(begin, trace.end()));
  if (count < 2.0) return m;

  double a_min = std::numeric_limits<double>::infinity();
  double a_max = -a_min;
  double st = 0.0, sw = 0.0, stt = 0.0, stw = 0.0;
  for (auto it = begin; it != trace.end(); ++it) {
    a_min = std::min(a_min, it->wheel_accel_rad_s2);
    a_max = std::max(a_max, it->wheel_accel_rad_s2);
    const double t = it->time_s - window_start;
    st += t;
    sw += it->wheel_speed_rad_s;
    stt += t * t;
    stw += t * it->wheel_speed_rad_s;
  }
  m.accel_ripple_rad_s2 = a_max - a_min;
  const double denom = count * stt - st * st;
  const double slope = denom != 0.0 ? (count * stw - st * sw) / denom : 0.0;
  const double offset = (sw - slope * st) / count;
  double r_min = std::numeric_limits<double>::infinity();
  double r_max = -r_min;
  for (auto it = begin; it != trace.end(); ++it) {
    const double residual = it->wheel_speed_rad_s - (offset + slope * (it->time_s - window_start));
    r_min = std::min(r_min, residual);
    r_max = std::max(r_max, residual);
  }
  m.speed_ripple_rad_s = r_max - r_min;
  return m;
}

}  // namespace ebike::eval
