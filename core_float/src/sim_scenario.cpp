#include "ebike/sim/scenario.hpp"

namespace ebike::sim {

double Piecewise::at(double x) const noexcept {
  if (points.empty()) return 0.0;
  if (x <= points.front().x) return points.front().y;
  std::size_t i = 0;
  // Advance past every breakpoint at or before x; repeated x values thus act as a step.
  while (i + 1 < points.size() && points[i + 1].x <= x) ++i;
  if (i + 1 == points.size()) return points[i].y;
  const Breakpoint& a = points[i];
  const Breakpoint& b = points[i + 1];
  return a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x);
}

bool Piecewise::is_sorted() const noexcept {
  for (std::size_t i = 1; i < points.size(); ++i) {
    if (!(points[i - 1].x <= points[i].x)) return false;  // also false on a NaN
  }
  return true;
}

Scenario ho_30s_30cpm_scenario() {
  Scenario s;
  s.name = "ho_30s_30cpm";
  s.bike_preset = "ho_70kg";
  s.bike = ho_bike(70.0);
  // Ho sec. 4.1: "the average pedaling torque transmitted to the wheel is 24.60 Nm" for a
  // 30 N·m mean, and sec. 4.2's T_M = 1.83 T_pdl (45 / 24.6): the simulation of the paper
  // used a crank-to-wheel torque ratio of 24.6 / 30 = 0.82, not eq (3)'s 44/14 nor the
  // chainring/sprocket 14/44 of the preset. Reproducing its tables needs the paper's ratio
  // (docs/ho-reproduction.md).
  s.bike.crank_to_wheel_torque_ratio = 24.6 / 30.0;
  s.rider = RiderParams{};
  s.rider.model = RiderModel::RectifiedSine;
  s.rider.cadence_mode = CadenceMode::Fixed;
  s.rider.mean_torque_nm = 30.0;
  s.rider.cadence_rad_s = 30.0 * 2.0 * 3.14159265358979323846 / 60.0;
  s.rider.initial_crank_angle_rad = 0.0;  // Ho Fig. 8 starts at top dead centre
  s.duration_s = 30.0;
  s.dt_s = 1e-3;
  s.seed = 1;
  return s;
}

}  // namespace ebike::sim
