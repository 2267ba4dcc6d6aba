// Proof that the tick path never touches the heap: every operator new of this test binary is
// replaced by a counting version; the loop thread marks itself through LoopConfig's
// on_thread_start hook, so only allocations made on the loop thread while it runs are counted.
// The runs include strategy swaps (built-in plugins), a plugin fault with the fallback switch,
// fault resets, forced overruns and the simulator's laps, with the input-conditioning stage
// off (the default) and on; and on the CVT drivetrain (cvt_sim + the cvt_cadence plugin: EKF,
// CVT limiter, swaps, a faulting strategy with the cvt_safe fallback, resets, overruns, laps).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <tuple>

#include "cvt_test_support.hpp"
#include "daemon_test_support.hpp"
#include "ebike/assistd/daemon.hpp"

namespace {

thread_local bool t_count_allocations = false;
std::atomic<std::uint64_t> g_loop_allocations{0};

void* counted_alloc(std::size_t size) {
  if (t_count_allocations) g_loop_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}

void* counted_alloc_aligned(std::size_t size, std::align_val_t align) {
  if (t_count_allocations) g_loop_allocations.fetch_add(1, std::memory_order_relaxed);
  const auto a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, ((size == 0 ? 1 : size) + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}

}  // namespace

void* operator new(std::size_t size) { return counted_alloc(size); }
void* operator new[](std::size_t size) { return counted_alloc(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t size, std::align_val_t align) {
  return counted_alloc_aligned(size, align);
}
void* operator new[](std::size_t size, std::align_val_t align) {
  return counted_alloc_aligned(size, align);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace ebike::assistd {
namespace {

// (numeric, conditioning.enabled)
class LoopAllocationTest : public ::testing::TestWithParam<std::tuple<Numeric, bool>> {};

TEST_P(LoopAllocationTest, TickPathNeverAllocatesThroughSwapsFaultsOverrunsAndLaps) {
  // GIVEN the real daemon (sim backend, built-in plugins; conditioning off and on) WHEN thousands of ticks run with swaps, a plugin fault, resets, overruns and sim laps THEN the loop thread allocated nothing
  const auto dir = test::make_plugin_dir("alloc", {"noassist", "proportional", "torque", "power"},
                                         {"misbehave"});
  DaemonConfig config;
  config.plugin_dir = dir;
  config.strategy = "proportional";
  config.loop = test::test_loop_config(250, std::get<0>(GetParam()));
  config.loop.conditioning_enabled = std::get<1>(GetParam());
  // A deadline fault is part of the run (below), but load alone must not latch one before the
  // plugin fault: 50 consecutive overruns come quickly from the 400 µs hook, not from late wakes.
  config.loop.overrun_limit = 50;
  config.loop.on_thread_start = [] { t_count_allocations = true; };
  config.loop.on_thread_exit = [] { t_count_allocations = false; };
  config.backend.sim.duration_s = 0.2;  // 800 ticks per lap: several laps per run
  g_loop_allocations.store(0);
  {
    Daemon daemon(config);
    ASSERT_EQ(daemon.start(), "");
    // A sanity check that counting works at all: this thread is not counted, the hook is.
    ASSERT_EQ(g_loop_allocations.load(), 0u);
    const char* laws[] = {"torque", "power", "proportional"};
    for (int i = 0; i < 30; ++i) ASSERT_TRUE(daemon.switch_strategy(laws[i % 3], {}).ok);
    ASSERT_TRUE(
        daemon.switch_strategy("test_misbehave", {{"mode", 1.0}, {"after_steps", 100.0}}).ok);
    ASSERT_TRUE(test::wait_for([&] { return daemon.loop().status().fallback_active; }));
    ASSERT_TRUE(daemon.reset_fault().ok);
    daemon.loop().set_extra_tick_work_ns(400'000);  // > period: overruns and a deadline fault
    ASSERT_TRUE(test::wait_for([&] { return daemon.loop().status().deadline_fault; }));
    daemon.loop().set_extra_tick_work_ns(0);
    ASSERT_TRUE(daemon.reset_fault().ok);
    ASSERT_TRUE(daemon.switch_strategy("torque", {}).ok);
    const std::uint64_t until = daemon.loop().cycles() + 3000;
    ASSERT_TRUE(
        test::wait_for([&] { return daemon.loop().cycles() >= until; }, std::chrono::seconds(10)));
    daemon.shutdown();
    EXPECT_EQ(daemon.run(), 0);
    const LoopStatus s = daemon.loop().status();
    EXPECT_GE(s.cycles, 3000u);
    EXPECT_GE(s.swaps, 33u);
    EXPECT_GE(s.strategy_faults, 1u);
    EXPECT_GE(s.overruns, 3u);
    EXPECT_GE(static_cast<SimBackend&>(daemon.backend()).laps(), 2u);
  }
  EXPECT_EQ(g_loop_allocations.load(), 0u) << "heap allocations on the loop thread";
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Numerics, LoopAllocationTest,
                         ::testing::Combine(::testing::Values(Numeric::kFloat, Numeric::kFixed),
                                            ::testing::Bool()),
                         [](const auto& param_info) {
                           return std::string(to_string(std::get<0>(param_info.param))) +
                                  (std::get<1>(param_info.param) ? "_conditioning" : "");
                         });

class CvtLoopAllocationTest : public ::testing::TestWithParam<Numeric> {};

TEST_P(CvtLoopAllocationTest, CvtTickNeverAllocatesThroughSwapsFaultsOverrunsAndLaps) {
  // GIVEN the real daemon on cvt_sim with the cvt_cadence plugin WHEN thousands of CVT ticks run with set_param swaps, a NaN strategy and its fallback, resets, overruns and simulator laps THEN the loop thread allocated nothing
  const auto dir = test::make_plugin_dir("alloc_cvt", {"cvt_cadence"}, {});
  DaemonConfig config;
  config.plugin_dir = dir;
  config.strategy = "cvt_cadence";
  config.backend.kind = "cvt_sim";
  config.backend.cvt_sim.scenario = "uphill_constant";
  config.backend.cvt_sim.duration_s = 0.3;  // 300 ticks per lap: several laps per run
  config.loop = test::test_loop_config(1000, GetParam());
  config.loop.overrun_limit = 50;  // as above: the 1.4 ms hook latches it, late wakes do not
  config.loop.on_thread_start = [] { t_count_allocations = true; };
  config.loop.on_thread_exit = [] { t_count_allocations = false; };
  g_loop_allocations.store(0);
  {
    Daemon daemon(config);
    ASSERT_EQ(daemon.start(), "");
    ASSERT_EQ(g_loop_allocations.load(), 0u);
    for (int i = 0; i < 10; ++i) ASSERT_TRUE(daemon.set_param("mg2_max_torque_nm", 20.0 + i).ok);
    auto bad = std::make_unique<test::ScriptedCvtStrategy>("nan", 0.0, 5.0, GetParam());
    bad->misbehaviour = test::CvtMisbehaviour::kNaN;
    bad->after_steps = 50;
    ASSERT_TRUE(test::wait_for([&] {
      daemon.service();
      return !daemon.loop().swap_pending();
    }));
    ASSERT_EQ(daemon.loop().offer(std::move(bad)), nullptr);
    ASSERT_TRUE(test::wait_for([&] {
      daemon.service();
      return daemon.loop().status().fallback_active;
    }));
    ASSERT_TRUE(daemon.reset_fault().ok);
    daemon.loop().set_extra_tick_work_ns(1'400'000);  // > period: overruns and a deadline fault
    ASSERT_TRUE(test::wait_for([&] { return daemon.loop().status().deadline_fault; }));
    daemon.loop().set_extra_tick_work_ns(0);
    ASSERT_TRUE(daemon.reset_fault().ok);
    ASSERT_TRUE(daemon.switch_strategy("cvt_cadence", {}).ok);
    const std::uint64_t until = daemon.loop().cycles() + 1500;
    ASSERT_TRUE(
        test::wait_for([&] { return daemon.loop().cycles() >= until; }, std::chrono::seconds(10)));
    daemon.shutdown();
    EXPECT_EQ(daemon.run(), 0);
    const LoopStatus s = daemon.loop().status();
    EXPECT_GE(s.swaps, 12u);
    EXPECT_GE(s.strategy_faults, 1u);
    EXPECT_GE(s.overruns, 3u);
    EXPECT_GE(static_cast<CvtSimBackend&>(daemon.backend()).laps(), 2u);
  }
  EXPECT_EQ(g_loop_allocations.load(), 0u) << "heap allocations on the loop thread";
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Numerics, CvtLoopAllocationTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const auto& param_info) {
                           return std::string(to_string(param_info.param));
                         });

TEST(AllocationCounterTest, CountsAllocationsOfAMarkedThread) {
  // GIVEN the counting operator new WHEN a marked thread allocates THEN the counter sees it (the zero above is not vacuous)
  g_loop_allocations.store(0);
  std::thread([] {
    t_count_allocations = true;
    auto* p = new int(3);
    delete p;
    t_count_allocations = false;
  }).join();
  EXPECT_EQ(g_loop_allocations.load(), 1u);
}

}  // namespace
}  // namespace ebike::assistd
