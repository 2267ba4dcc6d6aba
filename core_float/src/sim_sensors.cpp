#include "ebike/sim/sensors.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::sim {

namespace {
using sensor_detail::floor_index;
using sensor_detail::kPi;
using sensor_detail::kSectorRad;
using sensor_detail::kTwoPi;
using sensor_detail::positive_mod;

double wrap(double a) noexcept {
  double r = std::fmod(a, kTwoPi);
  if (r < 0.0) r += kTwoPi;
  return r >= kTwoPi ? 0.0 : r;
}
}  // namespace

// ---------------------------------------------------------------- noise

// next_bits() and the spare half of next() are inline in sensors.hpp.
double GaussianNoise::next_pair() noexcept {
  // Polar method: a point uniform in the unit disc (rejection, accepts π/4 of the draws), then
  // x·sqrt(−2 ln s / s) and y·sqrt(−2 ln s / s) are two independent normals.
  constexpr double kTwoPowMinus52 = 0x1.0p-52;  // 53-bit uniforms in [−1, 1)
  double x = 0.0;
  double y = 0.0;
  double s = 0.0;
  do {
    x = static_cast<double>(next_bits() >> 11) * kTwoPowMinus52 - 1.0;
    y = static_cast<double>(next_bits() >> 11) * kTwoPowMinus52 - 1.0;
    s = x * x + y * y;
  } while (s >= 1.0 || s == 0.0);
  const double factor = std::sqrt(-2.0 * std::log(s) / s);
  spare_ = y * factor;
  has_spare_ = true;
  return x * factor;
}

// ---------------------------------------------------------------- analogue torque sensors

AnalogTorqueSensorParams analog_torque_sensor(const flt::TorqueSensorSpec& spec,
                                              double noise_std_v) noexcept {
  AnalogTorqueSensorParams p;
  p.offset_v = spec.zero_v;
  p.gain_v_per_nm = spec.gain_v_per_nm;
  p.torque_min_nm = 0.0;
  p.torque_max_nm = spec.max_torque_nm;
  p.adc_bits = spec.adc_bits;
  p.adc_min_v = 0.0;
  p.adc_max_v = spec.adc_ref_v;
  p.noise_std_v = noise_std_v;
  p.front_end_gain = spec.front_end_gain;
  return p;
}

AnalogTorqueSensorParams ho_torque_sensor() noexcept {
  return analog_torque_sensor(flt::ho_lab_torque_sensor(), 0.003);
}

AnalogTorqueSensorParams fan_gmm_sensor() noexcept {
  AnalogTorqueSensorParams p;
  p.offset_v = 1.78;  // Fan eq (2.1)
  p.gain_v_per_nm = 0.002724;
  p.torque_min_nm = 0.0;
  p.torque_max_nm = 85.0;  // "saturation tendency above 85 N·m" (Fig. 2.10)
  p.adc_bits = 16;         // NI USB-6211 analogue input
  p.adc_min_v = -10.0;
  p.adc_max_v = 10.0;
  p.noise_std_v = 0.0005;
  return p;
}

AnalogTorqueSensor::AnalogTorqueSensor(const AnalogTorqueSensorParams& params,
                                       std::uint32_t seed) noexcept
    : params_(params),
      full_scale_counts_(std::ldexp(1.0, params.adc_bits) - 1.0),
      counts_per_v_(full_scale_counts_ / (params.adc_max_v - params.adc_min_v)),
      v_per_count_((params.adc_max_v - params.adc_min_v) / full_scale_counts_),
      nm_per_v_(1.0 / params.gain_v_per_nm),
      noise_(seed) {}

double AnalogTorqueSensor::lsb_nm() const noexcept {
  return (params_.adc_max_v - params_.adc_min_v) / full_scale_counts_ / params_.front_end_gain /
         params_.gain_v_per_nm;
}

// AnalogTorqueSensor::measure is inline in sensors.hpp.

// ---------------------------------------------------------------- PAS

PasSensor::PasSensor(int pulses_per_rev, double timeout_s, double crank_angle_unwrapped_rad,
                     double time_s, double stop_period_factor, double stop_floor_s) noexcept
    : edges_per_rev_(4 * std::max(1, pulses_per_rev)),
      edge_rad_(kTwoPi / static_cast<double>(edges_per_rev_)),
      timeout_s_(timeout_s),
      stop_period_factor_(stop_period_factor),
      stop_floor_s_(stop_floor_s),
      count_(floor_index(crank_angle_unwrapped_rad / edge_rad_)),
      last_angle_rad_(crank_angle_unwrapped_rad),
      last_time_s_(time_s),
      last_edge_time_s_(time_s),
      angle_rad_(static_cast<double>(positive_mod(count_, edges_per_rev_)) * edge_rad_) {}

// PasSensor::update, stop_after_s and angle_rad are inline in sensors.hpp.

bool PasSensor::channel_a() const noexcept {
  const int phase = positive_mod(count_, 4);
  return phase == 1 || phase == 2;
}

bool PasSensor::channel_b() const noexcept {
  const int phase = positive_mod(count_, 4);
  return phase == 2 || phase == 3;
}

// ---------------------------------------------------------------- Hall sectors

double hall_interpolate_rad(double last_edge_angle_rad, double omega_hat_rad_s,
                            double elapsed_s) noexcept {
  // Ho eq (18): extrapolate at the last sector's speed, never past the next Hall edge.
  const double step = omega_hat_rad_s * std::max(0.0, elapsed_s);
  return last_edge_angle_rad + std::clamp(step, -kSectorRad, kSectorRad);
}

HallWheelSensor::HallWheelSensor(int pole_pairs, double wheel_radius_m, double timeout_s,
                                 double wheel_angle_rad, double time_s) noexcept
    : pole_pairs_(std::max(1, pole_pairs)),
      radius_m_(wheel_radius_m),
      timeout_s_(timeout_s),
      index_(floor_index(static_cast<double>(pole_pairs_) * wheel_angle_rad / kSectorRad)),
      last_angle_e_(static_cast<double>(index_) * kSectorRad),
      last_time_s_(time_s),
      edge_time_s_(time_s),
      now_s_(time_s) {
  last_wheel_rad_ = wheel_angle_rad;
  sector_ = positive_mod(index_, 6);
  speed_mps_ = to_mps(omega_e_);
  speed_at_edge_mps_ = to_mps(omega_at_edge_);
}

// HallWheelSensor::update, sector and wheel_speed_rad_s are inline in sensors.hpp.

double HallWheelSensor::electrical_angle_rad() const noexcept {
  return wrap(hall_interpolate_rad(last_angle_e_, omega_e_, now_s_ - edge_time_s_));
}

// ---------------------------------------------------------------- Butterworth

Butterworth4::Butterworth4(double cutoff_hz, double sample_hz) noexcept {
  const double k = std::tan(kPi * std::min(cutoff_hz, 0.49 * sample_hz) / sample_hz);  // pre-warped
  const double q[2] = {1.0 / (2.0 * std::cos(kPi / 8.0)), 1.0 / (2.0 * std::cos(3.0 * kPi / 8.0))};
  for (int i = 0; i < 2; ++i) {
    const double norm = 1.0 / (1.0 + k / q[i] + k * k);
    Biquad& s = s_[i];
    s.b0 = k * k * norm;
    s.b1 = 2.0 * s.b0;
    s.b2 = s.b0;
    s.a1 = 2.0 * (k * k - 1.0) * norm;
    s.a2 = (1.0 - k / q[i] + k * k) * norm;
  }
}

void Butterworth4::reset(double value) noexcept {
  for (Biquad& s : s_) {
    s.z1 = value * (1.0 - s.b0);
    s.z2 = value * (s.b2 - s.a2);
  }
}

double Butterworth4::dc_gain() const noexcept {
  double g = 1.0;
  for (const Biquad& s : s_) g *= (s.b0 + s.b1 + s.b2) / (1.0 + s.a1 + s.a2);
  return g;
}

// ---------------------------------------------------------------- encoder

EncoderWheelSensor::EncoderWheelSensor(int pulses_per_rev, double wheel_radius_m, double cutoff_hz,
                                       double dt_s, double wheel_angle_rad,
                                       double initial_speed_rad_s) noexcept
    : ppr_(std::max(1, pulses_per_rev)),
      radius_m_(wheel_radius_m),
      dt_s_(dt_s),
      rad_per_count_(kTwoPi / static_cast<double>(ppr_)),
      filter_(cutoff_hz, 1.0 / dt_s),
      count_(floor_index(wheel_angle_rad * static_cast<double>(ppr_) / kTwoPi)),
      raw_rad_s_(initial_speed_rad_s),
      filtered_rad_s_(initial_speed_rad_s) {
  filter_.reset(initial_speed_rad_s);
}

// EncoderWheelSensor::update and Butterworth4::step are inline in sensors.hpp.

}  // namespace ebike::sim
