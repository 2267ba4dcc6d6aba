// Fakes for the CVT drivetrain tests of tests/daemon: in-test CVT strategies (a constant
// command that misbehaves on request, and the cadence law of ebike/cvt/control.hpp in either
// numeric) and a CVT backend that feeds garbage. The misbehaving strategy shares its script,
// name and parameter with the torque one (ScriptedStrategyBase, daemon_test_support.hpp).
//
// Conventions
// - Signs and units as ebike/cvt/signals.hpp (positive = forward; MG1 rad/s, MG2 N·m); fixed
//   commands in the Q formats of ebike/fixed/cvt/signals.hpp.
// - Tick-path members (step/reset/read/write) never allocate: the allocation test runs them on
//   the loop thread.
#pragma once

#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "daemon_test_support.hpp"
#include "ebike/assistd/backend.hpp"
#include "ebike/assistd/strategy.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host_convert.hpp"

namespace ebike::assistd::test {

enum class CvtMisbehaviour { kNone, kFault, kNaN, kInfinity, kOutOfRange };

// The torque entry points of a CVT-only in-test strategy: never called on a CVT loop.
class CvtOnlyStrategy : public Strategy {
 public:
  StrategyStatus step_float(const law::AssistInput<flt::Numerics>&,
                            law::AssistCommand<flt::Numerics>& out) noexcept override {
    out = {};
    return StrategyStatus::kFault;
  }
  StrategyStatus step_fixed(const law::AssistInput<fixed::Numerics>&,
                            law::AssistCommand<fixed::Numerics>& out) noexcept override {
    out = {};
    return StrategyStatus::kFault;
  }
  StrategyStatus reset_float(const law::AssistSeed<flt::Numerics>&) noexcept override {
    return StrategyStatus::kFault;
  }
  StrategyStatus reset_fixed(const law::AssistSeed<fixed::Numerics>&) noexcept override {
    return StrategyStatus::kFault;
  }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
};

// Asks for a constant (MG1 speed, MG2 torque); from step `after_steps` on it misbehaves as told.
// Records the seed of its last reset and the last estimate it saw.
class ScriptedCvtStrategy final : public ScriptedStrategyBase<CvtOnlyStrategy, CvtMisbehaviour> {
 public:
  ScriptedCvtStrategy(std::string name, double mg1_rad_s, double mg2_nm,
                      Numeric numeric = Numeric::kFloat)
      : ScriptedStrategyBase(std::move(name), numeric, "mg2_nm", mg2_nm),
        mg1_rad_s_(mg1_rad_s),
        mg2_nm_(mg2_nm) {}

  std::atomic<double> seed_mg2_nm{-1.0};
  std::atomic<double> seed_mg1_rad_s{-1.0};
  std::atomic<double> last_crank_angle_rad{-1.0};

  StrategyStatus step_cvt_float(const pluginhost::CvtInputFloat& in,
                                cvt::Command& out) noexcept override {
    last_crank_angle_rad.store(in.estimate.crank_angle_rad);
    double mg1 = mg1_rad_s_;
    double mg2 = mg2_nm_;
    const StrategyStatus s = apply(mg1, mg2);
    out = cvt::Command{mg1, mg2};
    return s;
  }
  StrategyStatus step_cvt_fixed(const pluginhost::CvtInputFixed& in,
                                fixed::cvt::Command& out) noexcept override {
    last_crank_angle_rad.store(in.estimate.crank_angle.to_radians());
    double mg1 = mg1_rad_s_;
    double mg2 = mg2_nm_;
    const StrategyStatus s = apply(mg1, mg2);
    // A Q word cannot be NaN: as the plugin host's converter, NaN and ±inf saturate
    // (fixed::from_measurement), which the fixed limiter's fault range catches.
    out.mg1_speed_target_rad_s = fixed::from_measurement<fixed::cvt::MotorSpeed>(mg1);
    out.mg2_torque_target_nm = fixed::from_measurement<fixed::cvt::Torque>(mg2);
    return s;
  }
  StrategyStatus reset_cvt_float(const pluginhost::CvtSeedFloat& seed) noexcept override {
    seed_mg2_nm.store(seed.last_command.mg2_torque_target_nm);
    seed_mg1_rad_s.store(seed.last_command.mg1_speed_target_rad_s);
    resets.fetch_add(1);
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_cvt_fixed(const pluginhost::CvtSeedFixed& seed) noexcept override {
    seed_mg2_nm.store(seed.last_command.mg2_torque_target_nm.to_double());
    seed_mg1_rad_s.store(seed.last_command.mg1_speed_target_rad_s.to_double());
    resets.fetch_add(1);
    return StrategyStatus::kOk;
  }

 private:
  StrategyStatus apply(double& mg1, double& mg2) noexcept {
    if (!misbehaves(count_step())) return StrategyStatus::kOk;
    switch (misbehaviour) {
      case CvtMisbehaviour::kFault:
        return StrategyStatus::kFault;
      case CvtMisbehaviour::kNaN:
        mg1 = std::numeric_limits<double>::quiet_NaN();
        mg2 = std::numeric_limits<double>::quiet_NaN();
        break;
      case CvtMisbehaviour::kInfinity:
        mg2 = std::numeric_limits<double>::infinity();
        break;
      case CvtMisbehaviour::kOutOfRange:
        mg2 = 1e6;
        break;
      case CvtMisbehaviour::kNone:
        break;
    }
    return StrategyStatus::kOk;
  }

  double mg1_rad_s_;
  double mg2_nm_;
};

// The cadence / support law of seed 002 sec. 3.3 (ebike/cvt/control.hpp and its fixed twin) as
// an in-test strategy: what the cvt_cadence plugin wraps, without the plugin host.
class CadenceCvtStrategy final : public CvtOnlyStrategy {
 public:
  CadenceCvtStrategy(const cvt::CadenceControlParams& params, Numeric numeric)
      : numeric_(numeric), float_law_(params), fixed_law_(fixed::host::to_fixed(params)) {}

  StrategyStatus step_cvt_float(const pluginhost::CvtInputFloat& in,
                                cvt::Command& out) noexcept override {
    out = float_law_.step(in.estimate);
    return StrategyStatus::kOk;
  }
  StrategyStatus step_cvt_fixed(const pluginhost::CvtInputFixed& in,
                                fixed::cvt::Command& out) noexcept override {
    out = fixed_law_.step(in.estimate);
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_cvt_float(const pluginhost::CvtSeedFloat& seed) noexcept override {
    float_law_.reset(seed.last_input.estimate);
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_cvt_fixed(const pluginhost::CvtSeedFixed& seed) noexcept override {
    fixed_law_.reset(seed.last_input.estimate);
    return StrategyStatus::kOk;
  }
  [[nodiscard]] std::string_view name() const noexcept override { return "in_test_cadence"; }
  [[nodiscard]] Numeric numeric() const noexcept override { return numeric_; }
  [[nodiscard]] const ParamValues& params() const noexcept override { return params_; }

 private:
  Numeric numeric_;
  cvt::CadenceController float_law_;
  fixed::cvt::CadenceController fixed_law_;
  ParamValues params_;
};

// A CVT backend whose measurements cycle through NaN, ±inf, huge and plausible values on every
// channel, and whose dt is garbage too; records the largest |command| it was given and whether
// any was non-finite.
class GarbageCvtBackend final : public Backend {
 public:
  void read(BackendFrame& frame) noexcept override { frame.valid = false; }
  void write(double) noexcept override {}
  void read_cvt(CvtFrame& frame) noexcept override {
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    constexpr double kInf = std::numeric_limits<double>::infinity();
    static constexpr double kValues[] = {kNaN, kInf, -kInf, 1e300, -1e300, 0.5, 3.0, 1e9, -7.0};
    const std::uint64_t n = reads.fetch_add(1);
    const auto pick = [&](std::uint64_t salt) {
      return kValues[(n * 7 + salt * 3) % (sizeof(kValues) / sizeof(kValues[0]))];
    };
    frame.measurement.crank_angle_rad = pick(1);
    frame.measurement.mg1_angle_rad = pick(2);
    frame.measurement.mg1_speed_rad_s = pick(3);
    frame.measurement.mg1_torque_nm = pick(4);
    frame.measurement.mg2_torque_nm = pick(5);
    frame.measurement.mg2_valid = (n % 2) == 0;
    frame.measurement.dt_s = (n % 5) == 0 ? pick(6) : 1e-3;
    frame.brake = (n % 11) == 0;
    frame.valid = true;
  }
  void write_cvt(const cvt::Command& command) noexcept override {
    const double mg1 = command.mg1_speed_target_rad_s;
    const double mg2 = command.mg2_torque_target_nm;
    if (!std::isfinite(mg1) || !std::isfinite(mg2)) non_finite.store(true);
    if (std::fabs(mg1) > max_abs_mg1.load()) max_abs_mg1.store(std::fabs(mg1));
    if (std::fabs(mg2) > max_abs_mg2.load()) max_abs_mg2.store(std::fabs(mg2));
    writes.fetch_add(1);
  }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
  [[nodiscard]] BackendStatus status() const override { return {true, false, 0, "garbage"}; }
  [[nodiscard]] const char* name() const noexcept override { return "garbage_cvt"; }

  std::atomic<std::uint64_t> reads{0};
  std::atomic<std::uint64_t> writes{0};
  std::atomic<bool> non_finite{false};
  std::atomic<double> max_abs_mg1{0.0};
  std::atomic<double> max_abs_mg2{0.0};
};

}  // namespace ebike::assistd::test
