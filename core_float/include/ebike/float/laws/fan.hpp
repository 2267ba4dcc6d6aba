// Fan 2010 (seed 003) ch. 4-5: the robust disturbance observer and the two repetitive
// controllers, float reference versions.
//
// Conventions
// - Plant: Fan eq (3.15) divided by r_F, a force balance at the road in m/s:
//   M_eq·dv/dt + B_v·v = N·U + d + F_h, with M_eq = J_eq/r_F, B_v = B_eq/r_F, N = N_n, so that
//   the laws read wheel_speed_mps directly (docs/observer-laws.md derives it). Forces in N,
//   positive forward; d < 0 uphill.
// - Motor: driver input U in volts, saturated to [0, fan_input_max_v] (Fig. 4.10); the law
//   outputs the hub torque U·fan_motor_nm_per_v, which the Fan voltage drive maps back to U
//   (ebike/sim/motor.hpp). Motor force at the road = torque × N_n / (K·K_t/R) = torque / r_F.
// - Rider: F_h* = fan_rider_thrust_per_nm × measured crank torque (chain ratio / r_R).
// - Rates: FanDob runs every tick (Q-filter discretised at the tick, exact ZOH); FanRepetitiveTime
//   samples every fan_rc_sample_s (0.05 s; Fan: 0.1 s, docs/observer-laws.md) and holds its output;
//   FanRepetitiveAngle samples once per crank sector (kAngleSectors per turn) and holds.
// - Output clamped to [0, min(U_max·K·K_t/R, rated_torque_nm)]; level 0 is off. Assist needs
//   forward pedalling (cadence above cadence_threshold_rad_s).
// - The fixed twins in ebike/fixed/laws/fan.hpp are the same algorithms step by step.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ebike/float/laws/common.hpp"

namespace ebike::flt {

namespace fan_detail {

// Repetitive control in the pedal-angle domain: N_s = 32 sectors per crank turn (11.25°).
inline constexpr std::size_t kAngleSectors = 32;
inline constexpr int kSectorShift = 27;      // 32 - log2(kAngleSectors)
inline constexpr std::size_t kHistory = 64;  // ring length ≥ N_s + 4 (q-filter reach)
// Nominal (shortest) sector time: 60 rpm, the top of Fan's 20-60 rpm range (sec. 5.5.1).
inline constexpr double kNominalSectorS = 1.0 / 32.0;
// Time-domain RC design range, Fan sec. 5.3 / Fig. 5.5: π/40 .. π/5 rad/sample.
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kMinHarmonicRad = kPi / 40.0;
inline constexpr double kMaxHarmonicRad = kPi / 5.0;
// Eq (5.19)'s gain, applied after its two unit-DC-gain sections.
inline constexpr double kBandPassGain = 0.0025;
// RC sample period bounds: Tustin's 2/T stays within the fixed formats.
inline constexpr double kMinSampleS = 0.01;
inline constexpr double kMaxSampleS = 0.5;
// More than this many ticks without an RC sample (dt = 0 garbage) forces one.
inline constexpr std::uint32_t kMaxWindowTicks = 4096;

// 1 − e^{−x}, and e^{−x}, for x ≥ 0 (the fixed twin evaluates a degree-9 series).
double one_minus_exp_neg(double x) noexcept;

// The DOB Q-filter Q(s) = w²/(s + w)² in state form x1' = x2, x2' = w²(u − x1) − 2w·x2, so that
// x1 = Q·u and x2 = Q·s·u (no differentiator). Exact ZOH over h: with e = e^{−wh},
// Φ = e·[[1 + wh, h], [−w²h, 1 − wh]]; written as increments so that the DC gain is exactly 1:
// Δx1 = c12·x2 + g1·(u − x1), Δx2 = c21·(u − x1) − c22·x2.
struct QFilterCoeffs {
  double c12 = 0.0;  // h·e
  double g1 = 0.0;   // 1 − e(1 + wh)
  double c21 = 0.0;  // w²·h·e
  double c22 = 0.0;  // 1 − e(1 − wh)
};
QFilterCoeffs q_filter_coeffs(double bandwidth_rad_s, double dt_s) noexcept;

struct QFilter {
  double x1 = 0.0;
  double x2 = 0.0;
  void step(const QFilterCoeffs& c, double u) noexcept;
};

// First-order section y[n] = n0·x[n] + n1·x[n−1] − d1·y[n−1] (Tustin of (b1 s + b0)/(a1 s + a0)),
// evaluated as n0·(x[n] − x[n−1]) + (n0 + n1)·x[n−1] − d1·y[n−1] like the fixed twin.
struct Section {
  double n0 = 0.0;
  double n_sum = 0.0;  // n0 + n1 = 2 b0 / (a1·2/T + a0)
  double d1 = 0.0;
  double x_prev = 0.0;
  double y_prev = 0.0;
  double step(double x) noexcept;
  void clear() noexcept { x_prev = y_prev = 0.0; }
};
Section tustin(double b1, double b0, double a1, double a0, double sample_s) noexcept;

}  // namespace fan_detail

// Fan ch. 4, Figs. 4.3 and 4.10: d̂ = Q·[P_n⁻¹·v − N_n·U_sat − F_h*], U = sat(−d̂/N_n). The
// measured rider force is subtracted so the rider is not cancelled; the observer is fed the
// command the law actually sent (the saturation model), so d̂ stays the true disturbance while
// the motor is saturated and nothing winds up.
class FanDob {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "dob";
  explicit FanDob(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  // Starts the observer in the steady state of the seed: v = seed speed, d̂ = −seed force.
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

  [[nodiscard]] double disturbance_estimate_n() const noexcept { return d_hat_n_; }
  [[nodiscard]] double input_voltage_v() const noexcept { return input_v_; }

 private:
  law::AssistParams<Numerics> params_;
  law_detail::Output out_;
  double thrust_per_nm_;  // N_n / (K·K_t/R) = 1/r_F
  double volt_per_n_;     // 1 / N_n
  double dt_cached_s_ = -1.0;
  fan_detail::QFilterCoeffs coeffs_{};
  fan_detail::QFilter speed_{};  // Q·v
  fan_detail::QFilter force_{};  // Q·(N_n U_sat + F_h*)
  double applied_force_n_ = 0.0;
  double d_hat_n_ = 0.0;
  double input_v_ = 0.0;
};
static_assert(law::AssistLaw<FanDob>);

// Fan sec. 5.3, Figs. 5.4/5.6, eq (5.21): every T_s, e = −C_bpf(v) (5.19), the adaptive internal
// model C_R = K_rr(1 − a q⁻¹)(1 − p_o q⁻¹)/(1 − 2cos ω_h q⁻¹ + q⁻²) with ω_h = 2 × pedalling
// frequency (rad/sample), K_rr = (2cos ω_h − 1)/b_o, a = 0.75/(2cos ω_h − 1); plus the DC assist
// k_assist·C_lpf(F_h) (5.20). Force = DC + effort × C_R(e), held until the next sample.
class FanRepetitiveTime {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "rc_time";
  explicit FanRepetitiveTime(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

  // Discrete design of sec. 5.3 (for the pole test): P(q⁻¹) = b_o q⁻¹/(1 − p_o q⁻¹).
  [[nodiscard]] double plant_pole() const noexcept { return p_o_; }
  [[nodiscard]] double plant_gain_mps_per_n() const noexcept { return 1.0 / inv_b_o_; }
  [[nodiscard]] const fan_detail::Section& bpf_first() const noexcept { return bpf1_; }
  [[nodiscard]] const fan_detail::Section& bpf_second() const noexcept { return bpf2_; }
  [[nodiscard]] double harmonic_rad_per_sample() const noexcept { return harmonic_rad_; }

 private:
  void sample(double speed_mps, double force_n, double cadence_rad_s, bool active) noexcept;
  void clear_loop() noexcept;

  law::AssistParams<Numerics> params_;
  law_detail::Output out_;
  double p_o_;
  double inv_b_o_;       // 1/b_o [N per m/s]
  double force_max_n_;   // U_max·N_n
  double torque_per_n_;  // r_F
  fan_detail::Section bpf1_;
  fan_detail::Section bpf2_;
  fan_detail::Section lpf_;
  // The RC sampling clock counts the tick in the fixed core's Q0_31 counts (round(dt·2^31)),
  // so both cores take their samples on the same ticks.
  std::int64_t sample_counts_;
  std::int64_t window_counts_ = 0;
  double force_sum_n_ = 0.0;
  double cadence_sum_ = 0.0;
  std::uint32_t ticks_ = 0;
  double e1_ = 0.0, e2_ = 0.0;  // e(k−1), e(k−2)
  bool loop_running_ = false;   // false: the next active sample starts the loop in steady state
  bool primed_ = false;         // false: the first sample starts the filters in steady state
  double u1_ = 0.0, u2_ = 0.0;  // C_R output u(k−1), u(k−2)
  double harmonic_rad_ = fan_detail::kMinHarmonicRad;
  double force_n_ = 0.0;  // held output force
};
static_assert(law::AssistLaw<FanRepetitiveTime>);

// Fan sec. 5.4, Fig. 5.7: once per crank sector (Δθ = 2π/N_s), e = −HPF(v) (5.31, exact per-sector
// ZOH steps), the robust repetitive controller (5.14) with the zero-phase q-filter (5.30):
// u(k) = q[u](k − N_s) + (k_r/b_c)·q[A e](k − N_s + 1), A = 1 − p_n q⁻¹, scheduled by
// γ = (1 − e^{−αΔt_n})/(1 − e^{−αΔt}) (5.27); DC assist = k_assist × box-car mean of F_h over the
// last turn. Force = DC + effort × γ·u, held until the next sector.
class FanRepetitiveAngle {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "rc_angle";
  explicit FanRepetitiveAngle(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

 private:
  void sector_sample(double speed_mps, double dt_sector_s) noexcept;
  void restart() noexcept;

  law::AssistParams<Numerics> params_;
  law_detail::Output out_;
  double alpha_per_s_;  // B_v / M_eq
  double p_n_;          // e^{−α Δt_n}
  double b_gain_n_;     // 1 − p_n (numerator of the nominal plant, ×1/B_v)
  double inv_b_c_;      // 1/b_c = B_v/(1 − p_n) [N per m/s]
  double force_max_n_;
  double torque_per_n_;
  std::array<double, fan_detail::kHistory> u_hist_{};
  std::array<double, fan_detail::kHistory> ae_hist_{};
  std::array<double, fan_detail::kAngleSectors> box_{};
  std::array<double, 4> hp_lp_{};  // the low-pass states of the four high-pass sections
  double box_sum_n_ = 0.0;
  double u_sum_n_ = 0.0;  // sum of the last N_s stored repetitive outputs
  std::uint32_t box_count_ = 0;
  std::uint32_t k_ = 0;  // sector sample index
  double e_prev_ = 0.0;
  std::uint32_t sector_ = 0;
  bool has_sector_ = false;
  double sector_time_s_ = 0.0;
  double sector_force_sum_n_ = 0.0;
  std::uint32_t sector_ticks_ = 0;
  double force_n_ = 0.0;
};
static_assert(law::AssistLaw<FanRepetitiveAngle>);

}  // namespace ebike::flt
