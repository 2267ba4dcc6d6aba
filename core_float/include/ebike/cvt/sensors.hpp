// The CVT e-bike's sensors as the controller sees them (seed 002 sec. 4.7 / 5.1): MG1 Hall
// position, MG1 speed and torque from the sensorless (FAST) estimator, the crank position
// sensor, MG2 torque. Produces one cvt::Measurement per tick.
//
// Conventions
// - Angles are wrapped to [0, 2 pi) and quantised to the step's centre, so the error is
//   uniform with zero mean and variance step^2 / 12 (seed 002 sec. 5.1): 48 steps per MG1
//   turn (1.4e-3 rad^2), 100 per crank turn (3.3e-4 rad^2).
// - MG1 speed / torque: truth + white Gaussian noise with the seed's variances R = 0.1
//   (rad/s)^2 and 0.001 N^2 m^2 (measured at zero speed in sec. 5.1), plus, below 10 rpm,
//   where FAST is poor (sec. 2.3, 6.1.2.1: "a 10 Nm offset is not exceptional" in the rider
//   torque derived from it), a slowly wandering bias (first-order Gauss-Markov) weighted by
//   w = max(0, 1 - |w_mg1| / 10 rpm). Model and numbers: docs/cvt-model.md.
// - Deterministic: the noise comes from the sensor's own seeded generator (splitmix64 +
//   Box-Muller), identical on every platform for a given seed.
// - One sample per tick (1 kHz); never allocates, never throws, non-finite truth gives a
//   finite (zero) reading.
#pragma once

#include "ebike/cvt/signals.hpp"

#include <cstdint>

namespace ebike::cvt {

struct SensorParams {
  int mg1_hall_steps = 48;
  int crank_steps = 100;
  double mg1_speed_noise_rad_s = 0.316228;  // sqrt(0.1)
  double mg1_torque_noise_nm = 0.0316228;   // sqrt(0.001)
  double mg2_torque_noise_nm = 0.0316228;   // estimate: as MG1
  double low_speed_rad_s = 1.0472;          // 10 rpm
  double low_speed_torque_bias_nm = 2.3;    // 1-sigma, at the MG1 shaft (= 10 N m at the crank)
  double low_speed_speed_bias_rad_s = 2.0;  // 1-sigma
  double low_speed_bias_time_s = 0.5;       // correlation time of the bias
  bool noise = true;                        // false: quantisation only, exact speed/torque
};

// The true values the sensors observe.
struct SensorTruth {
  double crank_angle_rad = 0.0;  // absolute (unwrapped)
  double mg1_angle_rad = 0.0;    // absolute (unwrapped)
  double mg1_speed_rad_s = 0.0;
  double mg1_torque_nm = 0.0;
  double mg2_torque_nm = 0.0;
  bool mg2_fitted = true;
};

// splitmix64 + Box-Muller: small, fast, and the same sequence everywhere.
class NoiseSource {
 public:
  explicit NoiseSource(std::uint64_t seed) noexcept : state_(seed) {}
  std::uint64_t next_u64() noexcept;
  double uniform() noexcept;   // (0, 1)
  double gaussian() noexcept;  // N(0, 1)

 private:
  std::uint64_t state_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// Wrap to [0, 2 pi) and quantise to the centre of one of `steps` steps.
double quantise_angle(double angle_rad, int steps) noexcept;

class Sensors {
 public:
  Sensors(const SensorParams& params, std::uint64_t seed) noexcept;
  void reset(std::uint64_t seed) noexcept;
  Measurement sample(const SensorTruth& truth, double dt_s) noexcept;
  const SensorParams& params() const noexcept { return params_; }

 private:
  SensorParams params_;
  NoiseSource noise_;
  double torque_bias_nm_ = 0.0;
  double speed_bias_rad_s_ = 0.0;
  // The bias recursion's coefficients for the last dt (dt is constant in a run).
  double bias_dt_s_ = -1.0;
  double bias_a_ = 0.0, bias_b_ = 0.0;
};

}  // namespace ebike::cvt
