#include "ebike/cvt/sensors.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "ebike/math/angle.hpp"  // the one angle wrap of the float core

namespace ebike::cvt {
namespace {

double finite_or_zero(double v) noexcept { return std::isfinite(v) ? v : 0.0; }

constexpr double kTwoPi = 2.0 * std::numbers::pi;

}  // namespace

std::uint64_t NoiseSource::next_u64() noexcept {
  // splitmix64 (Steele, Lea, Flood 2014): one add and two multiply-xorshifts per draw.
  state_ += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = state_;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double NoiseSource::uniform() noexcept {
  // 53 random bits, offset by half an LSB: never exactly 0 (log below) nor 1.
  return (static_cast<double>(next_u64() >> 11) + 0.5) * 0x1.0p-53;
}

double NoiseSource::gaussian() noexcept {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double r = std::sqrt(-2.0 * std::log(uniform()));
  const double a = kTwoPi * uniform();
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

double quantise_angle(double angle_rad, int steps) noexcept {
  const int n = std::max(steps, 1);
  const double step = kTwoPi / static_cast<double>(n);
  const double a = std::isfinite(angle_rad) ? math::wrap_angle_rad(angle_rad) : 0.0;
  const double k = std::clamp(std::floor(a / step), 0.0, static_cast<double>(n - 1));
  return (k + 0.5) * step;
}

Sensors::Sensors(const SensorParams& params, std::uint64_t seed) noexcept
    : params_(params), noise_(seed) {}

void Sensors::reset(std::uint64_t seed) noexcept {
  noise_ = NoiseSource(seed);
  torque_bias_nm_ = 0.0;
  speed_bias_rad_s_ = 0.0;
}

Measurement Sensors::sample(const SensorTruth& truth, double dt_s) noexcept {
  Measurement m;
  const double dt = (std::isfinite(dt_s) && dt_s > 0.0) ? dt_s : 1.0e-3;
  m.dt_s = dt;
  m.crank_angle_rad = quantise_angle(truth.crank_angle_rad, params_.crank_steps);
  m.mg1_angle_rad = quantise_angle(truth.mg1_angle_rad, params_.mg1_hall_steps);
  const double w = finite_or_zero(truth.mg1_speed_rad_s);
  // Always the same six draws per sample, so the sequence does not depend on the state.
  const double n_speed = noise_.gaussian();
  const double n_torque = noise_.gaussian();
  const double n_mg2 = noise_.gaussian();
  const double n_bias_t = noise_.gaussian();
  const double n_bias_w = noise_.gaussian();
  (void)noise_.gaussian();
  if (!params_.noise) {
    m.mg1_speed_rad_s = w;
    m.mg1_torque_nm = finite_or_zero(truth.mg1_torque_nm);
    m.mg2_torque_nm = truth.mg2_fitted ? finite_or_zero(truth.mg2_torque_nm) : 0.0;
    m.mg2_valid = truth.mg2_fitted;
    return m;
  }
  // First-order Gauss-Markov bias, exact discretisation: stationary sigma for any dt.
  if (dt != bias_dt_s_) {
    const double tau = params_.low_speed_bias_time_s > 0.0 ? params_.low_speed_bias_time_s : 0.5;
    bias_dt_s_ = dt;
    bias_a_ = std::exp(-dt / tau);
    bias_b_ = std::sqrt(std::fmax(0.0, 1.0 - bias_a_ * bias_a_));
  }
  const double a = bias_a_;
  const double b = bias_b_;
  torque_bias_nm_ = a * torque_bias_nm_ + b * params_.low_speed_torque_bias_nm * n_bias_t;
  speed_bias_rad_s_ = a * speed_bias_rad_s_ + b * params_.low_speed_speed_bias_rad_s * n_bias_w;
  const double ls = params_.low_speed_rad_s > 0.0 ? params_.low_speed_rad_s : 1.0;
  const double weight = std::fmax(0.0, 1.0 - std::fabs(w) / ls);
  m.mg1_speed_rad_s = w + params_.mg1_speed_noise_rad_s * n_speed + weight * speed_bias_rad_s_;
  m.mg1_torque_nm = finite_or_zero(truth.mg1_torque_nm) + params_.mg1_torque_noise_nm * n_torque +
                    weight * torque_bias_nm_;
  if (truth.mg2_fitted) {
    m.mg2_torque_nm = finite_or_zero(truth.mg2_torque_nm) + params_.mg2_torque_noise_nm * n_mg2;
    m.mg2_valid = true;
  }
  // Non-finite noise parameters must not leak out.
  m.mg1_speed_rad_s = finite_or_zero(m.mg1_speed_rad_s);
  m.mg1_torque_nm = finite_or_zero(m.mg1_torque_nm);
  m.mg2_torque_nm = finite_or_zero(m.mg2_torque_nm);
  return m;
}

}  // namespace ebike::cvt
