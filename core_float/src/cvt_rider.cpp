#include "ebike/cvt/rider.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace ebike::cvt {
namespace {

double finite_or_zero(double v) noexcept { return std::isfinite(v) ? v : 0.0; }

double sign(double v) noexcept { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

constexpr double kMaxRiderTorqueNm = 500.0;

}  // namespace

double shape_torque_nm(const ShapeParams& s, double crank_angle_rad) noexcept {
  const double th = finite_or_zero(crank_angle_rad);
  const double mag = finite_or_zero(s.magnitude_nm);
  const double off = finite_or_zero(s.offset_nm);
  const double ph = finite_or_zero(s.phase_rad);
  switch (s.shape) {
    case TorqueShape::kWilberts:
      // Seed 002 sec. 2.1.3: T_p = T_p,mean (1 + 0.74 sin(2 theta_p - pi/2)).
      return mag * (1.0 + 0.74 * std::sin(2.0 * th - 0.5 * std::numbers::pi));
    case TorqueShape::kDeruyter:
      // Seed 002 sec. 5.3: T_max (0.5 sin(2 theta + phi) + 0.5) + |T_off| sgn(T_max).
      return mag * (0.5 * std::sin(2.0 * th + ph) + 0.5) + std::fabs(off) * sign(mag);
    case TorqueShape::kCh8:
      // Seed 002 ch. 8: T_ampl sin(2 (theta + phi)) + T_offset.
      return mag * std::sin(2.0 * (th + ph)) + off;
    case TorqueShape::kConstant:
      return off;
  }
  return 0.0;
}

DeruyterEquivalent deruyter_equivalent(const ShapeParams& s) noexcept {
  const double mag = finite_or_zero(s.magnitude_nm);
  const double off = finite_or_zero(s.offset_nm);
  const double ph = finite_or_zero(s.phase_rad);
  switch (s.shape) {
    case TorqueShape::kWilberts:
      // 0.5 T_max = 0.74 T_mean and 0.5 T_max + T_off = T_mean; the minimum at theta = 0
      // (dead centre) needs 2 theta + phi = -pi/2 there.
      return {0.26 * mag, 1.48 * mag, -0.5 * std::numbers::pi};
    case TorqueShape::kDeruyter:
      return {std::fabs(off) * sign(mag), mag, ph};
    case TorqueShape::kCh8:
      // A sin(2 theta + 2 phi) + T_off = 2A (0.5 sin(.) + 0.5) + (T_off - A).
      return {off - mag, 2.0 * mag, 2.0 * ph};
    case TorqueShape::kConstant:
      return {off, 0.0, 0.0};
  }
  return {};
}

Rider::Rider(const RiderParams& params, const RiderProgram& program) noexcept
    : params_(params), program_(program) {
  program_.count = std::min(program_.count, kMaxRiderSegments);
  if (!(std::isfinite(params_.runaway_cadence_rad_s) && params_.runaway_cadence_rad_s > 0.0)) {
    params_.runaway_cadence_rad_s = RiderParams{}.runaway_cadence_rad_s;
  }
}

Rider::Part Rider::segment_output(const RiderSegment& s, double theta, double w) const noexcept {
  Part out{0.0, std::fmax(0.0, finite_or_zero(s.brake_force_n)), {}, 1.0};
  const double w_run = params_.runaway_cadence_rad_s;
  switch (s.action) {
    case RiderAction::kPedal: {
      // Cadence feedback: the muscles' force falls roughly linearly with contraction speed
      // (docs/cvt-model.md), so the push fades as the crank runs away forwards.
      out.factor = std::clamp(1.0 - std::fmax(w, 0.0) / w_run, 0.0, 1.0);
      out.torque_nm = out.factor * shape_torque_nm(s.shape, theta);
      const DeruyterEquivalent eq = deruyter_equivalent(s.shape);
      out.eq = {out.factor * eq.offset_nm, out.factor * eq.max_nm, eq.phase_rad};
      break;
    }
    case RiderAction::kCoast:
      out.torque_nm = -finite_or_zero(params_.leg_damping_nm_s) * w;
      break;
    case RiderAction::kHold: {
      const double lim = std::fabs(finite_or_zero(params_.hold_max_nm));
      out.torque_nm = std::clamp(-finite_or_zero(params_.hold_damping_nm_s) * w, -lim, lim);
      break;
    }
    case RiderAction::kBackpedal: {
      out.factor = std::clamp(1.0 + std::fmin(w, 0.0) / w_run, 0.0, 1.0);
      out.torque_nm = -out.factor * std::fabs(finite_or_zero(s.push_nm));
      out.eq = {out.torque_nm, 0.0, 0.0};
      break;
    }
    case RiderAction::kStand:
      // Weight on the forward pedal: the lever arm is l |sin theta| (0 at the dead centres).
      out.torque_nm = std::fabs(finite_or_zero(s.stand_force_n)) *
                      finite_or_zero(params_.crank_length_m) * std::fabs(std::sin(theta));
      out.eq = {out.torque_nm, 0.0, 0.0};
      break;
  }
  out.torque_nm = std::clamp(finite_or_zero(out.torque_nm), -kMaxRiderTorqueNm, kMaxRiderTorqueNm);
  return out;
}

RiderOutput Rider::evaluate(double time_s, double crank_angle_rad,
                            double crank_rad_s) const noexcept {
  RiderOutput out;
  const double t = finite_or_zero(time_s);
  const double theta = finite_or_zero(crank_angle_rad);
  const double w = finite_or_zero(crank_rad_s);
  if (program_.count == 0 || t < program_.segments[0].start_s) {
    return out;
  }
  std::size_t i = 0;
  while (i + 1 < program_.count && program_.segments[i + 1].start_s <= t) {
    ++i;
  }
  const RiderSegment& seg = program_.segments[i];
  const Part cur = segment_output(seg, theta, w);
  double blend = 1.0;
  const double tr = finite_or_zero(seg.transition_s);
  if (i > 0 && tr > 0.0 && t - seg.start_s < tr) {
    blend = std::clamp((t - seg.start_s) / tr, 0.0, 1.0);
  }
  out.segment = i;
  out.cadence_factor = cur.factor;
  if (blend >= 1.0) {
    out.torque_nm = cur.torque_nm;
    out.brake_force_n = cur.brake_force_n;
    out.equivalent = cur.eq;
    return out;
  }
  const Part prev = segment_output(program_.segments[i - 1], theta, w);
  const double a = 1.0 - blend;
  out.torque_nm = blend * cur.torque_nm + a * prev.torque_nm;
  out.brake_force_n = blend * cur.brake_force_n + a * prev.brake_force_n;
  out.equivalent.offset_nm = blend * cur.eq.offset_nm + a * prev.eq.offset_nm;
  out.equivalent.max_nm = blend * cur.eq.max_nm + a * prev.eq.max_nm;
  out.equivalent.phase_rad = cur.eq.max_nm != 0.0 ? cur.eq.phase_rad : prev.eq.phase_rad;
  return out;
}

}  // namespace ebike::cvt
