// The 10-state extended Kalman filter of Heidbuchel (seed 002 sec. 2.4.2, 3.1, 3.2, 5): it
// estimates the rider's crank torque, the shaft speeds and the equivalent road gradient of the
// power-split CVT bike from the MG1 angle/speed/torque, the crank angle and the MG2 torque, with
// no crank torque sensor. Float reference of the fixed twin ebike/fixed/cvt/ekf.hpp, which
// takes its constants from this EkfConfig (ebike/fixed/host/cvt_ekf_convert.hpp).
//
// Conventions
// - State x (index order, SI units):
//     0 theta_sun [rad], 1 theta_carrier [rad] (unwrapped; re-based by whole MG1 and crank turns
//     above EkfConfig::rebase_above_rad, which changes no wrapped output), 2 w_sun [rad/s],
//     3 w_carrier [rad/s],
//     4 T_cyc,offset [N m], 5 T_cyc,max [N m], 6 phi [rad] (kept in [-pi, pi]), 7 T_MG1 [N m],
//     8 T_MG2 [N m], 9 alpha_eq [rad] (equivalent gradient, positive uphill).
// - Process model: the lead's ebike/cvt/drivetrain.hpp (mass matrix, generalised forces,
//   Wilberts load), so filter and plant agree. Crank angle from Willis with (1 + rho)
//   (seed-notes 002), theta_crank = ((1+rho) theta_carrier - rho theta_sun) / K_ring,crank.
// - Rider torque (the filter's shape, docs/cvt-estimator.md for why it is not the printed
//   |T_off| sgn(T_max) form): T_cyc = T_off + T_max (0.5 sin(2 theta_crank + phi) + 0.5).
// - Discretisation (seed 002 sec. 3.2) of the Jacobian A every step; every scheme writes as
//   F = discretised transition, x+ = x + Gamma f(x) with Gamma = int_0^h e^{A s} ds (ZOH),
//   h I (explicit Euler), h (I - hA)^-1 (implicit Euler), h (I - hA/2)^-1 (Tustin).
// - Process noise Q is a continuous density (units^2 / s): Q_d = Q h (docs/cvt-estimator.md).
//   Measurement noise R is a per-sample variance (seed 002 sec. 5.1).
// - Sample rate: one step per control tick, dt_s from the Measurement (1 kHz nominal).
// - step() is noexcept, allocates nothing, and never returns a non-finite or unbounded value.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/signals.hpp"

namespace ebike::cvt {

inline constexpr std::size_t kEkfStates = 10;
inline constexpr std::size_t kEkfMeasurements =
    5;  // crank angle, MG1 angle/speed/torque, MG2 torque

// State indices.
enum EkfState : std::size_t {
  kThetaSun = 0,
  kThetaCarrier = 1,
  kOmegaSun = 2,
  kOmegaCarrier = 3,
  kCycOffset = 4,
  kCycMax = 5,
  kCycPhase = 6,
  kTorqueMg1 = 7,
  kTorqueMg2 = 8,
  kGradient = 9,
};

// Measurement channel indices (the sequential scalar updates run in this order).
enum EkfChannel : std::size_t {
  kChCrankAngle = 0,
  kChMg1Angle = 1,
  kChMg1Speed = 2,
  kChMg1Torque = 3,
  kChMg2Torque = 4,
};

using EkfVector = std::array<double, kEkfStates>;
using EkfMatrix = std::array<std::array<double, kEkfStates>, kEkfStates>;

enum class Discretisation : std::uint8_t { kZoh, kExplicitEuler, kImplicitEuler, kTustin };

// Fault bits (Estimate::fault_bits): the bits raised during the last step.
namespace ekf_fault {
inline constexpr std::uint32_t kNonFiniteMeasurement = 1U << 0;  // a channel was skipped
inline constexpr std::uint32_t kGated = 1U << 1;                 // an innovation was rejected
inline constexpr std::uint32_t kResync = 1U << 2;  // forced accept after many rejections
inline constexpr std::uint32_t kVarianceClamped = 1U << 3;
inline constexpr std::uint32_t kStateClamped = 1U << 4;
inline constexpr std::uint32_t kBadDt = 1U << 5;  // dt non-finite or out of band: nominal used
inline constexpr std::uint32_t kFilterReset = 1U
                                              << 6;  // non-finite state/covariance: re-initialised
}  // namespace ekf_fault

struct EkfConfig {
  DrivetrainParams drivetrain{};
  Discretisation scheme = Discretisation::kExplicitEuler;
  // Process noise density in state order (units^2/s): seed 002 sec. 5.2 values except the two
  // angles (seed: 1). theta' = omega is exact kinematics; the only angle disturbance is the
  // chain freeplay, b = 0.035 rad taken up in ~0.1 s: b^2 / 0.1 s = 1.2e-2. With the seed's 1
  // the filter explained a 9 rad/s crank-speed error as angle noise (docs/cvt-estimator.md).
  EkfVector process_density{1.0e-2, 1.0e-2, 0.1,  0.1, 100.0, 200.0, 1.5707963267948966,
                            1.0e4,  1.0e4,  0.001};
  // Measurement variances, seed 002 sec. 5.1 (crank 3.3e-4 rad^2, MG1 Hall 1.4e-3 rad^2, MG1
  // speed 0.1 (rad/s)^2, MG1 torque 1e-3 (N m)^2); MG2 torque not in the seed: same as MG1.
  std::array<double, kEkfMeasurements> measurement_variance{3.3e-4, 1.4e-3, 0.1, 1.0e-3, 1.0e-3};
  // Initial standard deviations (the state is seeded from the first measurement). The first
  // sample says nothing about the wheel speed (seeded 0): its sigma spans a rolling bike's
  // 20 rad/s (7 m/s), so that a start at speed converges in ~0.1 s instead of seconds.
  EkfVector initial_sigma{0.1, 0.5, 1.0, 20.0, 20.0, 20.0, 0.5, 1.0, 1.0, 0.05};
  // Variance band applied to every non-pinned state after each step (docs/cvt-estimator.md).
  EkfVector variance_min{1e-10, 1e-10, 1e-10, 1e-10, 1e-8, 1e-8, 1e-8, 1e-8, 1e-8, 1e-12};
  EkfVector variance_max{1e4, 1e4, 1e6, 1e4, 1e6, 1e6, 10.0, 1e6, 1e6, 1.0};
  // State bounds |x_i| <= state_limit_i that keep every output bounded.
  EkfVector state_limit{1e9, 1e9, 3000.0, 200.0, 1000.0, 1000.0, 4.0, 500.0, 500.0, 0.8};
  // Below low_speed_rad_s (MG1 shaft, 10 rpm) the sensorless estimator's speed and torque carry
  // a slowly varying bias (seed 002 sec. 5.1, "poor below 10 rpm"; sigma as the sensor model,
  // ebike/cvt/sensors.hpp). The filter adds (w sigma)^2 to R, w = 1 - |w_MG1| / low_speed_rad_s,
  // so that it leans on the unbiased Hall and crank angles there.
  double low_speed_rad_s = 1.0471975511965976;
  double low_speed_speed_sigma_rad_s = 2.0;
  double low_speed_torque_sigma_nm = 2.3;
  double gate_nis = 25.0;                    // innovation test ratio nu^2 / S (5 sigma)
  std::uint32_t resync_after_rejects = 100;  // consecutive rejections before a forced accept
  // Modes, seed 002 sec. 5.3.
  double sine_enter_nm = 30.0;
  double sine_exit_nm = 20.0;
  double sine_exit_max_s = 0.5;  // T_cyc below sine_exit_nm this long also leaves sine
  double v_min_mps = 0.5;        // below: standstill mode (no hysteresis, sec. 5.3)
  double phase_default_rad = -0.7853981633974483;  // -45 deg
  double static_band_mps = 0.05;                   // must match the plant's load_torque_nm band
  double dt_nominal_s = 1.0e-3;
  double dt_max_s = 0.05;
  // Angle re-basing (docs/cvt-estimator.md): once |theta_sun| or |theta_carrier| exceeds this,
  // whole turns of the MG1 and crank angles are taken out of both (and out of the sensor
  // unwrappers), which changes no wrapped output, no innovation and no Jacobian. 2^16 rad is
  // 3.6 min of sun travel at 300 rad/s and keeps the fixed twin's gear-constant rounding
  // (2^-33 relative) below 1e-5 rad on the crank angle; without it the angles reach their
  // state limit (1e9 rad, 38 days at 300 rad/s) and are clamped every step.
  double rebase_above_rad = 65536.0;
};

// --- The model, exposed for the Jacobian and scheme tests -------------------------------------

// Crank angle implied by the state (Willis with (1 + rho)).
double ekf_crank_angle_rad(const DrivetrainParams& p, const EkfVector& x) noexcept;
// The filter's rider-torque shape.
double ekf_cyclist_torque_nm(const DrivetrainParams& p, const EkfVector& x) noexcept;
// Continuous dynamics f(x): (w_sun, w_carrier, alpha_sun, alpha_carrier, 0, ..., 0).
EkfVector ekf_dynamics(const DrivetrainParams& p, const EkfVector& x,
                       double static_band_mps) noexcept;
// f(x) and the analytic Jacobian A = df/dx in one pass (what the filter evaluates per step).
void ekf_model(const DrivetrainParams& p, const EkfVector& x, double static_band_mps, EkfVector& f,
               EkfMatrix& a) noexcept;
// Analytic Jacobian df/dx (ekf_model's A).
void ekf_jacobian(const DrivetrainParams& p, const EkfVector& x, double static_band_mps,
                  EkfMatrix& a) noexcept;

// One step's discretisation of A. A has the block form [[Am, Bm], [0, 0]] (Am 4x4 over the
// mechanical states, Bm 4x6, zero rows for the augmented states), so every scheme gives
// F = [[Phi, Psi], [0, I]] and only the 4x4 mechanical block needs an exponential or inverse.
struct EkfDiscrete {
  std::array<std::array<double, 4>, 4> phi{};    // F[0:4, 0:4]
  std::array<std::array<double, 6>, 4> psi{};    // F[0:4, 4:10]
  std::array<std::array<double, 4>, 4> gamma{};  // Gamma[0:4, 0:4] (f has zero rows 4..9)
};
void ekf_discretise(Discretisation scheme, const EkfMatrix& a, double h, EkfDiscrete& out) noexcept;
// The full 10x10 F of a discretisation (tests).
EkfMatrix ekf_full_transition(const EkfDiscrete& d) noexcept;

// Sec. 5.4: unwrap a wrapped angle from consecutive samples (a jump larger than pi is a
// crossing of the 0 / 2 pi boundary).
class AngleUnwrapper {
 public:
  double unwrap(double wrapped_rad) noexcept;
  void reset() noexcept { started_ = false; }
  // Moves the unwrapped angle by delta_rad (whole turns when re-basing); the next step is
  // still taken from the last wrapped sample.
  void shift(double delta_rad) noexcept { unwrapped_ += delta_rad; }
  [[nodiscard]] double value() const noexcept { return unwrapped_; }

 private:
  double previous_ = 0.0;
  double unwrapped_ = 0.0;
  bool started_ = false;
};

class Ekf {
 public:
  explicit Ekf(const EkfConfig& config = {}) noexcept;

  // Back to "not initialised": the next finite measurement seeds the state.
  void reset() noexcept;
  // One predict + update. Never throws, never allocates, never returns NaN.
  Estimate step(const Measurement& m) noexcept;

  [[nodiscard]] const EkfVector& state() const noexcept { return x_; }
  [[nodiscard]] const EkfMatrix& covariance() const noexcept { return p_; }
  [[nodiscard]] EstimatorMode mode() const noexcept { return mode_; }
  [[nodiscard]] const EkfConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] bool initialised() const noexcept { return initialised_; }
  // Normalised innovation squared of each channel in the last step (0 when not used).
  [[nodiscard]] const std::array<double, kEkfMeasurements>& last_nis() const noexcept {
    return nis_;
  }
  // Faults raised since construction or the last reset() (sticky OR of every step's bits).
  [[nodiscard]] std::uint32_t latched_faults() const noexcept { return latched_; }
  // The mean rider torque the sine-mode thresholds use (crank-angle average, last half turn).
  [[nodiscard]] double mode_torque_nm() const noexcept { return half_turn_mean_nm_; }
  // How often the angles were re-based since construction or the last reset().
  [[nodiscard]] std::uint32_t rebase_count() const noexcept { return rebases_; }

  // Test hook: start from a given state and covariance (the mode is re-evaluated next step).
  void set_state(const EkfVector& x, const EkfMatrix& p, EstimatorMode mode) noexcept;

 private:
  void initialise(double crank_unwrapped, double mg1_unwrapped, const Measurement& m) noexcept;
  void predict(double h) noexcept;
  void update_scalar(std::size_t channel, double innovation, const std::array<double, 2>& hrow,
                     const std::array<std::size_t, 2>& hcol, std::uint32_t& faults,
                     double extra_variance = 0.0) noexcept;
  void update_modes(double h) noexcept;
  void set_mode(EstimatorMode mode) noexcept;
  void fold_sine_into_offset() noexcept;
  void pin(std::size_t i, double value) noexcept;
  void condition(std::uint32_t& faults) noexcept;
  void rebase_angles() noexcept;
  [[nodiscard]] bool finite() const noexcept;
  [[nodiscard]] Estimate make_estimate(std::uint32_t faults) const noexcept;

  EkfConfig cfg_;
  EkfVector x_{};
  EkfMatrix p_{};
  EkfMatrix a_{};
  EkfDiscrete d_{};
  std::array<bool, kEkfStates> active_{};  // the update may move this state
  std::array<bool, kEkfStates> pinned_{};  // value set by the mode, covariance row/col zero
  std::array<double, kEkfMeasurements> nis_{};
  std::array<std::uint32_t, kEkfMeasurements> rejects_{};
  AngleUnwrapper crank_unwrap_;
  AngleUnwrapper mg1_unwrap_;
  EstimatorMode mode_ = EstimatorMode::kStandstill;
  std::uint32_t latched_ = 0;
  std::uint32_t steps_since_init_ = 0;
  double half_turn_sum_ = 0.0;  // integral of T_cyc over crank travel (mode threshold)
  double half_turn_travel_ = 0.0;
  double half_turn_mean_nm_ = 0.0;  // crank-angle mean of T_cyc over the last half turn
  double below_exit_time_s_ = 0.0;  // time with T_cyc below sine_exit_nm (stalled crank)
  std::uint32_t rebases_ = 0;
  bool initialised_ = false;
};

}  // namespace ebike::cvt
