// ns per step of the seed 002 EKF (ebike/cvt/ekf.hpp) for each discretisation scheme, beside a
// straightforward dense implementation of the same filter with Eigen dynamic-size matrices
// (written here: the baseline), measured in the same run. Both replay the same pre-generated
// measurement ring (a cruise at 5 m/s, 70 rpm, a sine rider torque), so the per-step work is
// the same filter on the same data; the ratio dense / structured is the speed-up.
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <cstddef>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

#include "ebike/cvt/ekf.hpp"
#include "ebike/fixed/cvt/ekf.hpp"
#include "ebike/fixed/cvt/ekf_simd.hpp"
#include "ebike/fixed/host/cvt_ekf_convert.hpp"

namespace {

using namespace ebike::cvt;

constexpr std::size_t kRing = 4096;
constexpr double kTwoPi = 6.283185307179586;

double wrap_2pi(double a) {
  const double w = std::fmod(a, kTwoPi);
  return w < 0.0 ? w + kTwoPi : w;
}

// A kinematic cruise: carrier at 5 m/s, crank at 70 rpm (Willis fixes the sun), the MG1 torque
// at the steady-state balance of the rider's sine, sensor quantisation and noise as sec. 5.1.
const std::vector<Measurement>& ring() {
  static const std::vector<Measurement> r = [] {
    const DrivetrainParams p{};
    std::vector<Measurement> v(kRing);
    std::mt19937 rng(42);
    std::normal_distribution<double> g(0.0, 1.0);
    const double wc = 5.0 / p.wheel_radius_m, wk = 7.33;
    const double ws = ((1.0 + p.rho) * wc - p.k_ring_crank * wk) / p.rho;
    for (std::size_t i = 0; i < kRing; ++i) {
      const double t = static_cast<double>(i) * 1e-3;
      const double crank = wk * t, sun = ws * t;
      const double tcyc = 30.0 + 60.0 * (0.5 * std::sin(2.0 * crank - 0.5) + 0.5);
      Measurement& m = v[i];
      m.crank_angle_rad = wrap_2pi(std::floor(crank / (kTwoPi / 100)) * (kTwoPi / 100));
      m.mg1_angle_rad = wrap_2pi(std::floor(sun / p.k_mg1_sun / (kTwoPi / 48)) * (kTwoPi / 48));
      m.mg1_speed_rad_s = ws / p.k_mg1_sun + 0.316 * g(rng);
      m.mg1_torque_nm = p.k_mg1_sun * p.rho / p.k_ring_crank * tcyc + 0.0316 * g(rng);
      m.mg2_torque_nm = 10.0 + 0.0316 * g(rng);
      m.mg2_valid = true;
      m.dt_s = 1e-3;
    }
    return v;
  }();
  return r;
}

// ---- The dense baseline: the same model, Jacobian and schemes, written the obvious way. ----
class DenseEkf {
 public:
  explicit DenseEkf(Discretisation scheme) : scheme_(scheme) {
    x_ = Eigen::VectorXd::Zero(10);
    p_ = Eigen::MatrixXd::Identity(10, 10);
    q_ = Eigen::MatrixXd::Zero(10, 10);
    const EkfConfig cfg;
    for (Eigen::Index i = 0; i < 10; ++i)
      q_(i, i) = cfg.process_density[static_cast<std::size_t>(i)];
    r_ = Eigen::MatrixXd::Zero(5, 5);
    for (Eigen::Index i = 0; i < 5; ++i)
      r_(i, i) = cfg.measurement_variance[static_cast<std::size_t>(i)];
    h_ = Eigen::MatrixXd::Zero(5, 10);
    h_(0, 0) = -p_d_.rho / p_d_.k_ring_crank;
    h_(0, 1) = (1.0 + p_d_.rho) / p_d_.k_ring_crank;
    h_(1, 0) = 1.0 / p_d_.k_mg1_sun;
    h_(2, 2) = 1.0 / p_d_.k_mg1_sun;
    h_(3, 7) = 1.0;
    h_(4, 8) = 1.0;
    x_(kOmegaSun) = 10.0;
    x_(kOmegaCarrier) = 14.0;
    x_(kCycOffset) = 30.0;
    x_(kCycMax) = 60.0;
  }

  double step(const Measurement& m) {
    const double h = m.dt_s;
    EkfVector xs{};
    for (std::size_t i = 0; i < 10; ++i) xs[i] = x_(static_cast<Eigen::Index>(i));
    EkfMatrix am{};
    ekf_jacobian(p_d_, xs, 0.05, am);
    const EkfVector fa = ekf_dynamics(p_d_, xs, 0.05);
    Eigen::MatrixXd a(10, 10);
    Eigen::VectorXd f(10);
    for (Eigen::Index i = 0; i < 10; ++i) {
      f(i) = fa[static_cast<std::size_t>(i)];
      for (Eigen::Index j = 0; j < 10; ++j)
        a(i, j) = am[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
    }
    const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(10, 10);
    Eigen::MatrixXd fm, gm;
    switch (scheme_) {
      case Discretisation::kExplicitEuler:
        fm = eye + h * a;
        gm = h * eye;
        break;
      case Discretisation::kImplicitEuler:
        fm = (eye - h * a).inverse();
        gm = h * fm;
        break;
      case Discretisation::kTustin: {
        const Eigen::MatrixXd n = (eye - 0.5 * h * a).inverse();
        fm = n * (eye + 0.5 * h * a);
        gm = h * n;
        break;
      }
      case Discretisation::kZoh:
      default: {
        // Sec. 3.2.2 literally: the (n+1) x (n+1) augmented exponential.
        Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(11, 11);
        aug.topLeftCorner(10, 10) = a * h;
        aug.topRightCorner(10, 1) = (f - a * x_) * h;
        const Eigen::MatrixXd e = aug.exp();
        fm = e.topLeftCorner(10, 10);
        x_ = fm * x_ + e.topRightCorner(10, 1);
        gm.resize(0, 0);
        break;
      }
    }
    if (gm.size() != 0) x_ += gm * f;
    p_ = fm * p_ * fm.transpose() + q_ * h;
    Eigen::VectorXd y(5);
    y << m.crank_angle_rad, m.mg1_angle_rad, m.mg1_speed_rad_s, m.mg1_torque_nm, m.mg2_torque_nm;
    Eigen::VectorXd nu = y - h_ * x_;
    nu(0) = std::remainder(nu(0), kTwoPi);
    nu(1) = std::remainder(nu(1), kTwoPi);
    const Eigen::MatrixXd s = h_ * p_ * h_.transpose() + r_;
    const Eigen::MatrixXd k = p_ * h_.transpose() * s.inverse();
    x_ += k * nu;
    const Eigen::MatrixXd ikh = eye - k * h_;
    p_ = ikh * p_ * ikh.transpose() + k * r_ * k.transpose();
    p_ = 0.5 * (p_ + p_.transpose());
    return x_(kCycOffset);
  }

 private:
  Discretisation scheme_;
  DrivetrainParams p_d_{};
  Eigen::VectorXd x_;
  Eigen::MatrixXd p_, q_, r_, h_;
};

void run_structured(benchmark::State& state, Discretisation scheme) {
  const auto& in = ring();
  EkfConfig cfg;
  cfg.scheme = scheme;
  Ekf ekf(cfg);
  std::size_t i = 0;
  for (auto _ : state) {
    const Estimate e = ekf.step(in[i]);
    benchmark::DoNotOptimize(e);
    i = (i + 1) % kRing;
  }
}

void run_dense(benchmark::State& state, Discretisation scheme) {
  const auto& in = ring();
  DenseEkf ekf(scheme);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ekf.step(in[i]));
    i = (i + 1) % kRing;
  }
}

// The fixed twin on the same ring, converted once before timing (every scheme; the fixed ZOH
// entry measures whatever the fixed filter runs for kZoh: docs/cvt-estimator.md "Speed").
const std::vector<ebike::fixed::host::FixedEkfInput>& fixed_ring() {
  static const std::vector<ebike::fixed::host::FixedEkfInput> in = [] {
    std::vector<ebike::fixed::host::FixedEkfInput> v;
    v.reserve(kRing);
    for (const Measurement& m : ring()) v.push_back(ebike::fixed::host::to_fixed_ekf_input(m));
    return v;
  }();
  return in;
}

// generic: the generic kernels forced on x86-64 (ebike/fixed/cvt/ekf_simd.hpp), i.e. what a CPU
// without AVX-512 runs; otherwise the path the filter chose itself.
void run_fixed(benchmark::State& state, Discretisation scheme, bool generic = false) {
  const auto& in = fixed_ring();
  EkfConfig cfg;
  cfg.scheme = scheme;
  ebike::fixed::cvt::Ekf ekf(ebike::fixed::host::to_fixed(cfg));
#if EBIKE_FIXED_EKF_SIMD
  if (generic) ebike::fixed::cvt::detail::EkfKernelAccess::use_simd(ekf, false);
  state.counters["simd"] = ebike::fixed::cvt::detail::EkfKernelAccess::uses_simd(ekf) ? 1 : 0;
#else
  if (generic) state.SkipWithError("no vector path on this target");
#endif
  std::size_t i = 0;
  for (auto _ : state) {
    const ebike::fixed::cvt::Estimate e = ekf.step(in[i].m, in[i].invalid);
    benchmark::DoNotOptimize(e);
    i = (i + 1) % kRing;
  }
}

void BM_EkfFixed_ExplicitEuler(benchmark::State& s) {
  run_fixed(s, Discretisation::kExplicitEuler);
}
void BM_EkfFixed_ImplicitEuler(benchmark::State& s) {
  run_fixed(s, Discretisation::kImplicitEuler);
}
void BM_EkfFixed_Tustin(benchmark::State& s) { run_fixed(s, Discretisation::kTustin); }
void BM_EkfFixed_Zoh(benchmark::State& s) { run_fixed(s, Discretisation::kZoh); }
void BM_EkfFixedGeneric_ExplicitEuler(benchmark::State& s) {
  run_fixed(s, Discretisation::kExplicitEuler, true);
}
void BM_EkfFixedGeneric_ImplicitEuler(benchmark::State& s) {
  run_fixed(s, Discretisation::kImplicitEuler, true);
}
void BM_EkfFixedGeneric_Tustin(benchmark::State& s) { run_fixed(s, Discretisation::kTustin, true); }

void BM_EkfFloat_Zoh(benchmark::State& s) { run_structured(s, Discretisation::kZoh); }
void BM_EkfFloat_ExplicitEuler(benchmark::State& s) {
  run_structured(s, Discretisation::kExplicitEuler);
}
void BM_EkfFloat_ImplicitEuler(benchmark::State& s) {
  run_structured(s, Discretisation::kImplicitEuler);
}
void BM_EkfFloat_Tustin(benchmark::State& s) { run_structured(s, Discretisation::kTustin); }
void BM_EkfDense_Zoh(benchmark::State& s) { run_dense(s, Discretisation::kZoh); }
void BM_EkfDense_ExplicitEuler(benchmark::State& s) {
  run_dense(s, Discretisation::kExplicitEuler);
}
void BM_EkfDense_ImplicitEuler(benchmark::State& s) {
  run_dense(s, Discretisation::kImplicitEuler);
}
void BM_EkfDense_Tustin(benchmark::State& s) { run_dense(s, Discretisation::kTustin); }

BENCHMARK(BM_EkfFloat_Zoh);
BENCHMARK(BM_EkfFloat_ExplicitEuler);
BENCHMARK(BM_EkfFloat_ImplicitEuler);
BENCHMARK(BM_EkfFloat_Tustin);
BENCHMARK(BM_EkfDense_Zoh);
BENCHMARK(BM_EkfDense_ExplicitEuler);
BENCHMARK(BM_EkfDense_ImplicitEuler);
BENCHMARK(BM_EkfDense_Tustin);
BENCHMARK(BM_EkfFixed_ExplicitEuler);
BENCHMARK(BM_EkfFixed_ImplicitEuler);
BENCHMARK(BM_EkfFixed_Tustin);
BENCHMARK(BM_EkfFixed_Zoh);
BENCHMARK(BM_EkfFixedGeneric_ExplicitEuler);
BENCHMARK(BM_EkfFixedGeneric_ImplicitEuler);
BENCHMARK(BM_EkfFixedGeneric_Tustin);

}  // namespace
