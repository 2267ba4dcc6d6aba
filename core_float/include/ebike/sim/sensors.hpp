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

#include <cstdint>

namespace ebike::sim {

// Standard normal deviates N(0, 1) for the sensor noise: a SplitMix64 sequence turned into
// pairs of normals by Marsaglia's polar method, the second of each pair kept for the next call.
// Why not std::normal_distribution over std::mt19937: libstdc++ builds each uniform from two
// 32-bit draws in long double arithmetic, which made the noise about a third of a simulator
// tick (perf, release build); this is several times cheaper, and as deterministic per seed.
// Statistical quality is far beyond what a few-millivolt ADC noise model needs.
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed) noexcept : state_(seed) {}
  double next() noexcept;

 private:
  std::uint64_t next_bits() noexcept;
  std::uint64_t state_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// Linear analogue torque sensor behind an ADC: V = offset + gain·clamp(T, min, max) + noise,
// clamped to the ADC range, quantised, then converted back to N·m with the nominal line.
struct AnalogTorqueSensorParams {
  double offset_v = 0.7;             // Ho: 0.7 V at 0 N·m
  double gain_v_per_nm = 2.6 / 80.0;  // Ho: 3.3 V at 80 N·m
  double torque_min_nm = 0.0;        // the sensor reads no backward torque
  double torque_max_nm = 80.0;       // saturation
  int adc_bits = 12;
  double adc_min_v = 0.0;
  double adc_max_v = 3.3;
  double noise_std_v = 0.003;
};
[[nodiscard]] AnalogTorqueSensorParams ho_torque_sensor() noexcept;  // Ho sec. 5, 12-bit 3.3 V
// Fan eq (2.1): V = 1.78 + 0.002724·T, saturating above 85 N·m; NI USB-6211 16-bit ±10 V.
[[nodiscard]] AnalogTorqueSensorParams fan_gmm_sensor() noexcept;

class AnalogTorqueSensor {
 public:
  AnalogTorqueSensor(const AnalogTorqueSensorParams& params, std::uint32_t seed) noexcept;
  double measure(double true_torque_nm) noexcept;  // returns N·m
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
  void update(double crank_angle_unwrapped_rad, double time_s) noexcept;

  [[nodiscard]] std::int64_t edge_count() const noexcept { return count_; }
  [[nodiscard]] int direction() const noexcept { return direction_; }  // +1, −1, 0 (none yet)
  [[nodiscard]] bool channel_a() const noexcept;
  [[nodiscard]] bool channel_b() const noexcept;
  [[nodiscard]] double angle_rad() const noexcept;     // quantised to one edge, [0, 2π)
  [[nodiscard]] double cadence_rad_s() const noexcept { return cadence_rad_s_; }
  [[nodiscard]] double edge_angle_rad() const noexcept { return edge_rad_; }
  // The edge-free time after which the cadence is reported zero, for the current period.
  [[nodiscard]] double stop_after_s() const noexcept;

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
  int direction_ = 0;
  double cadence_rad_s_ = 0.0;
};

// Ho eq (18): θ̂ = θ_{k−1} + ω̂_{k−1}(t − t_{k−1}), bounded to [θ_{k−1}, θ_{k−1} + π/3]
// (mirrored for negative ω̂).
[[nodiscard]] double hall_interpolate_rad(double last_edge_angle_rad, double omega_hat_rad_s,
                                          double elapsed_s) noexcept;

// Hub-motor Hall sensors: 6 sectors per electrical turn, pole_pairs electrical turns per wheel
// turn. Speed from eq (19) ω̂ = (π/3)/(t_{k−1} − t_{k−2}); position from eq (18).
class HallWheelSensor {
 public:
  HallWheelSensor(int pole_pairs, double wheel_radius_m, double timeout_s,
                  double wheel_angle_rad, double time_s) noexcept;
  void update(double wheel_angle_rad, double time_s) noexcept;

  [[nodiscard]] int sector() const noexcept;                         // 0..5
  [[nodiscard]] double electrical_angle_rad() const noexcept;       // eq (18), [0, 2π)
  [[nodiscard]] double electrical_speed_rad_s() const noexcept { return omega_e_; }
  [[nodiscard]] double wheel_speed_rad_s() const noexcept;
  [[nodiscard]] double wheel_speed_mps() const noexcept { return wheel_speed_rad_s() * radius_m_; }
  [[nodiscard]] std::int64_t transitions() const noexcept { return index_; }

 private:
  int pole_pairs_;
  double radius_m_;
  double timeout_s_;
  std::int64_t index_;  // unwrapped sector index
  double last_angle_e_;
  double last_time_s_;
  double edge_time_s_;
  double omega_e_ = 0.0;
  double omega_at_edge_ = 0.0;
  double now_s_;
  double last_wheel_rad_ = 0.0;
  int last_dir_ = 0;
  bool have_edge_ = false;
};

// 4th-order Butterworth low-pass: two bilinear-transform biquads (Q = 0.5412, 1.3066) with
// the cut-off pre-warped; unity DC gain. Direct form II transposed.
class Butterworth4 {
 public:
  Butterworth4(double cutoff_hz, double sample_hz) noexcept;
  double step(double x) noexcept;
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
  void update(double wheel_angle_rad) noexcept;
  [[nodiscard]] std::int64_t count() const noexcept { return count_; }
  [[nodiscard]] double raw_speed_rad_s() const noexcept { return raw_rad_s_; }
  [[nodiscard]] double wheel_speed_rad_s() const noexcept { return filtered_rad_s_; }
  [[nodiscard]] double wheel_speed_mps() const noexcept { return filtered_rad_s_ * radius_m_; }

 private:
  int ppr_;
  double radius_m_;
  double dt_s_;
  Butterworth4 filter_;
  std::int64_t count_;
  double raw_rad_s_ = 0.0;
  double filtered_rad_s_ = 0.0;
};

}  // namespace ebike::sim
