// ControlLoop on the CVT drivetrain: the drive-free safe mode reaches the motors. The MG1 torque
// cap the CVT limiter sets (Command::mg1_torque_limit_nm, docs/cvt-control.md "CVT safety
// limiter") is what cvt_sim's plant gets on the tick of a strategy fault, and stop() leaves MG1
// free (cap 0) and MG2 off (docs/daemon.md "CVT drivetrain"). Both numerics.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "cvt_test_support.hpp"
#include "daemon_test_support.hpp"
#include "ebike/assistd/backends.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/cvt_safe_strategy.hpp"
#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/limiter.hpp"

namespace ebike::assistd {
namespace {

using test::CvtMisbehaviour;
using test::ScriptedCvtStrategy;

constexpr std::uint32_t kPeriodUs = 1000;  // the CVT loops' 1 kHz
constexpr std::uint32_t kStrategyFaultBit = 1u << 29;

// cvt_sim that also keeps every command it was written (fixed-size: no allocation on the tick).
class RecordingCvtSim final : public Backend {
 public:
  static constexpr std::size_t kMaxWrites = 4000;

  explicit RecordingCvtSim(const cvt::Scenario& s) : inner_(s, false) {}

  void read(BackendFrame& frame) noexcept override { frame.valid = false; }
  void write(double /*motor_torque_nm*/) noexcept override {}
  void read_cvt(CvtFrame& frame) noexcept override { inner_.read_cvt(frame); }
  void write_cvt(const cvt::Command& command) noexcept override {
    const std::size_t n = writes_.load(std::memory_order_relaxed);
    if (n < kMaxWrites) {
      commands_[n] = command;
      // The sim's true wheel speed at the write: what the safe cap's power bound refers to.
      wheel_rad_s_[n] = inner_.bike_speed_mps() / cvt::DrivetrainParams{}.wheel_radius_m;
    }
    last_ = command;
    inner_.write_cvt(command);
    writes_.store(n + 1, std::memory_order_release);
  }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
  [[nodiscard]] cvt::DrivetrainParams cvt_drivetrain() const override {
    return inner_.cvt_drivetrain();
  }
  [[nodiscard]] BackendStatus status() const override { return inner_.status(); }
  [[nodiscard]] const char* name() const noexcept override { return "recording_cvt_sim"; }

  // Read after the loop has stopped (the loop thread has joined).
  [[nodiscard]] std::size_t writes() const noexcept {
    return writes_.load(std::memory_order_acquire);
  }
  [[nodiscard]] const cvt::Command& command(std::size_t n) const noexcept { return commands_[n]; }
  [[nodiscard]] double wheel_rad_s(std::size_t n) const noexcept { return wheel_rad_s_[n]; }
  [[nodiscard]] const cvt::Command& last() const noexcept { return last_; }

 private:
  CvtSimBackend inner_;
  std::atomic<std::size_t> writes_{0};
  std::array<cvt::Command, kMaxWrites> commands_{};
  std::array<double, kMaxWrites> wheel_rad_s_{};
  cvt::Command last_{};
};

cvt::Scenario uphill() {
  cvt::Scenario s = cvt::scenarios::uphill_constant();
  s.dt_s = static_cast<double>(kPeriodUs) * 1e-6;
  s.duration_s = 3.0;
  return s;
}

// The fault cases' loop: a CVT strategy that faults after 300 steps, the cvt_safe fallback.
std::unique_ptr<ControlLoop> faulting_loop(Backend& backend, Numeric numeric) {
  auto bad = std::make_unique<ScriptedCvtStrategy>("bad", 0.0, 6.0, numeric);
  bad->misbehaviour = CvtMisbehaviour::kFault;
  bad->after_steps = 300;
  return std::make_unique<ControlLoop>(test::test_loop_config(kPeriodUs, numeric), backend,
                                       std::move(bad), std::make_unique<CvtSafeStrategy>(numeric));
}

class CvtSafeModeLoopTest : public ::testing::TestWithParam<Numeric> {};

// GIVEN a CVT strategy on cvt_sim (uphill at 12 km/h) that faults after 300 steps WHEN the loop
// runs THEN on the fault's own tick the motors get the safe-mode cap (the stop torque, below the
// 12 N·m of the ticks before), and after the stop window at most P_safe / |w_fw| (+ 5 %: the sim's
// speed against the estimate's), while the cvt_safe fallback runs
TEST_P(CvtSafeModeLoopTest, StrategyFaultCapsMg1OnTheSameTick) {
  const cvt::CvtLimiterParams lp{};
  RecordingCvtSim backend(uphill());
  const std::unique_ptr<ControlLoop> looped = faulting_loop(backend, GetParam());
  ControlLoop& loop = *looped;
  loop.start();
  std::vector<TelemetryRecord> records;
  ASSERT_TRUE(test::wait_for(
      [&] {
        test::drain(loop.telemetry(), records);
        return loop.status().fallback_active && loop.cycles() > 800;
      },
      std::chrono::seconds(20)));
  loop.stop();
  test::drain(loop.telemetry(), records);
  std::size_t fault = 0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    if ((records[i].fault_bits & kStrategyFaultBit) != 0u) {
      fault = i;
      break;
    }
  }
  ASSERT_GT(fault, 0u);
  // One write_cvt per tick, in cycle order: the record's cycle is its write.
  const auto tick = static_cast<std::size_t>(records[fault].cycle);
  ASSERT_LT(tick + 400, backend.writes());
  EXPECT_EQ(backend.command(tick - 1).mg1_torque_limit_nm, lp.mg1_max_torque_nm);
  // 12 km/h: |w_fw| = 14.6 x 9.5 rad/s = 139 rad/s, P_safe / |w_fw| = 0.18 N·m < T_stop.
  const double q = 0x1p-23;  // one Q8_23 LSB: the fixed words
  EXPECT_NEAR(backend.command(tick).mg1_torque_limit_nm, lp.mg1_safe_stop_torque_nm, q);
  EXPECT_EQ(backend.command(tick).mg2_torque_target_nm, 0.0);
  const cvt::DrivetrainParams d{};
  for (std::size_t n = tick; n < tick + 400; ++n) {
    const cvt::Command& c = backend.command(n);
    ASSERT_LE(c.mg1_torque_limit_nm, lp.mg1_safe_stop_torque_nm + q) << n;
    if (n >= tick + 210) {
      const double w_fw = cvt::freewheel_mg1_per_wheel(d) * std::fabs(backend.wheel_rad_s(n));
      ASSERT_LE(c.mg1_torque_limit_nm, 1.05 * lp.safe_drive_power_w / w_fw) << n;
    }
  }
}

// GIVEN a CVT strategy riding on cvt_sim WHEN the loop is stopped THEN the last command the motors
// got is the drive-free one: MG2 0 and MG1 free (torque cap 0)
TEST_P(CvtSafeModeLoopTest, StopLeavesMg1Free) {
  RecordingCvtSim backend(uphill());
  ControlLoop loop(test::test_loop_config(kPeriodUs, GetParam()), backend,
                   std::make_unique<ScriptedCvtStrategy>("good", 0.0, 6.0, GetParam()),
                   std::make_unique<CvtSafeStrategy>(GetParam()));
  loop.start();
  ASSERT_TRUE(test::wait_for([&] { return loop.cycles() > 200; }, std::chrono::seconds(20)));
  loop.stop();
  ASSERT_GT(backend.writes(), 200u);
  // While it ran the motors had the full cap and the support.
  const cvt::Command& riding = backend.command(150);
  EXPECT_EQ(riding.mg1_torque_limit_nm, cvt::CvtLimiterParams{}.mg1_max_torque_nm);
  EXPECT_GT(riding.mg2_torque_target_nm, 1.0);
  EXPECT_EQ(backend.last().mg1_torque_limit_nm, 0.0);
  EXPECT_EQ(backend.last().mg2_torque_target_nm, 0.0);
}

// GIVEN a CVT strategy on cvt_sim (uphill at 12 km/h) that faults after 300 steps WHEN the loop
// runs through normal mode, the fault's stop window and the safe mode after it, and is stopped
// THEN every telemetry record's MG1 torque cap equals the cap that tick's write_cvt carried, its
// state reads full (12 N·m) before the fault, stop (T_stop: P_safe / |w_fw| = 0.18 N·m is below it
// at 12 km/h) for exactly the window's 200 ticks, then safe; status shows the same in normal mode
// and in the window, and after stop() the drive-free write: 0 N·m, free
TEST_P(CvtSafeModeLoopTest, TelemetryAndStatusReportTheCapTheMotorsGot) {
  const cvt::CvtLimiterParams lp{};
  const double q = 0x1p-23;  // one Q8_23 LSB: the fixed words
  const auto window = static_cast<std::size_t>(
      std::llround(lp.safe_stop_time_s / (static_cast<double>(kPeriodUs) * 1e-6)));
  RecordingCvtSim backend(uphill());
  const std::unique_ptr<ControlLoop> looped = faulting_loop(backend, GetParam());
  ControlLoop& loop = *looped;
  loop.start();
  std::vector<TelemetryRecord> records;
  ASSERT_TRUE(test::wait_for([&] { return loop.cycles() > 100; }, std::chrono::seconds(20)));
  const CvtLoopStatus normal = loop.status().cvt;
  // The first status that shows the window (polled every 0.2 ms: near the window's start).
  CvtLoopStatus in_window{};
  ASSERT_TRUE(test::wait_for(
      [&] {
        test::drain(loop.telemetry(), records);
        in_window = loop.status().cvt;
        return in_window.mg1_torque_cap_state == Mg1CapState::kStop;
      },
      std::chrono::seconds(20)));
  ASSERT_TRUE(test::wait_for(
      [&] {
        test::drain(loop.telemetry(), records);
        return loop.cycles() > 900;
      },
      std::chrono::seconds(20)));
  loop.stop();
  test::drain(loop.telemetry(), records);
  const CvtLoopStatus stopped = loop.status().cvt;

  EXPECT_EQ(normal.mg1_torque_cap_nm, lp.mg1_max_torque_nm);
  EXPECT_EQ(normal.mg1_torque_cap_state, Mg1CapState::kFull);
  EXPECT_NEAR(in_window.mg1_torque_cap_nm, lp.mg1_safe_stop_torque_nm, q);
  EXPECT_EQ(stopped.mg1_torque_cap_nm, 0.0);
  EXPECT_EQ(stopped.mg1_torque_cap_state, Mg1CapState::kFree);
  EXPECT_EQ(stopped.mg1_torque_cap_nm, backend.last().mg1_torque_limit_nm);

  ASSERT_GT(records.size(), 800u);
  std::size_t fault = 0;
  for (const TelemetryRecord& r : records) {
    const auto n = static_cast<std::size_t>(r.cycle);
    ASSERT_LT(n, backend.writes());
    ASSERT_EQ(r.cvt_mg1_torque_cap_nm, backend.command(n).mg1_torque_limit_nm) << n;
    if (fault == 0 && (r.fault_bits & kStrategyFaultBit) != 0u) fault = n;
  }
  ASSERT_GT(fault, 0u);
  for (const TelemetryRecord& r : records) {
    const auto n = static_cast<std::size_t>(r.cycle);
    if (n < fault) {
      ASSERT_EQ(r.cvt_mg1_torque_cap_state, Mg1CapState::kFull) << n;
      ASSERT_EQ(r.cvt_mg1_torque_cap_nm, lp.mg1_max_torque_nm) << n;
    } else if (n < fault + window) {
      ASSERT_EQ(r.cvt_mg1_torque_cap_state, Mg1CapState::kStop) << n;
      ASSERT_NEAR(r.cvt_mg1_torque_cap_nm, lp.mg1_safe_stop_torque_nm, q) << n;
    } else {
      ASSERT_EQ(r.cvt_mg1_torque_cap_state, Mg1CapState::kSafe) << n;
      ASSERT_LT(r.cvt_mg1_torque_cap_nm, lp.mg1_safe_stop_torque_nm) << n;
      ASSERT_GT(r.cvt_mg1_torque_cap_nm, 0.0) << n;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Numerics, CvtSafeModeLoopTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const auto& param_info) {
                           return std::string(to_string(param_info.param));
                         });

}  // namespace
}  // namespace ebike::assistd
