#include "ebike/sim/sensors.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr double kSectorRad = kPi / 3.0;

std::int64_t floor_index(double value) noexcept { return static_cast<std::int64_t>(std::floor(value)); }

double wrap(double a) noexcept {
  double r = std::fmod(a, kTwoPi);
  if (r < 0.0) r += kTwoPi;
  return r >= kTwoPi ? 0.0 : r;
}

int positive_mod(std::int64_t value, int m) noexcept {
  const std::int64_t r = value % m;
  return static_cast<int>(r < 0 ? r + m : r);
}
}  // namespace

// ---------------------------------------------------------------- noise

std::uint64_t GaussianNoise::next_bits() noexcept {
  // SplitMix64: a Weyl sequence through a 64-bit finaliser; every seed gives its own stream.
  state_ += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = state_;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double GaussianNoise::next() noexcept {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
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

AnalogTorqueSensorParams ho_torque_sensor() noexcept { return AnalogTorqueSensorParams{}; }

AnalogTorqueSensorParams fan_gmm_sensor() noexcept {
  AnalogTorqueSensorParams p;
  p.offset_v = 1.78;         // Fan eq (2.1)
  p.gain_v_per_nm = 0.002724;
  p.torque_min_nm = 0.0;
  p.torque_max_nm = 85.0;    // "saturation tendency above 85 N·m" (Fig. 2.10)
  p.adc_bits = 16;           // NI USB-6211 analogue input
  p.adc_min_v = -10.0;
  p.adc_max_v = 10.0;
  p.noise_std_v = 0.0005;
  return p;
}

AnalogTorqueSensor::AnalogTorqueSensor(const AnalogTorqueSensorParams& params, std::uint32_t seed) noexcept
    : params_(params),
      full_scale_counts_(std::ldexp(1.0, params.adc_bits) - 1.0),
      counts_per_v_(full_scale_counts_ / (params.adc_max_v - params.adc_min_v)),
      v_per_count_((params.adc_max_v - params.adc_min_v) / full_scale_counts_),
      nm_per_v_(1.0 / params.gain_v_per_nm),
      noise_(seed) {}

double AnalogTorqueSensor::lsb_nm() const noexcept {
  return (params_.adc_max_v - params_.adc_min_v) / full_scale_counts_ / params_.gain_v_per_nm;
}

double AnalogTorqueSensor::measure(double true_torque_nm) noexcept {
  const AnalogTorqueSensorParams& p = params_;
  const double torque = std::clamp(true_torque_nm, p.torque_min_nm, p.torque_max_nm);
  double volts = p.offset_v + p.gain_v_per_nm * torque;
  if (p.noise_std_v > 0.0) volts += p.noise_std_v * noise_.next();
  volts = std::clamp(volts, p.adc_min_v, p.adc_max_v);
  // Round to the nearest count (the argument is ≥ 0, so +0.5 and truncation do it).
  counts_ = static_cast<std::uint32_t>((volts - p.adc_min_v) * counts_per_v_ + 0.5);
  const double volts_q = p.adc_min_v + static_cast<double>(counts_) * v_per_count_;
  // The controller converts with the nominal line and clamps to the sensor's range.
  return std::clamp((volts_q - p.offset_v) * nm_per_v_, p.torque_min_nm, p.torque_max_nm);
}

// ---------------------------------------------------------------- PAS

PasSensor::PasSensor(int pulses_per_rev, double timeout_s, double crank_angle_unwrapped_rad, double time_s,
                     double stop_period_factor, double stop_floor_s) noexcept
    : edges_per_rev_(4 * std::max(1, pulses_per_rev)),
      edge_rad_(kTwoPi / static_cast<double>(edges_per_rev_)),
      timeout_s_(timeout_s),
      stop_period_factor_(stop_period_factor),
      stop_floor_s_(stop_floor_s),
      count_(floor_index(crank_angle_unwrapped_rad / edge_rad_)),
      last_angle_rad_(crank_angle_unwrapped_rad),
      last_time_s_(time_s),
      last_edge_time_s_(time_s) {}

void PasSensor::update(double crank_angle_unwrapped_rad, double time_s) noexcept {
  const std::int64_t new_count = floor_index(crank_angle_unwrapped_rad / edge_rad_);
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
    last_edge_time_s_ = edge_time;
    count_ = new_count;
  }
  last_angle_rad_ = crank_angle_unwrapped_rad;
  last_time_s_ = time_s;

  const double since_s = time_s - last_edge_time_s_;
  if (period_s_ <= 0.0 || since_s > stop_after_s()) {
    cadence_rad_s_ = 0.0;
  } else {
    // No edge for longer than the last period: the crank is at least this slow.
    const double period = std::max(period_s_, since_s);
    cadence_rad_s_ = static_cast<double>(direction_) * edge_rad_ / period;
  }
}

double PasSensor::stop_after_s() const noexcept {
  // An overdue edge by more than the factor is a stop; the timeout caps it at low cadence.
  return std::min(timeout_s_, std::max(stop_period_factor_ * period_s_, stop_floor_s_));
}

bool PasSensor::channel_a() const noexcept {
  const int phase = positive_mod(count_, 4);
  return phase == 1 || phase == 2;
}

bool PasSensor::channel_b() const noexcept {
  const int phase = positive_mod(count_, 4);
  return phase == 2 || phase == 3;
}

double PasSensor::angle_rad() const noexcept {
  return static_cast<double>(positive_mod(count_, edges_per_rev_)) * edge_rad_;
}

// ---------------------------------------------------------------- Hall sectors

double hall_interpolate_rad(double last_edge_angle_rad, double omega_hat_rad_s, double elapsed_s) noexcept {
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
}

void HallWheelSensor::update(double wheel_angle_rad, double time_s) noexcept {
  const double angle_e = static_cast<double>(pole_pairs_) * wheel_angle_rad;
  const std::int64_t new_index = floor_index(angle_e / kSectorRad);
  const double prev_angle_e = static_cast<double>(pole_pairs_) * last_wheel_rad_;
  if (new_index != index_ && angle_e != prev_angle_e) {
    const int dir = new_index > index_ ? 1 : -1;
    const std::int64_t crossed = dir > 0 ? new_index - index_ : index_ - new_index;
    const double edge_angle = static_cast<double>(dir > 0 ? new_index : new_index + 1) * kSectorRad;
    const double dt = time_s - last_time_s_;
    const double edge_time = last_time_s_ + (edge_angle - prev_angle_e) / (angle_e - prev_angle_e) * dt;
    if (crossed >= 2) {
      omega_at_edge_ = (angle_e - prev_angle_e) / dt;
    } else if (have_edge_ && last_dir_ == dir && edge_time > edge_time_s_) {
      omega_at_edge_ = static_cast<double>(dir) * kSectorRad / (edge_time - edge_time_s_);  // eq (19)
    } else {
      omega_at_edge_ = 0.0;  // first edge or reversal: no interval yet
    }
    have_edge_ = true;
    last_dir_ = dir;
    index_ = new_index;
    last_angle_e_ = edge_angle;
    edge_time_s_ = edge_time;
  }
  last_time_s_ = time_s;
  last_wheel_rad_ = wheel_angle_rad;
  now_s_ = time_s;

  const double since_s = time_s - edge_time_s_;
  if (since_s > timeout_s_ || omega_at_edge_ == 0.0) {
    omega_e_ = 0.0;
  } else if (std::abs(omega_at_edge_) * since_s > kSectorRad) {
    omega_e_ = std::copysign(kSectorRad / since_s, omega_at_edge_);  // overdue edge: slower now
  } else {
    omega_e_ = omega_at_edge_;
  }
}

int HallWheelSensor::sector() const noexcept { return positive_mod(index_, 6); }

double HallWheelSensor::electrical_angle_rad() const noexcept {
  return wrap(hall_interpolate_rad(last_angle_e_, omega_e_, now_s_ - edge_time_s_));
}

double HallWheelSensor::wheel_speed_rad_s() const noexcept {
  return omega_e_ / static_cast<double>(pole_pairs_);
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

double Butterworth4::step(double x) noexcept {
  for (Biquad& s : s_) {
    const double y = s.b0 * x + s.z1;
    s.z1 = s.b1 * x - s.a1 * y + s.z2;
    s.z2 = s.b2 * x - s.a2 * y;
    x = y;
  }
  return x;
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
                                       double dt_s, double wheel_angle_rad, double initial_speed_rad_s) noexcept
    : ppr_(std::max(1, pulses_per_rev)),
      radius_m_(wheel_radius_m),
      dt_s_(dt_s),
      filter_(cutoff_hz, 1.0 / dt_s),
      count_(floor_index(wheel_angle_rad * static_cast<double>(ppr_) / kTwoPi)),
      raw_rad_s_(initial_speed_rad_s),
      filtered_rad_s_(initial_speed_rad_s) {
  filter_.reset(initial_speed_rad_s);
}

void EncoderWheelSensor::update(double wheel_angle_rad) noexcept {
  const std::int64_t c = floor_index(wheel_angle_rad * static_cast<double>(ppr_) / kTwoPi);
  // Fan: pure differentiation of the count, then the filter.
  raw_rad_s_ = static_cast<double>(c - count_) * (kTwoPi / static_cast<double>(ppr_)) / dt_s_;
  count_ = c;
  filtered_rad_s_ = filter_.step(raw_rad_s_);
}

}  // namespace ebike::sim
