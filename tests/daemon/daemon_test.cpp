// Daemon integration: the real loop with the sim backend and the built-in plugins (plus the
// test plugins of test_plugins.cpp), driven through the ControlHandler calls.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "daemon_test_support.hpp"
#include "ebike/assistd/daemon.hpp"

namespace ebike::assistd {
namespace {

using namespace std::chrono_literals;

// Per-test plugin directory and configuration (a mix-in: both fixtures below use it).
class DaemonHarness {
 protected:
  ~DaemonHarness() {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  DaemonConfig config(const std::string& tag, std::vector<std::string> builtins,
                      std::vector<std::string> tests, std::uint32_t period_us = 500,
                      Numeric numeric = Numeric::kFixed) {
    dir_ = test::make_plugin_dir(tag, builtins, tests);
    DaemonConfig c;
    c.plugin_dir = dir_;
    c.strategy = "proportional";
    c.loop = test::test_loop_config(period_us, numeric);  // no deadline latch from load
    return c;
  }
  std::filesystem::path dir_;
};

class DaemonTest : public ::testing::Test, protected DaemonHarness {};

TEST_F(DaemonTest, ThousandSwapsEachLandOnOneBoundaryWithinTheSlewLimit) {
  // GIVEN the sim ride and four built-in laws WHEN 1000 swaps are requested back to back THEN every cycle appears once in telemetry, each swap changes the generation by one between two consecutive cycles, and no swap steps the torque beyond the slew rate
  DaemonConfig c =
      config("swaps", {"noassist", "proportional", "torque", "power", "cadence"}, {}, 250);
  c.loop.sched_fifo = true;  // production settings where permitted (warns otherwise)
  c.loop.telemetry_capacity = 1 << 17;
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  auto sub = daemon.telemetry().subscribe(1 << 16);  // the whole run (about 7000 ticks)
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().cycles() > 2000; }));  // rider up to speed
  const char* laws[] = {"torque", "power", "cadence", "proportional"};
  std::vector<std::uint64_t> swap_cycles;
  for (int i = 0; i < 1000; ++i) {
    const ControlReply r = daemon.switch_strategy(laws[i % 4], {});
    ASSERT_TRUE(r.ok) << r.error;
    swap_cycles.push_back(r.result.at("swap_cycle").get<std::uint64_t>());
  }
  const std::uint64_t end_cycle = daemon.loop().cycles() + 20;
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().cycles() > end_cycle; }));
  daemon.shutdown();
  ASSERT_EQ(daemon.run(), 0);
  std::vector<TelemetryRecord> records;
  sub->poll(records);
  const LoopStatus s = daemon.loop().status();
  std::printf(
      "[ swaps ] %zu records, period 250 us, wake latency p50 %.1f us p99 %.1f us max %.1f us, "
      "overruns %llu, swap cost last %lld ns max %lld ns\n",
      records.size(), static_cast<double>(s.wake_latency.p50_ns) * 1e-3,
      static_cast<double>(s.wake_latency.p99_ns) * 1e-3,
      static_cast<double>(s.wake_latency.max_ns) * 1e-3,
      static_cast<unsigned long long>(s.overruns), static_cast<long long>(s.last_swap_cost_ns),
      static_cast<long long>(s.max_swap_cost_ns));
  ASSERT_EQ(sub->dropped(), 0u);
  ASSERT_EQ(daemon.telemetry().stats().ring_dropped, 0u);
  ASSERT_FALSE(records.empty());
  // The subscription starts a few cycles after the loop: contiguous from its first record on.
  const std::uint64_t first = records.front().cycle;
  ASSERT_EQ(records.size(), s.cycles - first);
  const double max_step_nm =
      std::max(c.loop.limiter.rise_rate_nm_s, c.loop.limiter.fall_rate_nm_s) * 250e-6;
  std::vector<std::uint64_t> changes;
  for (std::size_t i = 0; i < records.size(); ++i) {
    ASSERT_EQ(records[i].cycle, first + i) << "every cycle exactly once";
    if (i == 0 || records[i].strategy_generation == records[i - 1].strategy_generation) continue;
    ASSERT_EQ(records[i].strategy_generation, records[i - 1].strategy_generation + 1)
        << "cycle " << i;
    changes.push_back(records[i].cycle);
    const bool both_assisting =
        records[i].limiter_state == static_cast<std::uint8_t>(law::LimiterState::kAssist) &&
        records[i - 1].limiter_state == static_cast<std::uint8_t>(law::LimiterState::kAssist);
    if (both_assisting) {
      EXPECT_LE(std::abs(records[i].motor_torque_nm - records[i - 1].motor_torque_nm),
                max_step_nm * 1.001 + 1e-6)
          << "swap at cycle " << i;
    }
  }
  ASSERT_LT(first, swap_cycles.front()) << "telemetry covers every swap";
  EXPECT_EQ(changes, swap_cycles) << "the cycle each reply names is where the generation changed";
  EXPECT_EQ(s.swaps, 1000u);
  EXPECT_EQ(s.strategy_faults, 0u);
}

TEST_F(DaemonTest, SlowPluginCreateCausesNoMissedDeadline) {
  // GIVEN a plugin whose create() sleeps 2 s WHEN the daemon switches to it THEN the call takes ≥ 2 s, the loop keeps ticking with zero overruns, and the new strategy runs afterwards
  DaemonConfig c = config("slow", {"noassist", "proportional"}, {"slow"}, 500);
  c.loop.sched_fifo = true;
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().cycles() > 200; }));
  const LoopStatus before = daemon.loop().status();
  const auto t0 = std::chrono::steady_clock::now();
  const ControlReply r = daemon.switch_strategy("test_slow", {{"create_delay_s", 2.0}});
  const auto took = std::chrono::steady_clock::now() - t0;
  ASSERT_TRUE(r.ok) << r.error;
  const LoopStatus after = daemon.loop().status();
  daemon.shutdown();
  daemon.run();
  EXPECT_GE(took, 2s);
  EXPECT_GE(after.cycles - before.cycles, 3600u)
      << "the loop ran through the 2 s create (4000 ticks)";
  // The loop never waited for create(): a loop blocked on it would show one 2 s tick. The
  // bound is 100 ms, not a fraction of the period: this shared VM preempts even a SCHED_FIFO
  // thread for milliseconds now and then (1.6 ms seen), which says nothing about the daemon.
  // Overruns are counted and printed; the strict zero is asserted only where the host
  // delivered every wake-up in time.
  EXPECT_LT(after.max_work_ns, 100'000'000) << "a tick waited for the plugin's create()";
  EXPECT_FALSE(after.deadline_fault);
  if (after.wake_latency.max_ns < 250'000) {
    EXPECT_EQ(after.overruns - before.overruns, 0u)
        << "missed deadlines while the plugin was created";
  }
  EXPECT_EQ(r.result.at("active").get<std::string>(), "test_slow");
  std::printf(
      "[ slow create ] overruns during create %llu, max tick work %.1f us, wake latency p50 %.1f "
      "us "
      "p99 %.1f us max %.1f us at 500 us (%s)\n",
      static_cast<unsigned long long>(after.overruns - before.overruns),
      static_cast<double>(after.max_work_ns) * 1e-3,
      static_cast<double>(after.wake_latency.p50_ns) * 1e-3,
      static_cast<double>(after.wake_latency.p99_ns) * 1e-3,
      static_cast<double>(after.wake_latency.max_ns) * 1e-3,
      after.warnings.empty() ? "SCHED_FIFO" : "SCHED_OTHER: real-time refused");
}

struct PluginFault {
  const char* name;
  double mode;
  bool limiter_latches;
};

class DaemonContainmentTest : public ::testing::TestWithParam<PluginFault>,
                              protected DaemonHarness {};

TEST_P(DaemonContainmentTest, MisbehavingPluginIsContainedWithFallback) {
  // GIVEN the daemon on a plugin that turns bad after 200 steps WHEN it does THEN the motor gets zero, status reports the fault, noassist runs, and reset_fault clears the daemon fault
  const PluginFault f = GetParam();
  DaemonConfig c =
      config(std::string("contain_") + f.name, {"noassist", "proportional"}, {"misbehave"}, 500);
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  auto sub = daemon.telemetry().subscribe(1 << 16);
  ASSERT_TRUE(daemon
                  .switch_strategy("test_misbehave",
                                   {{"mode", f.mode}, {"after_steps", 200.0}, {"gain", 1.0}})
                  .ok);
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().status().fallback_active; }));
  ASSERT_TRUE(test::wait_for([&] {
    return daemon.loop().cycles() > daemon.loop().status().last_strategy_fault_cycle + 20;
  }));
  const ControlReply st = daemon.status();
  ASSERT_TRUE(st.ok);
  EXPECT_EQ(st.result.at("strategy").at("name"), "noassist");
  EXPECT_TRUE(st.result.at("strategy").at("fallback_active").get<bool>());
  EXPECT_EQ(st.result.at("faults").at("strategy_faults").get<std::uint64_t>(), 1u);
  EXPECT_EQ(st.result.at("limiter").at("latched").get<bool>(), f.limiter_latches);
  const ControlReply reset = daemon.reset_fault();
  EXPECT_TRUE(reset.ok);
  daemon.shutdown();
  daemon.run();
  std::vector<TelemetryRecord> records;
  sub->poll(records);
  const auto fault = std::find_if(records.begin(), records.end(), [](const TelemetryRecord& r) {
    return (r.fault_bits & to_bits(DaemonFault::kStrategyFault)) != 0u;
  });
  ASSERT_NE(fault, records.end());
  EXPECT_EQ(fault->motor_torque_nm, 0.0);
  EXPECT_TRUE(std::all_of(fault, records.end(),
                          [](const TelemetryRecord& r) { return r.motor_torque_nm == 0.0; }));
  EXPECT_FALSE(daemon.loop().status().limiter_latched && !f.limiter_latches);
}

INSTANTIATE_TEST_SUITE_P(Faults, DaemonContainmentTest,
                         ::testing::Values(PluginFault{"nan", 1.0, true},
                                           PluginFault{"throw", 2.0, false},
                                           PluginFault{"out_of_range", 3.0, true},
                                           PluginFault{"nonzero_return", 4.0, false},
                                           PluginFault{"infinity", 6.0, true}),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

TEST_F(DaemonTest, ConsecutiveOverrunsThroughAPluginLatchTheDeadlineFault) {
  // GIVEN a plugin whose step busy-waits 1.2 periods WHEN the daemon runs it THEN the deadline fault latches with zero torque and status reports it; reset_fault after switching away clears it
  DaemonConfig c = config("overrun", {"noassist", "proportional"}, {"misbehave"}, 500);
  c.loop.overrun_limit = 50;  // every tick of the plugin overruns; late wakes alone rarely do 50
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  ASSERT_TRUE(daemon
                  .switch_strategy("test_misbehave",
                                   {{"mode", 5.0}, {"after_steps", 100.0}, {"busy_us", 600.0}})
                  .ok);
  ASSERT_TRUE(test::wait_for([&] { return daemon.loop().status().deadline_fault; }));
  const ControlReply st = daemon.status();
  EXPECT_TRUE(st.result.at("faults").at("deadline_fault").get<bool>());
  EXPECT_GE(st.result.at("deadline").at("overruns").get<std::uint64_t>(), 3u);
  EXPECT_EQ(daemon.loop().status().motor_torque_nm, 0.0);
  ASSERT_TRUE(daemon.switch_strategy("proportional", {}).ok);
  ASSERT_TRUE(daemon.reset_fault().ok);
  EXPECT_FALSE(daemon.loop().status().deadline_fault);
  daemon.shutdown();
  daemon.run();
}

TEST_F(DaemonTest, SetParamSwapsInAnInstanceWithTheOneChangedValue) {
  // GIVEN test_slow with gain 0.5 WHEN set_param gain 1.5 THEN a new instance runs with gain 1.5 and create_delay_s unchanged
  DaemonConfig c = config("param", {"noassist", "proportional"}, {"slow"}, 500);
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  ASSERT_TRUE(daemon.switch_strategy("test_slow", {{"create_delay_s", 0.0}, {"gain", 0.5}}).ok);
  const std::uint32_t gen = daemon.loop().status().generation;
  const ControlReply r = daemon.set_param("gain", 1.5);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_DOUBLE_EQ(r.result.at("params").at("gain").get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(r.result.at("params").at("create_delay_s").get<double>(), 0.0);
  EXPECT_EQ(daemon.loop().status().generation, gen + 1);
  const ControlReply bad = daemon.set_param("no_such_param", 1.0);
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.error.find("no_such_param"), std::string::npos);
  daemon.shutdown();
  daemon.run();
}

TEST_F(DaemonTest, StatusAndHandlerCallsReportWhatTheLoopDoes) {
  // GIVEN a running daemon WHEN assist level, status, list_plugins and bad requests are issued THEN the replies carry the loop's values and errors name the culprit
  DaemonConfig c = config("status", {"noassist", "proportional"}, {}, 500);
  Daemon daemon(c);
  ASSERT_EQ(daemon.start(), "");
  ASSERT_TRUE(daemon.set_assist_level(5).ok);
  EXPECT_FALSE(daemon.set_assist_level(6).ok);
  ASSERT_TRUE(test::wait_for(
      [&] { return daemon.loop().status().assist_level == 5 && daemon.loop().cycles() > 50; }));
  const ControlReply st = daemon.status();
  ASSERT_TRUE(st.ok);
  EXPECT_GT(st.result.at("cycles").get<std::uint64_t>(), 50u);
  EXPECT_EQ(st.result.at("numeric"), "fixed");
  EXPECT_EQ(st.result.at("assist_level").get<int>(), 5);
  EXPECT_EQ(st.result.at("strategy").at("name"), "proportional");
  EXPECT_EQ(st.result.at("backend").at("name"), "sim");
  EXPECT_TRUE(st.result.at("deadline").at("wake_latency").contains("p99_us"));
  EXPECT_TRUE(st.result.at("telemetry").contains("dropped"));
  const ControlReply list = daemon.list_plugins();
  ASSERT_TRUE(list.ok);
  EXPECT_EQ(list.result.size(), 2u);
  const ControlReply unknown = daemon.switch_strategy("no_such_law", {});
  EXPECT_FALSE(unknown.ok);
  EXPECT_NE(unknown.error.find("no_such_law"), std::string::npos);
  EXPECT_FALSE(daemon.load_plugin("/etc/passwd").ok);
  daemon.shutdown();
  EXPECT_EQ(daemon.run(), 0);
}

TEST_F(DaemonTest, StartFailsNamingTheStrategyWhenItDoesNotExist) {
  // GIVEN a config naming an unknown start-up strategy WHEN the daemon starts THEN the error names strategy.name
  DaemonConfig c = config("nostart", {"noassist"}, {}, 500);
  c.strategy = "missing_law";
  Daemon daemon(c);
  const std::string error = daemon.start();
  EXPECT_NE(error.find("strategy.name"), std::string::npos) << error;
}

}  // namespace
}  // namespace ebike::assistd
