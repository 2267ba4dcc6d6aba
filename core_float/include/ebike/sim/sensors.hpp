// Sensor models: what the controller can measure of the true state.
//
// Conventions
// - Deterministic: every noisy sensor owns a GaussianNoise seeded from the scenario seed; no
//   global state. Same seed, same inputs → same readings.
// - Units: SI at the outputs (N·m, rad, rad/s, m/s); raw values (ADC counts, edge counts,
//   Hall sectors) are kept for tests and for laws that want them.
// - Angles: crank angle 0 = right crank at TDC, forward positive, [0, 2π). Hall electrical
//   angle [0, 2π) with sector s covering [s·π/3, (s+1)·π/3).
// - Rate: update() once per tick with the true state at the end of the tick; edge times
//   between ticks are interpolated linearly (a timer-capture input would time-stamp them).
//   update() never allocates.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ebike/float/conditioning/torque_sensor.hpp"

namespace ebike::sim {

namespace sensor_detail {
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;
inline constexpr double kSectorRad = kPi / 3.0;

// static_cast<int64_t>(std::floor(value)) without the libm call (GCC calls floor() on x86-64
// without SSE4.1): truncate, then step down when truncation went up (negative non-integers).
// Exact wherever the original is defined (|value| < 2^63): the truncated value is an integer
// double, so the comparison is exact.
inline std::int64_t floor_index(double value) noexcept {
  const auto t = static_cast<std::int64_t>(value);
  return static_cast<double>(t) > value ? t - 1 : t;
}

inline int positive_mod(std::int64_t value, int m) noexcept {
  const std::int64_t r = value % m;
  return static_cast<int>(r < 0 ? r + m : r);
}
}  // namespace sensor_detail

// Standard normal deviates N(0, 1) for the sensor noise: a SplitMix64 sequence turned into
// pairs of normals by Marsaglia's polar method, the second of each pair kept for the next call.
// Why not std::normal_distribution over std::mt19937: libstdc++ builds each uniform from two
// 32-bit draws in long double arithmetic, which made the noise about a third of a simulator
// tick (perf, release build); this is several times cheaper, and as deterministic per seed.
// Statistical quality is far beyond what a few-millivolt ADC noise model needs.
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed) noexcept : state_(seed) {}
  double next() noexcept {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    return next_pair();
  }

 private:
  std::uint64_t next_bits() noexcept {
    // SplitMix64: a Weyl sequence through a 64-bit finaliser; every seed gives its own stream.
    state_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  double next_pair() noexcept;
  std::uint64_t state_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// Linear analogue torque sensor behind an ADC front end: V = offset + gain·clamp(T, min, max)
// + noise at the sensor; the ADC sees V·front_end_gain (a divider), clamped to its range and
// quantised; the controller converts back to N·m with the nominal line. The ADC reference
// (adc_max_v) and the front end are parameters so that the simulated sensor can be the one
// the conditioning stage is configured for: both come from one flt::TorqueSensorSpec
// (analog_torque_sensor below, ebike/float/conditioning/torque_sensor.hpp).
struct AnalogTorqueSensorParams {
  double offset_v = 0.7;              // Ho: 0.7 V at 0 N·m
  double gain_v_per_nm = 2.6 / 80.0;  // Ho: 3.3 V at 80 N·m
  double torque_min_nm = 0.0;         // the sensor reads no backward torque
  double torque_max_nm = 80.0;        // saturation
  int adc_bits = 12;
  double adc_min_v = 0.0;
  double adc_max_v = 3.3;
  double noise_std_v = 0.003;
  double front_end_gain = 1.0;  // ADC volts per sensor volt (1: the sensor drives the ADC)
};
// The simulator's model of a described sensor: its nominal line and ADC front end
// (calibration points, if any, are the controller's business, not the sensor's physics).
[[nodiscard]] AnalogTorqueSensorParams analog_torque_sensor(const flt::TorqueSensorSpec& spec,
                                                            double noise_std_v) noexcept;
// Ho sec. 5: analog_torque_sensor(flt::ho_lab_torque_sensor(), 3 mV), a 12-bit 3.3 V ADC.
[[nodiscard]] AnalogTorqueSensorParams ho_torque_sensor() noexcept;
// Fan eq (2.1): V = 1.78 + 0.002724·T, saturating above 85 N·m; NI USB-6211 16-bit ±10 V.
[[nodiscard]] AnalogTorqueSensorParams fan_gmm_sensor() noexcept;

class AnalogTorqueSensor {
 public:
  AnalogTorqueSensor(const AnalogTorqueSensorParams& params, std::uint32_t seed) noexcept;
  inline double measure(double true_torque_nm) noexcept;  // returns N·m
  [[nodiscard]] std::uint32_t last_counts() const noexcept { return counts_; }
  [[nodiscard]] double lsb_nm() const noexcept;
  [[nodiscard]] const AnalogTorqueSensorParams& params() const noexcept { return params_; }

 private:
  AnalogTorqueSensorParams params_;
  double full_scale_counts_;
  double counts_per_v_;
  double v_per_count_;
  double nm_per_v_;
  GaussianNoise noise_;
  std::uint32_t counts_ = 0;
};

// PAS / crank sensor: two channels in quadrature, pulses_per_rev pulses each → 4·N edges per
// turn. Cadence from the time between the last two edges in the same direction.
//
// Stop detection (what the EN 15194 cut-off distance budget depends on, docs/safety.md): the
// cadence decays as 1/(time since the last edge) once an edge is overdue, and is reported as
// zero once no edge has arrived for
//     min(timeout_s, max(stop_period_factor × last edge period, stop_floor_s)).
// The old rule (1/t decay, zero only after timeout_s = 0.5 s ≈ 3.5 m at 25 km/h) left the
// reading above the limiter's 1 rad/s pedalling threshold for edge_angle / 1 rad/s = 65 ms
// after the crank stopped (0.45 m at 25 km/h, most of the 0.5 m cut-off target). The crank
// tells us much sooner: at 60 rpm with 24 pulses an edge is due every 10.4 ms, so "two
// periods without an edge" is a stop 21 ms after the crank stopped, the way good firmwares
// detect it.
// Why factor 2 and not tighter: consecutive edge intervals of a steadily pedalling rider are
// not equal. A real quadrature sensor's channel phase and duty-cycle errors make them
// alternate long/short (a 20° electrical phase error between the channels gives intervals of
// 1.22 and 0.78 of nominal, a 1.57 ratio), and the crank speed varies within a stroke (dead
// centres). Both are tested (tests/sim/sensors_test.cpp): factor 2 gives no false stop at
// 40-90 rpm with ±30 % within-stroke variation, nor with the alternating intervals; 1.5 does
// false-stop on the latter. The floor keeps a few ticks of margin at very high cadence (and
// after a single short interval); 10 ms is below 2 periods at every cadence up to 125 rpm,
// so it does not slow the stop detection in the riding range. timeout_s caps the rule at low
// cadence (below ≈ 2.5 rpm two periods exceed 0.5 s).
class PasSensor {
 public:
  static constexpr double kDefaultStopPeriodFactor = 2.0;
  static constexpr double kDefaultStopFloorS = 0.010;

  PasSensor(int pulses_per_rev, double timeout_s, double crank_angle_unwrapped_rad, double time_s,
            double stop_period_factor = kDefaultStopPeriodFactor,
            double stop_floor_s = kDefaultStopFloorS) noexcept;
  inline void update(double crank_angle_unwrapped_rad, double time_s) noexcept;

  [[nodiscard]] std::int64_t edge_count() const noexcept { return count_; }
  [[nodiscard]] int direction() const noexcept { return direction_; }  // +1, −1, 0 (none yet)
  [[nodiscard]] bool channel_a() const noexcept;
  [[nodiscard]] bool channel_b() const noexcept;
  // Quantised to one edge, [0, 2π): positive_mod(count, 4·N)·edge, kept up to date at each
  // edge (an integer division per edge, not per tick).
  [[nodiscard]] double angle_rad() const noexcept { return angle_rad_; }
  [[nodiscard]] double cadence_rad_s() const noexcept { return cadence_rad_s_; }
  [[nodiscard]] double edge_angle_rad() const noexcept { return edge_rad_; }
  // The edge-free time after which the cadence is reported zero, for the current period.
  [[nodiscard]] double stop_after_s() const noexcept {
    // An overdue edge by more than the factor is a stop; the timeout caps it at low cadence.
    return std::min(timeout_s_, std::max(stop_period_factor_ * period_s_, stop_floor_s_));
  }

 private:
  int edges_per_rev_;
  double edge_rad_;
  double timeout_s_;
  double stop_period_factor_;
  double stop_floor_s_;
  std::int64_t count_;
  double last_angle_rad_;
  double last_time_s_;
  double last_edge_time_s_;
  double period_s_ = 0.0;  // between the last two same-direction edges, 0 = unknown
  // direction_·edge_rad_/period_s_, divided once per edge: the cadence while no edge is overdue.
  double period_cadence_rad_s_ = 0.0;
  int direction_ = 0;
  double cadence_rad_s_ = 0.0;
  double angle_rad_ = 0.0;  // = positive_mod(count_, edges_per_rev_) · edge_rad_
};

// Ho eq (18): θ̂ = θ_{k−1} + ω̂_{k−1}(t − t_{k−1}), bounded to [θ_{k−1}, θ_{k−1} + π/3]
// (mirrored for negative ω̂).
[[nodiscard]] double hall_interpolate_rad(double last_edge_angle_rad, double omega_hat_rad_s,
                                          double elapsed_s) noexcept;

// Hub-motor Hall sensors: 6 sectors per electrical turn, pole_pairs electrical turns per wheel
// turn. Speed from eq (19) ω̂ = (π/3)/(t_{k−1} − t_{k−2}); position from eq (18).
class HallWheelSensor {
 public:
  HallWheelSensor(int pole_pairs, double wheel_radius_m, double timeout_s, double wheel_angle_rad,
                  double time_s) noexcept;
  inline void update(double wheel_angle_rad, double time_s) noexcept;

  [[nodiscard]] int sector() const noexcept { return sector_; }  // 0..5 = positive_mod(index, 6)
  [[nodiscard]] double electrical_angle_rad() const noexcept;    // eq (18), [0, 2π)
  [[nodiscard]] double electrical_speed_rad_s() const noexcept { return omega_e_; }
  [[nodiscard]] double wheel_speed_rad_s() const noexcept {
    return omega_e_ / static_cast<double>(pole_pairs_);
  }
  // = wheel_speed_rad_s() · radius, kept up to date by update() (divided once per edge while
  // no edge is overdue).
  [[nodiscard]] double wheel_speed_mps() const noexcept { return speed_mps_; }
  [[nodiscard]] std::int64_t transitions() const noexcept { return index_; }

 private:
  int pole_pairs_;
  double radius_m_;
  double timeout_s_;
  std::int64_t index_;  // unwrapped sector index
  double last_angle_e_;
  double last_time_s_;
  double edge_time_s_;
  [[nodiscard]] double to_mps(double omega_e_rad_s) const noexcept {
    return omega_e_rad_s / static_cast<double>(pole_pairs_) * radius_m_;
  }

  double omega_e_ = 0.0;
  double omega_at_edge_ = 0.0;
  double speed_mps_ = 0.0;          // to_mps(omega_e_), set by the constructor and update()
  double speed_at_edge_mps_ = 0.0;  // to_mps(omega_at_edge_)
  double now_s_;
  double last_wheel_rad_ = 0.0;
  int sector_ = 0;  // positive_mod(index_, 6), updated with index_
  int last_dir_ = 0;
  bool have_edge_ = false;
};

// 4th-order Butterworth low-pass: two bilinear-transform biquads (Q = 0.5412, 1.3066) with
// the cut-off pre-warped; unity DC gain. Direct form II transposed.
class Butterworth4 {
 public:
  Butterworth4(double cutoff_hz, double sample_hz) noexcept;
  double step(double x) noexcept {
    for (Biquad& s : s_) {
      const double y = s.b0 * x + s.z1;
      s.z1 = s.b1 * x - s.a1 * y + s.z2;
      s.z2 = s.b2 * x - s.a2 * y;
      x = y;
    }
    return x;
  }
  void reset(double value) noexcept;  // settle at a constant input
  [[nodiscard]] double dc_gain() const noexcept;

 private:
  struct Biquad {
    double b0, b1, b2, a1, a2;
    double z1 = 0.0, z2 = 0.0;
  };
  Biquad s_[2];
};

// Fan sec. 2.4: hub encoder (243 pulses per wheel turn), differentiated each tick and smoothed
// by the 4th-order Butterworth filter.
class EncoderWheelSensor {
 public:
  EncoderWheelSensor(int pulses_per_rev, double wheel_radius_m, double cutoff_hz, double dt_s,
                     double wheel_angle_rad, double initial_speed_rad_s = 0.0) noexcept;
  void update(double wheel_angle_rad) noexcept {
    const std::int64_t c = sensor_detail::floor_index(wheel_angle_rad * static_cast<double>(ppr_) /
                                                      sensor_detail::kTwoPi);
    // Fan: pure differentiation of the count, then the filter.
    raw_rad_s_ = static_cast<double>(c - count_) * rad_per_count_ / dt_s_;
    count_ = c;
    filtered_rad_s_ = filter_.step(raw_rad_s_);
  }
  [[nodiscard]] std::int64_t count() const noexcept { return count_; }
  [[nodiscard]] double raw_speed_rad_s() const noexcept { return raw_rad_s_; }
  [[nodiscard]] double wheel_speed_rad_s() const noexcept { return filtered_rad_s_; }
  [[nodiscard]] double wheel_speed_mps() const noexcept { return filtered_rad_s_ * radius_m_; }

 private:
  int ppr_;
  double radius_m_;
  double dt_s_;
  double rad_per_count_;  // 2π / ppr
  Butterworth4 filter_;
  std::int64_t count_;
  double raw_rad_s_ = 0.0;
  double filtered_rad_s_ = 0.0;
};

// ---------------------------------------------------------------- per-tick members, inline
// (called once per simulator tick, so that they are inlined into Simulator::step)

inline double AnalogTorqueSensor::measure(double true_torque_nm) noexcept {
  const AnalogTorqueSensorParams& p = params_;
  const double torque = std::clamp(true_torque_nm, p.torque_min_nm, p.torque_max_nm);
  double volts = p.offset_v + p.gain_v_per_nm * torque;
  if (p.noise_std_v > 0.0) volts += p.noise_std_v * noise_.next();
  volts = std::clamp(volts * p.front_end_gain, p.adc_min_v, p.adc_max_v);  // at the ADC pin
  // Round to the nearest count (the argument is ≥ 0, so +0.5 and truncation do it).
  counts_ = static_cast<std::uint32_t>((volts - p.adc_min_v) * counts_per_v_ + 0.5);
  const double volts_q =
      (p.adc_min_v + static_cast<double>(counts_) * v_per_count_) / p.front_end_gain;
  // The controller converts with the nominal line and clamps to the sensor's range.
  return std::clamp((volts_q - p.offset_v) * nm_per_v_, p.torque_min_nm, p.torque_max_nm);
}

inline void PasSensor::update(double crank_angle_unwrapped_rad, double time_s) noexcept {
  const std::int64_t new_count = sensor_detail::floor_index(crank_angle_unwrapped_rad / edge_rad_);
  const double dtheta = crank_angle_unwrapped_rad - last_angle_rad_;
  const double dt = time_s - last_time_s_;
  if (new_count != count_ && dtheta != 0.0) {
    const int dir = new_count > count_ ? 1 : -1;
    const std::int64_t crossed = dir > 0 ? new_count - count_ : count_ - new_count;
    // The last boundary crossed: going forward it is the new count's lower edge.
    const double edge_angle = static_cast<double>(dir > 0 ? new_count : new_count + 1) * edge_rad_;
    const double edge_time = last_time_s_ + (edge_angle - last_angle_rad_) / dtheta * dt;
    if (crossed >= 2) {
      period_s_ = edge_rad_ * dt / std::abs(dtheta);
    } else if (dir == direction_) {
      period_s_ = edge_time - last_edge_time_s_;
    } else {
      period_s_ = 0.0;  // first edge or a reversal: no period yet
    }
    direction_ = dir;
    // Used only when period_s_ > 0 (or NaN, which the original max() also propagates).
    if (!(period_s_ <= 0.0))
      period_cadence_rad_s_ = static_cast<double>(direction_) * edge_rad_ / period_s_;
    last_edge_time_s_ = edge_time;
    count_ = new_count;
    angle_rad_ =
        static_cast<double>(sensor_detail::positive_mod(count_, edges_per_rev_)) * edge_rad_;
  }
  last_angle_rad_ = crank_angle_unwrapped_rad;
  last_time_s_ = time_s;

  const double since_s = time_s - last_edge_time_s_;
  if (period_s_ <= 0.0 || since_s > stop_after_s()) {
    cadence_rad_s_ = 0.0;
  } else if (period_s_ < since_s) {
    // No edge for longer than the last period: the crank is at least this slow.
    // (= direction·edge/max(period, since), as std::max picks since_s exactly here)
    cadence_rad_s_ = static_cast<double>(direction_) * edge_rad_ / since_s;
  } else {
    cadence_rad_s_ = period_cadence_rad_s_;
  }
}

inline void HallWheelSensor::update(double wheel_angle_rad, double time_s) noexcept {
  using sensor_detail::kSectorRad;
  const double angle_e = static_cast<double>(pole_pairs_) * wheel_angle_rad;
  const std::int64_t new_index = sensor_detail::floor_index(angle_e / kSectorRad);
  const double prev_angle_e = static_cast<double>(pole_pairs_) * last_wheel_rad_;
  if (new_index != index_ && angle_e != prev_angle_e) {
    const int dir = new_index > index_ ? 1 : -1;
    const std::int64_t crossed = dir > 0 ? new_index - index_ : index_ - new_index;
    const double edge_angle = static_cast<double>(dir > 0 ? new_index : new_index + 1) * kSectorRad;
    const double dt = time_s - last_time_s_;
    const double edge_time =
        last_time_s_ + (edge_angle - prev_angle_e) / (angle_e - prev_angle_e) * dt;
    if (crossed >= 2) {
      omega_at_edge_ = (angle_e - prev_angle_e) / dt;
    } else if (have_edge_ && last_dir_ == dir && edge_time > edge_time_s_) {
      omega_at_edge_ =
          static_cast<double>(dir) * kSectorRad / (edge_time - edge_time_s_);  // eq (19)
    } else {
      omega_at_edge_ = 0.0;  // first edge or reversal: no interval yet
    }
    speed_at_edge_mps_ = to_mps(omega_at_edge_);
    have_edge_ = true;
    last_dir_ = dir;
    index_ = new_index;
    sector_ = sensor_detail::positive_mod(index_, 6);
    last_angle_e_ = edge_angle;
    edge_time_s_ = edge_time;
  }
  last_time_s_ = time_s;
  last_wheel_rad_ = wheel_angle_rad;
  now_s_ = time_s;

  const double since_s = time_s - edge_time_s_;
  if (since_s > timeout_s_ || omega_at_edge_ == 0.0) {
    omega_e_ = 0.0;
    speed_mps_ = to_mps(0.0);
  } else if (std::abs(omega_at_edge_) * since_s > kSectorRad) {
    omega_e_ = std::copysign(kSectorRad / since_s, omega_at_edge_);  // overdue edge: slower now
    speed_mps_ = to_mps(omega_e_);
  } else {
    omega_e_ = omega_at_edge_;
    speed_mps_ = speed_at_edge_mps_;
  }
}

}  // namespace ebike::sim
