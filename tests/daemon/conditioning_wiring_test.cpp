// The input-conditioning stage on the daemon's tick (conditioning.enabled): the sim backend's
// raw readings through the float and fixed stages, a torque sensor that goes open circuit,
// the configuration key and the disabled path.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "daemon_test_support.hpp"
#include "ebike/assistd/config.hpp"
#include "ebike/assistd/daemon.hpp"

namespace ebike::assistd {
namespace {

using namespace std::chrono_literals;

constexpr std::uint32_t kCalibrating = law::fault_bit(law::FaultCode::kTorqueCalibrating);
constexpr std::uint32_t kOpen = law::fault_bit(law::FaultCode::kTorqueOpen);

// A rider at 60 rpm and 15 km/h seen through the raw sensors (default ConditioningParams: zero
// 573 counts, 1065 counts per 40 N·m, 96 PAS edges per turn, 120 Hall edges per wheel turn of
// 0.35 m): no pushing for the first 300 ms (the stage learns the zero), then 30 ± 10 N·m.
// open_circuit: the torque ADC reads 0 (a cut wire). The SI fields hold the same ride.
class RawRiderBackend final : public Backend {
 public:
  explicit RawRiderBackend(std::uint32_t period_us) : period_us_(period_us) {}

  void read(BackendFrame& frame) noexcept override {
    const std::uint64_t n = reads_.fetch_add(1);
    const double t_s = static_cast<double>(n) * static_cast<double>(period_us_) * 1e-6;
    const double crank_rad = 2.0 * std::numbers::pi * t_s;  // 1 turn/s
    const double wheel_mps = 4.2;
    const double torque_nm = t_s < 0.3 ? 0.0 : 30.0 + 10.0 * std::sin(2.0 * crank_rad);
    frame.time_us = static_cast<std::uint64_t>(t_s * 1e6);
    frame.pedal_torque_nm = torque_nm;
    frame.crank_angle_rad = std::fmod(crank_rad, 2.0 * std::numbers::pi);
    frame.cadence_rad_s = 2.0 * std::numbers::pi;
    frame.wheel_speed_mps = wheel_mps;
    frame.valid = true;
    frame.has_raw = true;
    frame.raw.dt_us = period_us_;
    frame.raw.torque_adc_counts =
        open_circuit_.load()
            ? std::uint16_t{0}
            : static_cast<std::uint16_t>(std::lround(573.0 + torque_nm * 1065.0 / 40.0));
    frame.raw.pas_edge_count = static_cast<std::int32_t>(std::floor(t_s * 96.0));
    const auto hall_edges = static_cast<std::int64_t>(
        std::floor(t_s * wheel_mps / (2.0 * std::numbers::pi * 0.35) * 120.0));
    frame.raw.hall_sector = static_cast<std::uint8_t>(hall_edges % 6);
    frame.raw.assist_level = 3;
  }
  void write(double motor_torque_nm) noexcept override { last_nm_.store(motor_torque_nm); }
  [[nodiscard]] BackendStatus status() const override { return {true, false, 0, "raw rider"}; }
  [[nodiscard]] const char* name() const noexcept override { return "raw_rider"; }

  std::atomic<bool> open_circuit_{false};
  std::atomic<std::uint64_t> reads_{0};
  std::atomic<double> last_nm_{0.0};

 private:
  std::uint32_t period_us_;
};

class ConditioningWiringTest : public ::testing::TestWithParam<Numeric> {
 protected:
  ~ConditioningWiringTest() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  DaemonConfig daemon_config(const std::string& tag) {
    dir_ = test::make_plugin_dir(tag + "_" + std::string(to_string(GetParam())),
                                 {"noassist", "proportional"}, {});
    DaemonConfig c;
    c.plugin_dir = dir_;
    c.strategy = "proportional";
    c.loop = test::test_loop_config(500, GetParam());
    return c;
  }
  std::filesystem::path dir_;
};

TEST_P(ConditioningWiringTest, SimRideAssistsAfterTheStartUpCalibration) {
  // GIVEN conditioning enabled on the sim backend WHEN the ride runs for 1.5 s THEN the first ticks report torque_calibrating with zero torque, and afterwards the motor assists with no zero-assist conditioning fault
  DaemonConfig c = daemon_config("cond_sim");
  c.loop.conditioning_enabled = true;
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  auto sub = daemon.telemetry().subscribe(1 << 14);
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().cycles() > 3000; }, 20s));
  const LoopStatus s = daemon.loop().status();
  const ControlReply status = daemon.status();
  daemon.shutdown();
  ASSERT_EQ(daemon.run(), 0);
  std::vector<TelemetryRecord> records;
  sub->poll(records);
  ASSERT_FALSE(records.empty());
  EXPECT_TRUE(s.conditioning_enabled);
  EXPECT_EQ(s.conditioning_fault_bits & law::kZeroAssistMask, 0u);
  // The subscription starts a few cycles in: still within the 200 ms (400-tick) window.
  ASSERT_LT(records.front().cycle, 300u);
  EXPECT_NE(records.front().conditioning_faults & kCalibrating, 0u);
  EXPECT_EQ(records.front().motor_torque_nm, 0.0);
  double max_nm = 0.0;
  std::size_t assisting = 0;
  for (const TelemetryRecord& r : records) {
    if (r.cycle < 1000) continue;  // 0.5 s: calibrated, rider pedalling
    EXPECT_EQ(r.conditioning_faults & law::kZeroAssistMask, 0u) << "cycle " << r.cycle;
    max_nm = std::max(max_nm, r.motor_torque_nm);
    if (r.motor_torque_nm > 0.0) ++assisting;
  }
  EXPECT_GT(max_nm, 1.0);
  EXPECT_GT(assisting, 100u);
  // The counters in the status JSON: one start-up calibration, no electrical fault (the stage
  // reads the simulator's own ADC: the sensor description comes from the backend).
  ASSERT_TRUE(status.ok);
  const auto& counts = status.result.at("conditioning").at("fault_counts");
  EXPECT_EQ(counts.size(), law::kFaultCount);
  EXPECT_EQ(counts.at("torque_calibrating").get<int>(), 1);
  EXPECT_EQ(counts.at("torque_open").get<int>(), 0);
  EXPECT_EQ(counts.at("torque_offset_deferred").get<int>(), 0);
  EXPECT_EQ(counts.at("torque_offset_implausible").get<int>(), 0);
}

TEST_P(ConditioningWiringTest, FaultCountersCountEachOccurrence) {
  // GIVEN conditioning enabled and a rider being assisted WHEN the torque wire opens, recovers
  // for longer than the 500 ms clearing time, and opens again THEN torque_open counts 2 in
  // status and in telemetry (1 between the two), and a fault reset does not clear the counters
  RawRiderBackend backend(500);
  LoopConfig config = test::test_loop_config(500, GetParam());
  config.conditioning_enabled = true;
  ControlLoop loop(config, backend,
                   std::make_unique<test::ScriptedStrategy>("ten", 10.0, GetParam()),
                   std::make_unique<test::ScriptedStrategy>("none", 0.0, GetParam()));
  constexpr auto kOpenIndex = static_cast<std::size_t>(law::FaultCode::kTorqueOpen);
  loop.start();
  ASSERT_TRUE(test::wait_for([&] { return backend.last_nm_.load() > 5.0; }, 10s));
  auto open_for = [&](std::uint64_t cycles) {
    const std::uint64_t from = loop.cycles();
    backend.open_circuit_.store(true);
    EXPECT_TRUE(test::wait_for([&] { return loop.cycles() > from + cycles; }, 10s));
    backend.open_circuit_.store(false);
  };
  open_for(40);  // 20 ms: well past the 3 ms debounce
  EXPECT_TRUE(
      test::wait_for([&] { return loop.status().conditioning_fault_counts[kOpenIndex] == 1; }));
  const std::uint64_t closed = loop.cycles();
  ASSERT_TRUE(test::wait_for([&] { return loop.cycles() > closed + 1400; }, 10s));  // 700 ms
  EXPECT_EQ(loop.status().conditioning_fault_bits & kOpen, 0u) << "cleared after 500 ms";
  open_for(40);
  EXPECT_TRUE(
      test::wait_for([&] { return loop.status().conditioning_fault_counts[kOpenIndex] == 2; }));
  const std::uint64_t ticket = loop.request_fault_reset();
  ASSERT_TRUE(test::wait_for([&] { return loop.fault_reset_done(ticket); }));
  loop.stop();
  EXPECT_EQ(loop.status().conditioning_fault_counts[kOpenIndex], 2u);
  std::vector<TelemetryRecord> records;
  test::drain(loop.telemetry(), records);
  ASSERT_FALSE(records.empty());
  bool saw_one = false;
  std::uint16_t last = 0;
  for (const TelemetryRecord& r : records) {
    const std::uint16_t n = r.conditioning_fault_counts[kOpenIndex];
    EXPECT_GE(n, last) << "counters never go down (cycle " << r.cycle << ")";
    last = n;
    saw_one = saw_one || n == 1;
  }
  EXPECT_TRUE(saw_one);
  EXPECT_EQ(last, 2u);
}

TEST_P(ConditioningWiringTest, OpenTorqueSensorGivesZeroTorqueAndTheFault) {
  // GIVEN conditioning enabled and a rider being assisted WHEN the torque ADC reads an open circuit THEN the motor torque falls to zero and stays there, torque_open is in telemetry and status, and a reset with the wire still open keeps it
  RawRiderBackend backend(500);
  LoopConfig config = test::test_loop_config(500, GetParam());
  config.conditioning_enabled = true;
  ControlLoop loop(config, backend,
                   std::make_unique<test::ScriptedStrategy>("ten", 10.0, GetParam()),
                   std::make_unique<test::ScriptedStrategy>("none", 0.0, GetParam()));
  loop.start();
  ASSERT_TRUE(test::wait_for([&] { return backend.last_nm_.load() > 5.0; }, 10s))
      << "assist before the fault";
  const std::uint64_t open_cycle = loop.cycles();
  backend.open_circuit_.store(true);
  ASSERT_TRUE(test::wait_for([&] { return loop.cycles() > open_cycle + 600; }, 10s));
  const LoopStatus s = loop.status();
  EXPECT_NE(s.conditioning_fault_bits & kOpen, 0u);
  EXPECT_EQ(s.motor_torque_nm, 0.0);
  const std::uint64_t ticket = loop.request_fault_reset();
  ASSERT_TRUE(test::wait_for([&] { return loop.fault_reset_done(ticket); }));
  const std::uint64_t reset_cycle = loop.cycles();
  ASSERT_TRUE(test::wait_for([&] { return loop.cycles() > reset_cycle + 100; }, 10s));
  loop.stop();
  EXPECT_EQ(loop.status().motor_torque_nm, 0.0);

  std::vector<TelemetryRecord> records;
  test::drain(loop.telemetry(), records);
  bool assisted_before = false;
  bool fault_seen = false;
  for (const TelemetryRecord& r : records) {
    if (r.cycle < open_cycle) {
      assisted_before = assisted_before || r.motor_torque_nm > 5.0;
      continue;
    }
    if ((r.conditioning_faults & kOpen) != 0u) fault_seen = true;
    // 3 ms debounce, then the limiter's fall slew (100 N·m/s from ≤ 10 N·m): zero by 0.2 s.
    if (r.cycle > open_cycle + 400) {
      EXPECT_EQ(r.motor_torque_nm, 0.0) << "cycle " << r.cycle;
      EXPECT_NE(r.conditioning_faults & law::kZeroAssistMask, 0u) << "cycle " << r.cycle;
    }
  }
  EXPECT_TRUE(assisted_before);
  EXPECT_TRUE(fault_seen);
}

TEST_P(ConditioningWiringTest, ZeroAssistScaleDoesNotHideAStrategyFault) {
  // GIVEN conditioning enabled and still calibrating (assist scale 0) WHEN the strategy asks for an out-of-range torque THEN it is still a strategy fault, zero torque, and the fallback runs
  RawRiderBackend backend(500);
  LoopConfig config = test::test_loop_config(500, GetParam());
  config.conditioning_enabled = true;
  auto bad = std::make_unique<test::ScriptedStrategy>("bad", 10.0, GetParam());
  bad->misbehaviour = test::Misbehaviour::kOutOfRange;
  ControlLoop loop(config, backend, std::move(bad),
                   std::make_unique<test::ScriptedStrategy>("none", 0.0, GetParam()));
  loop.start();
  ASSERT_TRUE(test::wait_for([&] { return loop.status().fallback_active; }));
  loop.stop();
  const LoopStatus s = loop.status();
  EXPECT_GE(s.strategy_faults, 1u);
  EXPECT_LT(s.last_strategy_fault_cycle, 100u) << "within the 400-tick calibration window";
  EXPECT_NE(s.conditioning_fault_bits, 0u);
  EXPECT_EQ(s.motor_torque_nm, 0.0);
}

TEST_P(ConditioningWiringTest, DisabledByDefaultLeavesTheTickAsBefore) {
  // GIVEN the default configuration (conditioning off) on the sim backend WHEN the ride runs THEN no record carries a conditioning fault and status says disabled
  DaemonConfig c = daemon_config("cond_off");
  ASSERT_FALSE(c.loop.conditioning_enabled);
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  auto sub = daemon.telemetry().subscribe(1 << 14);
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().cycles() > 600; }, 20s));
  const LoopStatus s = daemon.loop().status();
  daemon.shutdown();
  ASSERT_EQ(daemon.run(), 0);
  std::vector<TelemetryRecord> records;
  sub->poll(records);
  ASSERT_FALSE(records.empty());
  EXPECT_FALSE(s.conditioning_enabled);
  EXPECT_EQ(s.conditioning_fault_bits, 0u);
  for (const TelemetryRecord& r : records) EXPECT_EQ(r.conditioning_faults, 0u);
}

INSTANTIATE_TEST_SUITE_P(Numerics, ConditioningWiringTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const auto& param_info) {
                           return std::string(to_string(param_info.param));
                         });

TEST(ConditioningConfigTest, EnabledKeyParsesAndRejectsANonBoolean) {
  // GIVEN conditioning.enabled in TOML WHEN parsed THEN true/false land in LoopConfig (absent: false) and a string is an error naming the key
  const ConfigResult absent = parse_config("", "t.toml");
  ASSERT_TRUE(std::holds_alternative<DaemonConfig>(absent));
  EXPECT_FALSE(std::get<DaemonConfig>(absent).loop.conditioning_enabled);
  const ConfigResult on = parse_config("[conditioning]\nenabled = true\n", "t.toml");
  ASSERT_TRUE(std::holds_alternative<DaemonConfig>(on));
  EXPECT_TRUE(std::get<DaemonConfig>(on).loop.conditioning_enabled);
  const ConfigResult bad = parse_config("[conditioning]\nenabled = \"yes\"\n", "t.toml");
  ASSERT_TRUE(std::holds_alternative<ConfigError>(bad));
  EXPECT_EQ(std::get<ConfigError>(bad).key, "conditioning.enabled");
  EXPECT_EQ(std::get<ConfigError>(bad).message, "must be a boolean");
  const ConfigResult unknown = parse_config("[conditioning]\nenable = true\n", "t.toml");
  ASSERT_TRUE(std::holds_alternative<ConfigError>(unknown));
  EXPECT_EQ(std::get<ConfigError>(unknown).key, "conditioning.enable");
}

}  // namespace
}  // namespace ebike::assistd
