// ControlLoop with in-test strategies and a fake backend: hot swap at one cycle boundary,
// bumpless seeding, containment of faulty strategies, the deadline monitor.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "daemon_test_support.hpp"
#include "ebike/assistd/control_loop.hpp"

namespace ebike::assistd {
namespace {

using test::FakeBackend;
using test::Misbehaviour;
using test::ScriptedStrategy;

// The loop under test with its fake backend (a mix-in: both fixtures below use it).
class LoopHarness {
 protected:
  std::unique_ptr<ControlLoop> make(LoopConfig config, std::unique_ptr<Strategy> initial) {
    return std::make_unique<ControlLoop>(
        std::move(config), backend_, std::move(initial),
        std::make_unique<ScriptedStrategy>("zero", 0.0, config.numeric));
  }
  // Runs until the loop has done `cycles` cycles, then stops it and returns every record.
  std::vector<TelemetryRecord> run_until(ControlLoop& loop, std::uint64_t cycles) {
    std::vector<TelemetryRecord> records;
    EXPECT_TRUE(test::wait_for([&] {
      test::drain(loop.telemetry(), records);
      return loop.cycles() >= cycles;
    }));
    loop.stop();
    test::drain(loop.telemetry(), records);
    return records;
  }
  FakeBackend backend_;
};

class ControlLoopTest : public ::testing::Test, protected LoopHarness {};

TEST_F(ControlLoopTest, SwapLandsOnExactlyOneCycleBoundary) {
  // GIVEN strategy A (10 N·m) running WHEN B (20 N·m) is offered THEN one cycle k is the last of A, k+1 the first of B, no cycle missing or doubled
  auto loop = make(test::test_loop_config(500), std::make_unique<ScriptedStrategy>("a", 10.0));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->cycles() > 50; }));
  auto b = std::make_unique<ScriptedStrategy>("b", 20.0);
  ScriptedStrategy* b_raw = b.get();
  ASSERT_EQ(loop->offer(std::move(b)), nullptr);
  ASSERT_TRUE(test::wait_for([&] { return !loop->swap_pending(); }));
  const auto records = run_until(*loop, loop->cycles() + 50);
  ASSERT_GT(records.size(), 100u);
  std::size_t changes = 0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    ASSERT_EQ(records[i].cycle, i) << "every cycle exactly once, in order";
    if (i > 0 && records[i].strategy_generation != records[i - 1].strategy_generation) {
      ++changes;
      EXPECT_EQ(records[i].strategy_generation, records[i - 1].strategy_generation + 1);
      EXPECT_DOUBLE_EQ(records[i - 1].strategy_torque_nm, 10.0);  // cycle k: only A
      EXPECT_DOUBLE_EQ(records[i].strategy_torque_nm, 20.0);      // cycle k+1: only B
      EXPECT_EQ(loop->status().last_swap_cycle, records[i].cycle);
      // Bumpless: B was seeded with the torque that reached the motor at cycle k.
      EXPECT_DOUBLE_EQ(b_raw->seed_command_nm.load(), records[i - 1].motor_torque_nm);
    }
  }
  EXPECT_EQ(changes, 1u);
  EXPECT_EQ(loop->collect_retired(), 1u) << "A came back through the retired slot";
}

TEST_F(ControlLoopTest, NewStrategyIsSeededWithTheLastMotorTorque) {
  // GIVEN A ramping the motor up WHEN B is swapped in THEN B's reset() received the torque written at the last cycle of A
  auto loop = make(test::test_loop_config(500), std::make_unique<ScriptedStrategy>("a", 40.0));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->cycles() > 200; }));
  auto b = std::make_unique<ScriptedStrategy>("b", 5.0);
  ScriptedStrategy* b_raw = b.get();  // alive until collect_retired after the next swap
  ASSERT_EQ(loop->offer(std::move(b)), nullptr);
  ASSERT_TRUE(test::wait_for([&] { return !loop->swap_pending(); }));
  const auto records = run_until(*loop, loop->cycles() + 10);
  const auto first_b = std::find_if(records.begin(), records.end(),
                                    [](const auto& r) { return r.strategy_generation == 1; });
  ASSERT_NE(first_b, records.end());
  ASSERT_NE(first_b, records.begin());
  EXPECT_GT(std::prev(first_b)->motor_torque_nm, 0.0);
  EXPECT_DOUBLE_EQ(b_raw->seed_command_nm.load(), std::prev(first_b)->motor_torque_nm);
  EXPECT_EQ(b_raw->resets.load(), 1u);
}

TEST_F(ControlLoopTest, TorqueStepAcrossSwapStaysWithinTheSlewLimit) {
  // GIVEN 40 N·m asked, then a swap to 0 N·m and back to 40 WHEN the motor torque is traced THEN no tick changes by more than the slew rate × dt
  // test_loop_config keeps the deadline latch out: its immediate zero is a safety cut the slew
  // limit does not apply to (tested on its own below).
  const LoopConfig config = test::test_loop_config(500);
  const double max_step_nm =
      std::max(config.limiter.rise_rate_nm_s, config.limiter.fall_rate_nm_s) * 500e-6;
  auto loop = make(config, std::make_unique<ScriptedStrategy>("high", 40.0));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->cycles() > 600; }));
  ASSERT_EQ(loop->offer(std::make_unique<ScriptedStrategy>("low", 0.0)), nullptr);
  ASSERT_TRUE(test::wait_for([&] { return !loop->swap_pending(); }));
  ASSERT_TRUE(test::wait_for([&] { return loop->cycles() > 700; }));
  loop->collect_retired();
  ASSERT_EQ(loop->offer(std::make_unique<ScriptedStrategy>("high2", 40.0)), nullptr);
  const auto records = run_until(*loop, loop->cycles() + 100);
  std::size_t swaps = 0;
  for (std::size_t i = 1; i < records.size(); ++i) {
    EXPECT_LE(std::abs(records[i].motor_torque_nm - records[i - 1].motor_torque_nm),
              max_step_nm * (1 + 1e-9) + 1e-9)
        << "cycle " << records[i].cycle;
    swaps += records[i].strategy_generation != records[i - 1].strategy_generation ? 1u : 0u;
  }
  EXPECT_EQ(swaps, 2u);
}

struct BadCase {
  Misbehaviour misbehaviour;
  Numeric numeric;
  bool limiter_latches;  // NaN / inf / out of range: the limiter's kBadCommand
};

class ControlLoopContainmentTest : public ::testing::TestWithParam<BadCase>,
                                   protected LoopHarness {};

TEST_P(ControlLoopContainmentTest, FaultyStrategyIsZeroedReportedAndReplacedByTheFallback) {
  // GIVEN a strategy that misbehaves after 100 good steps WHEN it does THEN that tick's torque is zero, the fault is in telemetry and status, and the fallback runs from the next cycle
  const BadCase c = GetParam();
  auto bad = std::make_unique<ScriptedStrategy>("bad", 20.0, c.numeric);
  bad->misbehaviour = c.misbehaviour;
  bad->after_steps = 100;
  auto loop = make(test::test_loop_config(500, c.numeric), std::move(bad));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->status().strategy_faults > 0; }));
  const auto records = run_until(*loop, loop->cycles() + 20);
  const auto fault = std::find_if(records.begin(), records.end(), [](const TelemetryRecord& r) {
    return (r.fault_bits & to_bits(DaemonFault::kStrategyFault)) != 0u;
  });
  ASSERT_NE(fault, records.end());
  EXPECT_EQ(fault->cycle, 100u);
  EXPECT_EQ(fault->motor_torque_nm, 0.0);
  for (auto it = fault; it != records.end(); ++it) {
    EXPECT_EQ(it->motor_torque_nm, 0.0) << "cycle " << it->cycle;
    EXPECT_TRUE(std::isfinite(it->motor_torque_nm));
  }
  ASSERT_NE(std::next(fault), records.end());
  EXPECT_EQ(std::next(fault)->strategy_generation, fault->strategy_generation + 1)
      << "fallback from the next cycle";
  EXPECT_NE(std::next(fault)->fault_bits & to_bits(DaemonFault::kFallbackActive), 0u);
  const LoopStatus s = loop->status();
  EXPECT_EQ(s.strategy_faults, 1u);
  EXPECT_TRUE(s.fallback_active);
  EXPECT_EQ(loop->active_strategy()->name(), "zero");
  EXPECT_EQ(s.limiter_latched, c.limiter_latches);
  EXPECT_EQ(loop->collect_retired(), 1u) << "the faulty instance is handed back for destruction";
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ControlLoopContainmentTest,
    ::testing::Values(BadCase{Misbehaviour::kNaN, Numeric::kFloat, true},
                      BadCase{Misbehaviour::kInfinity, Numeric::kFloat, true},
                      BadCase{Misbehaviour::kOutOfRange, Numeric::kFloat, true},
                      BadCase{Misbehaviour::kFault, Numeric::kFloat, false},
                      BadCase{Misbehaviour::kNaN, Numeric::kFixed, true},
                      BadCase{Misbehaviour::kOutOfRange, Numeric::kFixed, true},
                      BadCase{Misbehaviour::kFault, Numeric::kFixed, false}));

TEST_F(ControlLoopTest, ConsecutiveOverrunsForceZeroWithinOnePeriodAndLatch) {
  // GIVEN a strategy whose step busy-waits 1.5 periods WHEN 3 ticks overrun in a row THEN zero torque is written within one period of the third and the deadline fault latches until reset
  constexpr std::uint32_t kPeriodUs = 500;
  auto slow = std::make_unique<ScriptedStrategy>("slow", 20.0);
  slow->misbehaviour = Misbehaviour::kBusyWait;
  slow->after_steps = 200;
  slow->busy_ns = 750'000;
  LoopConfig config = test::test_loop_config(kPeriodUs);
  config.overrun_limit = 3;  // the production default, which this test is about
  auto loop = make(config, std::move(slow));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->status().deadline_fault; }));
  const auto records = run_until(*loop, loop->cycles() + 20);
  LoopStatus s = loop->status();
  EXPECT_EQ(s.deadline_fault_cycle, 202u) << "the third consecutive overrun (cycles 200, 201, 202)";
  EXPECT_GE(s.overruns, 3u);
  // The zero write of the latch happened within one period of the end of cycle 202's work.
  const std::size_t writes = std::min(backend_.writes_.load(), FakeBackend::kMaxWrites);
  std::size_t zero_write = 0;
  for (std::size_t i = 203; i < writes; ++i) {
    if (backend_.torque_nm_[i] == 0.0) {
      zero_write = i;
      break;
    }
  }
  ASSERT_EQ(zero_write, 203u) << "write 202 is cycle 202's command, write 203 the forced zero";
  EXPECT_LE(backend_.time_ns_[zero_write] - backend_.time_ns_[zero_write - 1], kPeriodUs * 1000);
  EXPECT_GT(backend_.torque_nm_[zero_write - 1], 0.0);
  for (const auto& r : records) {
    if (r.cycle > 202) {
      EXPECT_EQ(r.motor_torque_nm, 0.0);
      EXPECT_NE(r.fault_bits & to_bits(DaemonFault::kDeadlineFault), 0u);
    }
  }
}

TEST_F(ControlLoopTest, ResetFaultClearsTheDeadlineLatchOnTheLoopThread) {
  // GIVEN a latched deadline fault caused by the tick hook WHEN the hook is removed and a reset requested THEN the loop acknowledges it and the latch clears
  LoopConfig config = test::test_loop_config(500);
  config.overrun_limit = 3;
  auto loop = make(config, std::make_unique<ScriptedStrategy>("a", 10.0));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->cycles() > 20; }));
  loop->set_extra_tick_work_ns(800'000);
  ASSERT_TRUE(test::wait_for([&] { return loop->status().deadline_fault; }));
  loop->set_extra_tick_work_ns(0);
  const std::uint64_t ticket = loop->request_fault_reset();
  ASSERT_TRUE(test::wait_for([&] { return loop->fault_reset_done(ticket); }));
  EXPECT_FALSE(loop->status().deadline_fault);
  EXPECT_EQ(loop->status().fault_resets, 1u);
  loop->stop();
}

TEST_F(ControlLoopTest, OneOverrunRealignsToTheGridWithoutCatchUpBurst) {
  // GIVEN one tick that busy-waits 2.5 periods WHEN the loop resumes THEN the next deadlines are grid points after now (two skipped), never back-to-back catch-up ticks
  constexpr std::int64_t kPeriodNs = 500'000;
  auto once = std::make_unique<ScriptedStrategy>("once", 10.0);
  once->misbehaviour = Misbehaviour::kBusyWait;
  once->after_steps = 100;
  once->busy_steps = 1;
  once->busy_ns = 1'250'000;
  auto loop = make(test::test_loop_config(500), std::move(once));
  loop->start();
  const auto records = run_until(*loop, 150);
  const LoopStatus s = loop->status();
  EXPECT_GE(s.overruns, 1u);
  EXPECT_GE(s.skipped_deadlines, 2u);
  EXPECT_FALSE(s.deadline_fault) << "a single overrun is not a fault";
  ASSERT_GT(records.size(), 110u);
  // Deadline of each record = wake time − latency (µs resolution of time_us: ±1 µs).
  auto deadline_us = [](const TelemetryRecord& r) {
    return static_cast<double>(r.time_us) - static_cast<double>(r.wake_latency_ns) * 1e-3;
  };
  const double grid0 = deadline_us(records[0]);
  double skipped_in_trace = 0.0;
  for (std::size_t i = 1; i < records.size(); ++i) {
    const double steps = (deadline_us(records[i]) - grid0) / (kPeriodNs * 1e-3);
    EXPECT_NEAR(steps, std::round(steps), 0.01)
        << "cycle " << records[i].cycle << " is off the grid";
    const double gap =
        std::round((deadline_us(records[i]) - deadline_us(records[i - 1])) / (kPeriodNs * 1e-3));
    EXPECT_GE(gap, 1.0) << "deadlines never closer than one period (no catch-up burst)";
    skipped_in_trace += gap - 1.0;
  }
  // The slow tick was cycle 100: its work ended ≥ 2.5 periods past its deadline, so cycle
  // 101's deadline is ≥ 3 periods later (grid points +1 and +2 skipped, not run late).
  EXPECT_GE(
      std::round((deadline_us(records[101]) - deadline_us(records[100])) / (kPeriodNs * 1e-3)),
      3.0);
  // Every grid point without a tick is one the loop counted as skipped.
  EXPECT_DOUBLE_EQ(skipped_in_trace, static_cast<double>(s.skipped_deadlines));
}

TEST_F(ControlLoopTest, StaleBackendFrameGivesZeroTorque) {
  // GIVEN a backend reporting no fresh data WHEN the loop ticks THEN the torque is zero and kBackendInvalid is set
  backend_.valid_.store(false);
  auto loop = make(test::test_loop_config(500), std::make_unique<ScriptedStrategy>("a", 10.0));
  loop->start();
  const auto records = run_until(*loop, 20);
  ASSERT_FALSE(records.empty());
  for (const auto& r : records) {
    EXPECT_EQ(r.motor_torque_nm, 0.0);
    EXPECT_NE(r.fault_bits & to_bits(DaemonFault::kBackendInvalid), 0u);
  }
}

TEST_F(ControlLoopTest, OfferOfTheWrongNumericIsRefused) {
  // GIVEN a float loop WHEN a fixed strategy is offered THEN it is handed back untouched
  auto loop = make(test::test_loop_config(500), std::make_unique<ScriptedStrategy>("a", 10.0));
  auto back = loop->offer(std::make_unique<ScriptedStrategy>("fixed", 1.0, Numeric::kFixed));
  ASSERT_NE(back, nullptr);
  EXPECT_FALSE(loop->swap_pending());
}

TEST(LatencyHistogramTest, PercentilesComeFromTheBuckets) {
  // GIVEN 98 samples of 3 µs, one of 40 µs and one of 5 ms WHEN summarised THEN p50 = 4 µs (bucket edge), p99 = 41 µs, max = 5 ms
  LatencyHistogram h;
  for (int i = 0; i < 98; ++i) h.record(3'200);
  h.record(40'500);
  h.record(5'000'000);
  const auto s = h.summary();
  EXPECT_EQ(s.count, 100u);
  EXPECT_EQ(s.p50_ns, 4'000);
  EXPECT_EQ(s.p99_ns, 41'000);
  EXPECT_EQ(s.max_ns, 5'000'000);
}

}  // namespace
}  // namespace ebike::assistd
