// The rider of the CVT e-bike: crank-angle torque shapes (seed 002), cadence feedback, a
// programme of actions over time (pedal, coast, sudden stop, backpedal, stand on the pedals).
//
// Conventions
// - Crank angle theta in rad, 0 = top dead centre of the right pedal, increasing when
//   pedalling forward; the torque shapes have period pi (two pedal strokes per turn).
// - Torque at the crank, positive forward; cadence feedback uses the true crank speed.
// - Evaluated once per control tick (1 kHz) and held by the plant over the tick. Stateless in
//   time except for the programme: torque(t, theta, w) is a pure function, so the rider is
//   deterministic and never allocates; non-finite inputs give zero torque.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace ebike::cvt {

enum class TorqueShape : std::uint8_t {
  kWilberts,  // T_mean (1 + 0.74 sin(2 theta - pi/2)),          seed 002 sec. 2.1.3
  kDeruyter,  // T_max (0.5 sin(2 theta + phi) + 0.5) + |T_off| sgn(T_max), sec. 5.3
  kCh8,       // T_ampl sin(2 (theta + phi)) + T_offset,         seed 002 ch. 8
  kConstant,  // T_offset
};

// One shape with its parameters; `magnitude_nm` is T_mean (Wilberts), T_max (Deruyter) or
// T_ampl (ch. 8); `offset_nm` and `phase_rad` as in the formulas above.
struct ShapeParams {
  TorqueShape shape = TorqueShape::kWilberts;
  double magnitude_nm = 0.0;
  double offset_nm = 0.0;
  double phase_rad = 0.0;
};

// The torque of a shape at crank angle theta (no cadence feedback).
double shape_torque_nm(const ShapeParams& s, double crank_angle_rad) noexcept;

// The same waveform in the estimator's (Deruyter's) parameters, T = max (0.5 sin(2 theta +
// phase) + 0.5) + offset (offset signed here: ch. 8 shapes with T_offset < T_ampl have a
// negative one that Deruyter's |T_off| sgn(T_max) cannot express).
struct DeruyterEquivalent {
  double offset_nm = 0.0;
  double max_nm = 0.0;
  double phase_rad = 0.0;
};
DeruyterEquivalent deruyter_equivalent(const ShapeParams& s) noexcept;

enum class RiderAction : std::uint8_t {
  kPedal,      // shape x cadence feedback
  kCoast,      // no torque; the legs go round with the crank (leg damping only)
  kHold,       // sudden stop: the legs stiffen against the crank motion (bounded)
  kBackpedal,  // constant backward push -magnitude (regeneration case), with feedback
  kStand,      // weight on the forward pedal: F l |sin theta| (standing at standstill)
};

struct RiderSegment {
  double start_s = 0.0;
  RiderAction action = RiderAction::kPedal;
  ShapeParams shape;           // kPedal
  double push_nm = 0.0;        // kBackpedal magnitude (>= 0)
  double stand_force_n = 0.0;  // kStand: force on the pedal
  double brake_force_n = 0.0;  // the rider's brake at the tyre during this segment
  double transition_s = 0.2;   // blend from the previous segment (0 = sudden)
};

struct RiderParams {
  // Cadence feedback: the push falls linearly to zero at this crank speed (the muscles'
  // force-velocity relation; 150 rpm, estimate). Forward for pedalling, backward for the
  // backward push.
  double runaway_cadence_rad_s = 15.708;
  double crank_length_m = 0.17;
  double leg_damping_nm_s = 0.2;    // passive legs when coasting: ~11 W at 70 rpm
  double hold_damping_nm_s = 60.0;  // sudden stop: legs resisting the crank
  double hold_max_nm = 80.0;        // bound of the holding torque
};

inline constexpr std::size_t kMaxRiderSegments = 8;

struct RiderProgram {
  std::array<RiderSegment, kMaxRiderSegments> segments{};
  std::size_t count = 0;
  // Appends a segment (ignored when full); segments must be in increasing start_s.
  constexpr RiderProgram& then(const RiderSegment& s) noexcept {
    if (count < kMaxRiderSegments) {
      segments[count++] = s;
    }
    return *this;
  }
};

// What the rider does at one instant.
struct RiderOutput {
  double torque_nm = 0.0;      // at the crank
  double brake_force_n = 0.0;  // at the tyre
  // The active pedalling waveform in the estimator's parameters, scaled by the cadence
  // feedback and the blend weight (exact when one segment is active or both share a phase).
  DeruyterEquivalent equivalent;
  std::size_t segment = 0;
  double cadence_factor = 1.0;
};

class Rider {
 public:
  Rider(const RiderParams& params, const RiderProgram& program) noexcept;
  RiderOutput evaluate(double time_s, double crank_angle_rad, double crank_rad_s) const noexcept;
  const RiderParams& params() const noexcept { return params_; }
  const RiderProgram& program() const noexcept { return program_; }

 private:
  struct Part {
    double torque_nm;
    double brake_force_n;
    DeruyterEquivalent eq;
    double factor;
  };
  Part segment_output(const RiderSegment& s, double theta, double w) const noexcept;

  RiderParams params_;
  RiderProgram program_;
};

}  // namespace ebike::cvt
