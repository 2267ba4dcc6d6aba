// The 10-state EKF of seed 002 (ebike/cvt/ekf.hpp). Derivations: docs/cvt-estimator.md.
#include "ebike/cvt/ekf.hpp"

#include <cmath>

namespace ebike::cvt {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

using Mat4 = std::array<std::array<double, 4>, 4>;

// Into [-pi, pi]. nearbyint is one instruction where remainder() is a libm loop (9 % of the
// step in perf); the product's rounding is ~|a| * 1e-16, far below the sensors' steps.
double wrap_pi(double a) noexcept { return a - kTwoPi * std::nearbyint(a / kTwoPi); }

double clamp_abs(double v, double limit) noexcept { return std::fmax(-limit, std::fmin(limit, v)); }

// The inverse mass matrix and the gear factors of the generalised forces (drivetrain.hpp):
// Q_sun = T_mg1 / K_ms + gs T_cyc, Q_carrier = gc T_cyc + T_mg2 - T_load.
struct ModelConstants {
  double i11, i12, i22;  // M^-1
  double gs, gc;         // dQ/dT_cyc
  double inv_kms;        // 1 / K_MG1,sun
};

ModelConstants constants(const DrivetrainParams& p) noexcept {
  const MassMatrix m = mass_matrix(p);
  const double det = m.m11 * m.m22 - m.m12 * m.m12;
  return {m.m22 / det,
          -m.m12 / det,
          m.m11 / det,
          -p.rho / p.k_ring_crank,
          (1.0 + p.rho) / p.k_ring_crank,
          1.0 / p.k_mg1_sun};
}

Mat4 mat4_identity() noexcept {
  Mat4 r{};
  for (std::size_t i = 0; i < 4; ++i) r[i][i] = 1.0;
  return r;
}

Mat4 mat4_mul(const Mat4& a, const Mat4& b) noexcept {
  Mat4 r{};
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t k = 0; k < 4; ++k) {
      const double aik = a[i][k];
      for (std::size_t j = 0; j < 4; ++j) r[i][j] += aik * b[k][j];
    }
  return r;
}

// X b for X = [[0, c I], [x20..x23], [x30..x33]] (the structure of Am h): rows 0, 1 are a copy.
Mat4 am_mul(const Mat4& x, const Mat4& b) noexcept {
  Mat4 r{};
  for (std::size_t j = 0; j < 4; ++j) {
    r[0][j] = x[0][2] * b[2][j];
    r[1][j] = x[1][3] * b[3][j];
  }
  for (std::size_t i = 2; i < 4; ++i)
    for (std::size_t k = 0; k < 4; ++k) {
      const double xik = x[i][k];
      for (std::size_t j = 0; j < 4; ++j) r[i][j] += xik * b[k][j];
    }
  return r;
}

// N = (I - beta Am)^-1 by the Schur complement of the identity block: with
// Am = [[0, I], [P, R]], I - beta Am = [[I, -beta I], [-beta P, I - beta R]] and
// N = [[I + beta^2 W P, beta W], [beta W P, W]], W = (I - beta R - beta^2 P)^-1.
Mat4 inverse_i_minus(const EkfMatrix& a, double beta) noexcept {
  const double s00 = 1.0 - beta * a[2][2] - beta * beta * a[2][0];
  const double s01 = -beta * a[2][3] - beta * beta * a[2][1];
  const double s10 = -beta * a[3][2] - beta * beta * a[3][0];
  const double s11 = 1.0 - beta * a[3][3] - beta * beta * a[3][1];
  const double inv_det = 1.0 / (s00 * s11 - s01 * s10);
  const double w00 = s11 * inv_det, w01 = -s01 * inv_det;
  const double w10 = -s10 * inv_det, w11 = s00 * inv_det;
  // W P
  const double wp00 = w00 * a[2][0] + w01 * a[3][0], wp01 = w00 * a[2][1] + w01 * a[3][1];
  const double wp10 = w10 * a[2][0] + w11 * a[3][0], wp11 = w10 * a[2][1] + w11 * a[3][1];
  const double b2 = beta * beta;
  Mat4 n{};
  n[0] = {1.0 + b2 * wp00, b2 * wp01, beta * w00, beta * w01};
  n[1] = {b2 * wp10, 1.0 + b2 * wp11, beta * w10, beta * w11};
  n[2] = {beta * wp00, beta * wp01, w00, w01};
  n[3] = {beta * wp10, beta * wp11, w10, w11};
  return n;
}

// Psi = c * N[:, 2:4] * S, S = A[2:4, 4:10] (Bm has zero rows 0, 1).
void psi_from(const Mat4& n, const EkfMatrix& a, double c, EkfDiscrete& out) noexcept {
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 6; ++j)
      out.psi[i][j] = c * (n[i][2] * a[2][4 + j] + n[i][3] * a[3][4 + j]);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Model

double ekf_crank_angle_rad(const DrivetrainParams& p, const EkfVector& x) noexcept {
  return ((1.0 + p.rho) * x[kThetaCarrier] - p.rho * x[kThetaSun]) / p.k_ring_crank;
}

// Deruyter's shape (seed 002 sec. 2.4.2) with the plain T_off instead of |T_off| sgn(T_max).
double ekf_cyclist_torque_nm(const DrivetrainParams& p, const EkfVector& x) noexcept {
  const double c = 2.0 * ekf_crank_angle_rad(p, x) + x[kCycPhase];
  return x[kCycOffset] + x[kCycMax] * (0.5 * std::sin(c) + 0.5);
}

EkfVector ekf_dynamics(const DrivetrainParams& p, const EkfVector& x,
                       double static_band_mps) noexcept {
  const DriveTorques t{
      x[kTorqueMg1], ekf_cyclist_torque_nm(p, x), x[kTorqueMg2],
      load_torque_nm(p, x[kOmegaCarrier] * p.wheel_radius_m, x[kGradient], static_band_mps)};
  const auto acc = accelerations(p, t);
  EkfVector f{};
  f[kThetaSun] = x[kOmegaSun];
  f[kThetaCarrier] = x[kOmegaCarrier];
  f[kOmegaSun] = acc[0];
  f[kOmegaCarrier] = acc[1];
  return f;
}

// f and A together, sharing the four trigonometric calls (the filter's per-step model). f is
// drivetrain.hpp's accelerations() / load_torque_nm() written out with the same terms (headwind
// 0); EkfJacobianTest checks it against ekf_dynamics(), which calls those functions directly.
void ekf_model(const DrivetrainParams& p, const EkfVector& x, double static_band_mps, EkfVector& f,
               EkfMatrix& a) noexcept {
  const ModelConstants k = constants(p);
  const double c = 2.0 * ekf_crank_angle_rad(p, x) + x[kCycPhase];
  const double sin_c = std::sin(c), cos_c = std::cos(c);
  const double sin_a = std::sin(x[kGradient]), cos_a = std::cos(x[kGradient]);
  const double r = p.wheel_radius_m;
  const double v = x[kOmegaCarrier] * r;
  const double mg = p.mass_kg * p.gravity_mps2;
  const double u = v / static_band_mps;
  const double s = std::fmax(-1.0, std::fmin(1.0, u));
  const double ds = (std::fabs(u) < 1.0) ? 1.0 / static_band_mps : 0.0;
  const double cxa = p.air_density_kgpm3 * p.cx_area_m2;
  // Road load (drivetrain.hpp road_load + static band) and its slopes (Wilberts, sec. 2.1.1).
  const double load = (mg * sin_a + mg * cos_a * p.c_rolling * s +
                       p.c_rolling_viscous_ns_per_m * v * cos_a + 0.5 * cxa * v * std::fabs(v)) *
                      r;
  const double dload_dw =
      (mg * cos_a * p.c_rolling * ds + p.c_rolling_viscous_ns_per_m * cos_a + cxa * std::fabs(v)) *
      r * r;
  const double dload_da =
      (mg * cos_a - (mg * p.c_rolling * s + p.c_rolling_viscous_ns_per_m * v) * sin_a) * r;
  const double tcyc = x[kCycOffset] + x[kCycMax] * (0.5 * sin_c + 0.5);
  const double qs = x[kTorqueMg1] * k.inv_kms + k.gs * tcyc;
  const double qc = k.gc * tcyc + x[kTorqueMg2] - load;
  f = EkfVector{};
  f[kThetaSun] = x[kOmegaSun];
  f[kThetaCarrier] = x[kOmegaCarrier];
  f[kOmegaSun] = k.i11 * qs + k.i12 * qc;
  f[kOmegaCarrier] = k.i12 * qs + k.i22 * qc;

  a = EkfMatrix{};
  a[kThetaSun][kOmegaSun] = 1.0;
  a[kThetaCarrier][kOmegaCarrier] = 1.0;
  // Rider torque partials: theta_crank = gc theta_carrier + gs theta_sun (the same gear factors
  // as the generalised forces, by virtual work); d/dtheta_crank of 0.5 sin(2 theta) is cos.
  const double dt_dcrank = x[kCycMax] * cos_c;
  std::array<double, kEkfStates> dtcyc{};
  dtcyc[kThetaSun] = dt_dcrank * k.gs;
  dtcyc[kThetaCarrier] = dt_dcrank * k.gc;
  dtcyc[kCycOffset] = 1.0;
  dtcyc[kCycMax] = 0.5 * sin_c + 0.5;
  dtcyc[kCycPhase] = 0.5 * x[kCycMax] * cos_c;
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    double dqs = k.gs * dtcyc[j];
    double dqc = k.gc * dtcyc[j];
    if (j == kTorqueMg1) dqs += k.inv_kms;
    if (j == kTorqueMg2) dqc += 1.0;
    if (j == kOmegaCarrier) dqc -= dload_dw;
    if (j == kGradient) dqc -= dload_da;
    a[kOmegaSun][j] = k.i11 * dqs + k.i12 * dqc;
    a[kOmegaCarrier][j] = k.i12 * dqs + k.i22 * dqc;
  }
}

void ekf_jacobian(const DrivetrainParams& p, const EkfVector& x, double static_band_mps,
                  EkfMatrix& a) noexcept {
  EkfVector f{};
  ekf_model(p, x, static_band_mps, f, a);
}

// ---------------------------------------------------------------------------------------------
// Discretisation, seed 002 sec. 3.2 on the block form (docs/cvt-estimator.md).

void ekf_discretise(Discretisation scheme, const EkfMatrix& a, double h,
                    EkfDiscrete& out) noexcept {
  switch (scheme) {
    case Discretisation::kExplicitEuler: {  // sec. 3.2.3: F = I + hA
      for (std::size_t i = 0; i < 4; ++i) {
        for (std::size_t j = 0; j < 4; ++j) {
          out.phi[i][j] = (i == j ? 1.0 : 0.0) + h * a[i][j];
          out.gamma[i][j] = (i == j ? h : 0.0);
        }
        for (std::size_t j = 0; j < 6; ++j) out.psi[i][j] = h * a[i][4 + j];
      }
      return;
    }
    case Discretisation::kImplicitEuler: {  // sec. 3.2.4: F = (I - hA)^-1
      const Mat4 n = inverse_i_minus(a, h);
      out.phi = n;
      for (std::size_t i = 0; i < 4; ++i)
        for (std::size_t j = 0; j < 4; ++j) out.gamma[i][j] = h * n[i][j];
      psi_from(n, a, h, out);
      return;
    }
    case Discretisation::kTustin: {  // sec. 3.2.5: F = (I - hA/2)^-1 (I + hA/2) = 2N - I
      const Mat4 n = inverse_i_minus(a, 0.5 * h);
      for (std::size_t i = 0; i < 4; ++i)
        for (std::size_t j = 0; j < 4; ++j) {
          out.phi[i][j] = 2.0 * n[i][j] - (i == j ? 1.0 : 0.0);
          out.gamma[i][j] = h * n[i][j];
        }
      psi_from(n, a, h, out);
      return;
    }
    case Discretisation::kZoh:
    default: {
      // Sec. 3.2.2: e^{Ah}. With X = Am h, e^X = I + X phi1(X), Gamma_m = h phi1(X),
      // phi1(X) = sum X^k / (k+1)!, by Horner after scaling X by 2^-s so that |X| <= 1/2;
      // then square back: e^{2X} = (e^X)^2, Gamma(2t) = (I + e^{Xt}) Gamma(t). The block
      // [[Gamma_m Bm], [0]] of the (n+1)-augmented exponential gives Psi = Gamma_m Bm.
      Mat4 x{};
      double norm = 0.0;
      for (std::size_t i = 0; i < 4; ++i) {
        double row = 0.0;
        for (std::size_t j = 0; j < 4; ++j) row += std::fabs(a[i][j]);
        norm = std::fmax(norm, row);
      }
      norm *= h;
      int squarings = 0;
      double hs = h;
      // The bound keeps the loop finite for any input (a non-finite A ends in a filter reset).
      while (norm > 0.5 && squarings < 60) {
        norm *= 0.5;
        hs *= 0.5;
        ++squarings;
      }
      for (std::size_t i = 0; i < 4; ++i)
        for (std::size_t j = 0; j < 4; ++j) x[i][j] = hs * a[i][j];
      // Taylor order: the remainder of phi1 is below norm^(n+1) / (n+2)! <= 1e-17.
      int order = 1;
      double term = norm / 2.0;
      while (term > 1e-17 && order < 20) {
        ++order;
        term *= norm / static_cast<double>(order + 1);
      }
      const Mat4 eye = mat4_identity();
      Mat4 s = eye;
      for (int k = order; k >= 1; --k) {
        const Mat4 xs = am_mul(x, s);
        const double inv = 1.0 / static_cast<double>(k + 1);
        for (std::size_t i = 0; i < 4; ++i)
          for (std::size_t j = 0; j < 4; ++j) s[i][j] = eye[i][j] + xs[i][j] * inv;
      }
      Mat4 e = am_mul(x, s);
      Mat4 g{};
      for (std::size_t i = 0; i < 4; ++i) {
        e[i][i] += 1.0;
        for (std::size_t j = 0; j < 4; ++j) g[i][j] = hs * s[i][j];
      }
      for (int q = 0; q < squarings; ++q) {
        Mat4 ipe = e;
        for (std::size_t i = 0; i < 4; ++i) ipe[i][i] += 1.0;
        g = mat4_mul(ipe, g);
        e = mat4_mul(e, e);
      }
      out.phi = e;
      out.gamma = g;
      psi_from(g, a, 1.0, out);
      return;
    }
  }
}

EkfMatrix ekf_full_transition(const EkfDiscrete& d) noexcept {
  EkfMatrix f{};
  for (std::size_t i = 0; i < 4; ++i) {
    for (std::size_t j = 0; j < 4; ++j) f[i][j] = d.phi[i][j];
    for (std::size_t j = 0; j < 6; ++j) f[i][4 + j] = d.psi[i][j];
  }
  for (std::size_t i = 4; i < kEkfStates; ++i) f[i][i] = 1.0;
  return f;
}

// ---------------------------------------------------------------------------------------------
// Sec. 5.4 unwrapping

double AngleUnwrapper::unwrap(double wrapped_rad) noexcept {
  if (!started_) {
    started_ = true;
    previous_ = wrapped_rad;
    unwrapped_ = wrapped_rad;
    return unwrapped_;
  }
  // A step larger than pi in magnitude crossed the 0 / 2 pi boundary; its sign gives the
  // direction.
  unwrapped_ += wrap_pi(wrapped_rad - previous_);
  previous_ = wrapped_rad;
  return unwrapped_;
}

// ---------------------------------------------------------------------------------------------
// Filter

Ekf::Ekf(const EkfConfig& config) noexcept : cfg_(config) { reset(); }

void Ekf::reset() noexcept {
  x_ = EkfVector{};
  p_ = EkfMatrix{};
  nis_ = {};
  rejects_ = {};
  crank_unwrap_.reset();
  mg1_unwrap_.reset();
  latched_ = 0;
  steps_since_init_ = 0;
  half_turn_sum_ = 0.0;
  half_turn_travel_ = 0.0;
  half_turn_mean_nm_ = 0.0;
  below_exit_time_s_ = 0.0;
  rebases_ = 0;
  initialised_ = false;
  mode_ = EstimatorMode::kStandstill;
}

void Ekf::pin(std::size_t i, double value) noexcept {
  x_[i] = value;
  pinned_[i] = true;
  active_[i] = false;
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    p_[i][j] = 0.0;
    p_[j][i] = 0.0;
  }
}

void Ekf::set_mode(EstimatorMode mode) noexcept {
  // Sec. 5.3: standstill estimates T_offset only (T_max = 0, phi = -45 deg, gradient frozen);
  // constant torque adds the gradient; sine estimates all three rider states.
  const auto release = [this](std::size_t i) {
    if (pinned_[i]) {
      pinned_[i] = false;
      p_[i][i] = cfg_.initial_sigma[i] * cfg_.initial_sigma[i];
    }
    active_[i] = true;
  };
  mode_ = mode;
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    if (!pinned_[i]) active_[i] = true;
  }
  if (mode == EstimatorMode::kSine) {
    release(kCycMax);
    release(kCycPhase);
  } else {
    if (!pinned_[kCycMax] || !pinned_[kCycPhase]) fold_sine_into_offset();
    pin(kCycMax, 0.0);
    pin(kCycPhase, cfg_.phase_default_rad);
  }
  active_[kGradient] = mode != EstimatorMode::kStandstill;
  if (!cfg_.drivetrain.mg2_fitted) pin(kTorqueMg2, 0.0);
}

// Leaving the sine mode keeps the instantaneous rider torque continuous: T_off' = T_cyc(x),
// and P is mapped by the same (linearised) transformation, J P J^T with row 4 of J the
// gradient of T_cyc. T_max and phi are pinned right after, so their rows do not matter.
void Ekf::fold_sine_into_offset() noexcept {
  const DrivetrainParams& p = cfg_.drivetrain;
  const double c = 2.0 * ekf_crank_angle_rad(p, x_) + x_[kCycPhase];
  const double gs = -p.rho / p.k_ring_crank, gc = (1.0 + p.rho) / p.k_ring_crank;
  EkfVector g{};
  g[kThetaSun] = x_[kCycMax] * std::cos(c) * gs;
  g[kThetaCarrier] = x_[kCycMax] * std::cos(c) * gc;
  g[kCycOffset] = 1.0;
  g[kCycMax] = 0.5 * std::sin(c) + 0.5;
  g[kCycPhase] = 0.5 * x_[kCycMax] * std::cos(c);
  x_[kCycOffset] = ekf_cyclist_torque_nm(p, x_);
  EkfVector row{};  // g^T P
  for (std::size_t j = 0; j < kEkfStates; ++j)
    for (std::size_t k = 0; k < kEkfStates; ++k) row[j] += g[k] * p_[k][j];
  double diag = 0.0;
  for (std::size_t k = 0; k < kEkfStates; ++k) diag += row[k] * g[k];
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    p_[kCycOffset][j] = row[j];
    p_[j][kCycOffset] = row[j];
  }
  p_[kCycOffset][kCycOffset] = diag;
}

void Ekf::update_modes(double h) noexcept {
  const DrivetrainParams& p = cfg_.drivetrain;
  const double v = std::fabs(x_[kOmegaCarrier] * p.wheel_radius_m);
  const double torque_nm = ekf_cyclist_torque_nm(p, x_);
  const double travel = std::fabs(crank_speed(p, x_[kOmegaSun], x_[kOmegaCarrier])) * h;
  // The sine mode's torque threshold acts on the mean rider torque. The parameters' own mean
  // T_off + T_max / 2 is not a reliable one: the shape can fit a constant torque with a phase
  // running at -2 w_crank, and T_off / T_max trade within a turn. The torque is 2 theta_crank
  // periodic, so the crank-angle average of the instantaneous estimate over pi of crank travel
  // is its exact mean; a stalled crank (no half turn) is caught by a time limit instead.
  half_turn_sum_ += torque_nm * travel;
  half_turn_travel_ += travel;
  if (half_turn_travel_ >= kPi) {
    half_turn_mean_nm_ = half_turn_sum_ / half_turn_travel_;
    half_turn_sum_ = 0.0;
    half_turn_travel_ = 0.0;
  }
  below_exit_time_s_ = torque_nm < cfg_.sine_exit_nm ? below_exit_time_s_ + h : 0.0;
  EstimatorMode next = mode_;
  if (v < cfg_.v_min_mps) {
    next = EstimatorMode::kStandstill;  // no hysteresis needed here (sec. 5.3)
  } else if (mode_ == EstimatorMode::kSine) {
    if (half_turn_mean_nm_ < cfg_.sine_exit_nm || below_exit_time_s_ >= cfg_.sine_exit_max_s)
      next = EstimatorMode::kConstantTorque;
  } else if (half_turn_mean_nm_ > cfg_.sine_enter_nm) {
    next = EstimatorMode::kSine;
  } else {
    next = EstimatorMode::kConstantTorque;
  }
  if (next != mode_) {
    // Leaving the sine mode (or stopping) must not re-enter it on a stale mean: the exit
    // happened because the torque is low, so the mean restarts at or below the exit level.
    if (next != EstimatorMode::kSine) half_turn_mean_nm_ = std::fmin(half_turn_mean_nm_, torque_nm);
    half_turn_sum_ = 0.0;
    half_turn_travel_ = 0.0;
    below_exit_time_s_ = 0.0;
    set_mode(next);
  }
}

void Ekf::set_state(const EkfVector& x, const EkfMatrix& p, EstimatorMode mode) noexcept {
  x_ = x;
  p_ = p;
  pinned_ = {};
  active_.fill(true);
  initialised_ = true;
  steps_since_init_ = 0;
  set_mode(mode);
}

void Ekf::initialise(double crank_unwrapped, double mg1_unwrapped, const Measurement& m) noexcept {
  const DrivetrainParams& p = cfg_.drivetrain;
  x_ = EkfVector{};
  x_[kThetaSun] = mg1_unwrapped * p.k_mg1_sun;
  // Invert theta_crank = ((1+rho) theta_carrier - rho theta_sun) / K_rc.
  x_[kThetaCarrier] = (p.k_ring_crank * crank_unwrapped + p.rho * x_[kThetaSun]) / (1.0 + p.rho);
  x_[kOmegaSun] = clamp_abs(m.mg1_speed_rad_s * p.k_mg1_sun, cfg_.state_limit[kOmegaSun]);
  x_[kTorqueMg1] = clamp_abs(m.mg1_torque_nm, cfg_.state_limit[kTorqueMg1]);
  if (p.mg2_fitted && m.mg2_valid && std::isfinite(m.mg2_torque_nm))
    x_[kTorqueMg2] = clamp_abs(m.mg2_torque_nm, cfg_.state_limit[kTorqueMg2]);
  // Steady state of drivetrain.hpp: T_mg1 = K_ms rho / K_rc T_cyc.
  x_[kCycOffset] = clamp_abs(x_[kTorqueMg1] * p.k_ring_crank / (p.k_mg1_sun * p.rho),
                             cfg_.state_limit[kCycOffset]);
  x_[kCycPhase] = cfg_.phase_default_rad;
  p_ = EkfMatrix{};
  for (std::size_t i = 0; i < kEkfStates; ++i)
    p_[i][i] = cfg_.initial_sigma[i] * cfg_.initial_sigma[i];
  pinned_ = {};
  active_.fill(true);
  nis_ = {};
  rejects_ = {};
  mode_ = EstimatorMode::kStandstill;
  set_mode(EstimatorMode::kStandstill);
  initialised_ = true;
  steps_since_init_ = 0;
}

void Ekf::predict(double h) noexcept {
  const DrivetrainParams& p = cfg_.drivetrain;
  EkfVector f{};
  ekf_model(p, x_, cfg_.static_band_mps, f, a_);
  ekf_discretise(cfg_.scheme, a_, h, d_);
  // x+ = x + Gamma f(x); f and Gamma act on the four mechanical states only.
  for (std::size_t i = 0; i < 4; ++i) {
    double dx = 0.0;
    for (std::size_t k = 0; k < 4; ++k) dx += d_.gamma[i][k] * f[k];
    x_[i] += dx;
  }
  // P+ = F P F^T + Q h with F = [[Phi, Psi], [0, I]]: only rows/cols 0..3 change.
  // T = F[0:4, :] P (4 x 10).
  std::array<std::array<double, kEkfStates>, 4> t{};
  for (std::size_t i = 0; i < 4; ++i) {
    for (std::size_t k = 0; k < 4; ++k) {
      const double fik = d_.phi[i][k];
      for (std::size_t j = 0; j < kEkfStates; ++j) t[i][j] += fik * p_[k][j];
    }
    for (std::size_t k = 0; k < 6; ++k) {
      const double fik = d_.psi[i][k];
      if (fik == 0.0) continue;
      for (std::size_t j = 0; j < kEkfStates; ++j) t[i][j] += fik * p_[4 + k][j];
    }
  }
  // Top-right block (rows 0..3, cols 4..9) = T[:, 4:10]; top-left = T F[0:4, :]^T.
  for (std::size_t i = 0; i < 4; ++i) {
    for (std::size_t j = 4; j < kEkfStates; ++j) {
      p_[i][j] = t[i][j];
      p_[j][i] = t[i][j];
    }
  }
  for (std::size_t i = 0; i < 4; ++i) {
    for (std::size_t j = i; j < 4; ++j) {
      double s = 0.0;
      for (std::size_t k = 0; k < 4; ++k) s += t[i][k] * d_.phi[j][k];
      for (std::size_t k = 0; k < 6; ++k) s += t[i][4 + k] * d_.psi[j][k];
      p_[i][j] = s;
      p_[j][i] = s;
    }
  }
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    if (active_[i] || i < 4) p_[i][i] += cfg_.process_density[i] * h;
  }
}

// Scalar measurement y = hrow . x[hcol] (at most two non-zeros), processed sequentially (R is
// diagonal, so this equals the batch update). Joseph form, expanded for a scalar measurement:
//   P' = (I - k h^T) P (I - k h^T)^T + r k k^T = P - k u^T - u k^T + s k k^T,
// u = P h, s = h^T P h + r; valid for any gain, so the masked gain of frozen states keeps P
// consistent. Only the upper triangle is computed and mirrored: P stays exactly symmetric.
void Ekf::update_scalar(std::size_t channel, double innovation, const std::array<double, 2>& hrow,
                        const std::array<std::size_t, 2>& hcol, std::uint32_t& faults,
                        double extra_variance) noexcept {
  EkfVector u{};
  for (std::size_t i = 0; i < kEkfStates; ++i)
    u[i] = hrow[0] * p_[i][hcol[0]] + hrow[1] * p_[i][hcol[1]];
  const double r = cfg_.measurement_variance[channel] + extra_variance;
  const double s = hrow[0] * u[hcol[0]] + hrow[1] * u[hcol[1]] + r;
  if (!(s > 0.0) || !std::isfinite(innovation)) {
    faults |= ekf_fault::kNonFiniteMeasurement;
    return;
  }
  const double nis = innovation * innovation / s;
  nis_[channel] = nis;
  if (!(nis <= cfg_.gate_nis)) {
    ++rejects_[channel];
    faults |= ekf_fault::kGated;
    if (rejects_[channel] < cfg_.resync_after_rejects) return;
    faults |= ekf_fault::kResync;  // the filter has lost the measurement: follow it again
  }
  rejects_[channel] = 0;
  EkfVector k{};
  const double inv_s = 1.0 / s;
  for (std::size_t i = 0; i < kEkfStates; ++i) k[i] = active_[i] ? u[i] * inv_s : 0.0;
  for (std::size_t i = 0; i < kEkfStates; ++i) x_[i] += k[i] * innovation;
  // P_ij - k_i u_j - u_i k_j + s k_i k_j = P_ij - k_i z_j - u_i k_j with z = u - s k (zero on
  // the active states, u on the masked ones). Rows are computed whole (they vectorise), then
  // the upper triangle is mirrored so that P stays exactly symmetric.
  EkfVector z{};
  for (std::size_t j = 0; j < kEkfStates; ++j) z[j] = u[j] - s * k[j];
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    const double ki = k[i], ui = u[i];
    for (std::size_t j = 0; j < kEkfStates; ++j) p_[i][j] -= ki * z[j] + ui * k[j];
  }
  for (std::size_t i = 0; i < kEkfStates; ++i)
    for (std::size_t j = i + 1; j < kEkfStates; ++j) p_[j][i] = p_[i][j];
}

bool Ekf::finite() const noexcept {
  double acc = 0.0;
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    acc += x_[i] * 0.0;
    for (std::size_t j = i; j < kEkfStates; ++j) acc += p_[i][j] * 0.0;
  }
  return acc == 0.0;  // any NaN or inf turns the sum into NaN
}

// The filter sees theta_sun and theta_carrier only through the MG1 angle theta_sun / K_ms and
// the crank angle theta_crank = ((1+rho) theta_carrier - rho theta_sun) / K_rc (the measurement
// rows, and the rider torque's sin(2 theta_crank + phi) in f and A); nothing else depends on the
// angles. So subtracting n_m whole MG1 turns and n_k whole crank turns,
//   d_sun = 2 pi n_m K_ms,  d_carrier = (2 pi n_k K_rc + rho d_sun) / (1 + rho)  (Willis),
// changes every wrapped output, innovation and Jacobian entry by nothing (the crank angle by
// exactly 2 pi n_k, the MG1 angle by 2 pi n_m), and P not at all (a shift). The unwrappers move
// by the same turns so the unwrapped innovations stay identical too. n = trunc(angle / 2 pi)
// leaves both angles within one turn of zero.
void Ekf::rebase_angles() noexcept {
  if (!(std::fabs(x_[kThetaSun]) > cfg_.rebase_above_rad ||
        std::fabs(x_[kThetaCarrier]) > cfg_.rebase_above_rad))
    return;
  const DrivetrainParams& p = cfg_.drivetrain;
  const double n_m = std::trunc(x_[kThetaSun] / p.k_mg1_sun / kTwoPi);
  const double n_k = std::trunc(ekf_crank_angle_rad(p, x_) / kTwoPi);
  const double d_sun = kTwoPi * n_m * p.k_mg1_sun;
  const double d_carrier = (kTwoPi * n_k * p.k_ring_crank + p.rho * d_sun) / (1.0 + p.rho);
  x_[kThetaSun] -= d_sun;
  x_[kThetaCarrier] -= d_carrier;
  mg1_unwrap_.shift(-kTwoPi * n_m);
  crank_unwrap_.shift(-kTwoPi * n_k);
  ++rebases_;
}

void Ekf::condition(std::uint32_t& faults) noexcept {
  // Whole turns out of the angles before the bounds, so that they never reach theirs.
  if (std::isfinite(x_[kThetaSun]) && std::isfinite(x_[kThetaCarrier])) rebase_angles();
  // State bounds keep every output bounded; phi is an angle of the shape (period 2 pi).
  x_[kCycPhase] = wrap_pi(x_[kCycPhase]);
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    const double lim = cfg_.state_limit[i];
    if (std::fabs(x_[i]) > lim) {
      x_[i] = clamp_abs(x_[i], lim);
      faults |= ekf_fault::kStateClamped;
    }
  }
  // Variance band: raising a diagonal adds a PSD term; lowering one scales its row and column
  // (a congruence D P D), which keeps P positive semi-definite and symmetric.
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    if (pinned_[i]) continue;
    const double v = p_[i][i];
    if (v < cfg_.variance_min[i]) {
      p_[i][i] = cfg_.variance_min[i];
      faults |= ekf_fault::kVarianceClamped;
    } else if (v > cfg_.variance_max[i]) {
      const double c = std::sqrt(cfg_.variance_max[i] / v);
      for (std::size_t j = 0; j < kEkfStates; ++j) {
        p_[i][j] *= c;
        p_[j][i] *= c;
      }
      p_[i][i] = cfg_.variance_max[i];
      faults |= ekf_fault::kVarianceClamped;
    }
  }
}

Estimate Ekf::make_estimate(std::uint32_t faults) const noexcept {
  const DrivetrainParams& p = cfg_.drivetrain;
  Estimate e;
  e.mode = mode_;
  e.fault_bits = faults;
  if (!initialised_) return e;
  e.cyclist_torque_nm = ekf_cyclist_torque_nm(p, x_);
  e.cyclist_offset_nm = x_[kCycOffset];
  e.cyclist_max_nm = x_[kCycMax];
  e.cyclist_phase_rad = x_[kCycPhase];
  e.crank_angle_rad = ekf_crank_angle_rad(p, x_);
  e.crank_speed_rad_s = crank_speed(p, x_[kOmegaSun], x_[kOmegaCarrier]);
  e.wheel_speed_rad_s = x_[kOmegaCarrier];
  e.bike_speed_mps = x_[kOmegaCarrier] * p.wheel_radius_m;
  e.mg1_speed_rad_s = mg1_speed(p, x_[kOmegaSun]);
  e.gradient_rad = x_[kGradient];
  // 50 ticks to settle after (re)initialisation; any reset this tick invalidates.
  e.valid = steps_since_init_ >= 50 && (faults & ekf_fault::kFilterReset) == 0;
  return e;
}

Estimate Ekf::step(const Measurement& m) noexcept {
  std::uint32_t faults = 0;
  nis_ = {};
  const DrivetrainParams& p = cfg_.drivetrain;
  double h = m.dt_s;
  if (!(h > 0.0 && h <= cfg_.dt_max_s)) {  // also catches NaN
    h = cfg_.dt_nominal_s;
    faults |= ekf_fault::kBadDt;
  }
  // Wrapped sensor angles live in [0, 2 pi) (signals.hpp); anything else (NaN, inf, a corrupt
  // word) is rejected before it reaches the unwrapper, which it would offset for good.
  const auto angle_ok = [](double a) { return a >= -0.1 && a <= kTwoPi + 0.1; };
  const bool crank_ok = angle_ok(m.crank_angle_rad);
  const bool mg1_angle_ok = angle_ok(m.mg1_angle_rad);
  const double crank_u = crank_ok ? crank_unwrap_.unwrap(m.crank_angle_rad) : 0.0;
  const double mg1_u = mg1_angle_ok ? mg1_unwrap_.unwrap(m.mg1_angle_rad) : 0.0;

  if (!initialised_) {
    if (crank_ok && mg1_angle_ok && std::isfinite(m.mg1_speed_rad_s) &&
        std::isfinite(m.mg1_torque_nm)) {
      initialise(crank_u, mg1_u, m);
    } else {
      faults |= ekf_fault::kNonFiniteMeasurement;
    }
    latched_ |= faults;
    return make_estimate(faults);
  }

  predict(h);

  const double inv_kms = 1.0 / p.k_mg1_sun;
  const double gs = -p.rho / p.k_ring_crank;
  const double gc = (1.0 + p.rho) / p.k_ring_crank;
  // Angle innovations are wrapped into [-pi, pi]: equal to the unwrapped difference while the
  // unwrapper and the state agree, and immune to a slip of the unwrapper by whole turns.
  if (crank_ok) {
    update_scalar(kChCrankAngle, wrap_pi(crank_u - ekf_crank_angle_rad(p, x_)), {gs, gc},
                  {kThetaSun, kThetaCarrier}, faults);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (mg1_angle_ok) {
    update_scalar(kChMg1Angle, wrap_pi(mg1_u - x_[kThetaSun] * inv_kms), {inv_kms, 0.0},
                  {kThetaSun, kThetaSun}, faults);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  // Sec. 5.1: the sensorless speed and torque are poor below 10 rpm (their bias, EkfConfig).
  const double mg1_w =
      std::isfinite(m.mg1_speed_rad_s) ? m.mg1_speed_rad_s : x_[kOmegaSun] * inv_kms;
  const double low = std::fmax(0.0, 1.0 - std::fabs(mg1_w) / cfg_.low_speed_rad_s);
  const double low_speed_var =
      low * low * cfg_.low_speed_speed_sigma_rad_s * cfg_.low_speed_speed_sigma_rad_s;
  const double low_torque_var =
      low * low * cfg_.low_speed_torque_sigma_nm * cfg_.low_speed_torque_sigma_nm;
  if (std::isfinite(m.mg1_speed_rad_s)) {
    update_scalar(kChMg1Speed, m.mg1_speed_rad_s - x_[kOmegaSun] * inv_kms, {inv_kms, 0.0},
                  {kOmegaSun, kOmegaSun}, faults, low_speed_var);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (std::isfinite(m.mg1_torque_nm)) {
    update_scalar(kChMg1Torque, m.mg1_torque_nm - x_[kTorqueMg1], {1.0, 0.0},
                  {kTorqueMg1, kTorqueMg1}, faults, low_torque_var);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (p.mg2_fitted && m.mg2_valid) {
    if (std::isfinite(m.mg2_torque_nm)) {
      update_scalar(kChMg2Torque, m.mg2_torque_nm - x_[kTorqueMg2], {1.0, 0.0},
                    {kTorqueMg2, kTorqueMg2}, faults);
    } else {
      faults |= ekf_fault::kNonFiniteMeasurement;
    }
  }

  update_modes(h);
  condition(faults);
  if (!finite()) {
    // Cannot happen with finite inputs and the bounds above; if it does, start again from the
    // next measurement rather than hand out NaN.
    reset();
    faults |= ekf_fault::kFilterReset;
    latched_ |= faults;
    return make_estimate(faults);
  }
  if (steps_since_init_ < 0xFFFFFFFFU) ++steps_since_init_;
  latched_ |= faults;
  return make_estimate(faults);
}

}  // namespace ebike::cvt
