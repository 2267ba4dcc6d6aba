// Ho et al. Tables 3 and 4 in the paper's simulation conditions: 30 N·m mean rectified-sine
// pedal torque at 30 cpm, 70 kg rider, flat, no wind, 30 s (ho_30s_30cpm.toml), each of the
// five methods sending its command straight to the simulated motor (the paper's study is
// open-loop: no speed limit, power cap or slew; harness::ChainConfig::apply_limiter = false).
//
// The absolute numbers of the tables cannot all be reproduced from the stated model
// (../shared/docs/seed-notes.md); the orderings can, and are asserted here row by row. The
// speed-ripple row is the exception explained in docs/ho-reproduction.md: two of its pairs
// contradict the acceleration-ripple row under any detrended measure, and the test asserts
// what the physics gives there, so that a change in either is seen.
#include <gtest/gtest.h>

#include <array>
#include <map>
#include <string>

#include "ebike/harness/run.hpp"
#include "ebike/scenario/load.hpp"

namespace ebike::harness {
namespace {

struct Results {
  std::map<std::string, eval::RideMetrics, std::less<>> metrics;
  std::map<std::string, RunResult, std::less<>> runs;
};

class HoReproductionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto loaded =
        scenario::load_scenario_file(EBIKE_SOURCE_DIR "/core_float/scenarios/ho_30s_30cpm.toml");
    ASSERT_TRUE(loaded.ok()) << loaded.error().to_string();
    scenario_ = loaded.scenario();
    scenario_.events.assist_level = {{0.0, 3}};  // Ho's laws ignore the level beyond "on"
    ChainConfig config = configure_for(scenario_, default_chain_config());
    config.apply_limiter = false;
    results_ = new Results;
    for (const char* law : {"nmt", "ct", "sppt", "dppt", "cgpt"}) {
      auto chain = make_chain(law, NumericKind::Float, config);
      ASSERT_NE(chain, nullptr) << law;
      RunResult run = run_closed_loop(scenario_, *chain);
      results_->metrics[law] = run.metrics;
      results_->runs[law] = std::move(run);
    }
  }
  static void TearDownTestSuite() {
    delete results_;
    results_ = nullptr;
  }
  static const eval::RideMetrics& m(std::string_view law) {
    return results_->metrics.find(law)->second;
  }

  // Mean of the actual motor torque and of the true pedal torque, and the pedal peak, over
  // [from_s, end]: Ho's DPPT has no assist in the first quarter turn (0.5 s at 30 cpm).
  struct Window {
    double mean_motor_nm = 0.0;
    double mean_pedal_nm = 0.0;
    double peak_pedal_nm = 0.0;
  };
  static Window window(std::string_view law, double from_s) {
    Window w;
    double n = 0.0;
    for (const TickRecord& t : results_->runs.find(law)->second.ticks) {
      if (t.truth.time_s < from_s) continue;
      w.mean_motor_nm += t.truth.motor_torque_nm;
      w.mean_pedal_nm += t.truth.pedal_torque_nm;
      w.peak_pedal_nm = std::max(w.peak_pedal_nm, t.truth.pedal_torque_nm);
      n += 1.0;
    }
    w.mean_motor_nm /= n;
    w.mean_pedal_nm /= n;
    return w;
  }

  static sim::Scenario scenario_;
  static Results* results_;
};

sim::Scenario HoReproductionTest::scenario_;
Results* HoReproductionTest::results_ = nullptr;

// Two results Ho prints as equal (SPPT and DPPT share the motor torque magnitude) are "equal"
// here when within this fraction: DPPT starts a quarter turn later, nothing else differs.
constexpr double kSameFraction = 0.05;

::testing::AssertionResult same(double a, double b, double fraction = kSameFraction) {
  if (std::abs(a - b) <= fraction * std::max(std::abs(a), std::abs(b)))
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << a << " and " << b << " differ by more than " << fraction * 100 << " %";
}

// GIVEN Ho's conditions WHEN each method rides 30 s THEN the mean pedal torque is the same 30 N·m
// for all (Table 3 row 1): the rider does not react to the motor in the paper's study.
TEST_F(HoReproductionTest, Table3AveragePedalTorqueIsThirtyForEveryMethod) {
  for (const char* law : {"nmt", "ct", "sppt", "dppt", "cgpt"}) {
    EXPECT_NEAR(m(law).mean_pedal_torque_nm, 30.0, 0.15) << law;
  }
}

// GIVEN Ho's conditions WHEN compared THEN mean motor torque orders CT > SPPT = DPPT > CGPT > NMT (row 2).
TEST_F(HoReproductionTest, Table3AverageMotorTorqueOrdering) {
  EXPECT_GT(m("ct").mean_motor_torque_nm, m("sppt").mean_motor_torque_nm);
  EXPECT_TRUE(same(m("sppt").mean_motor_torque_nm, m("dppt").mean_motor_torque_nm));
  EXPECT_GT(m("dppt").mean_motor_torque_nm, m("cgpt").mean_motor_torque_nm);
  EXPECT_GT(m("cgpt").mean_motor_torque_nm, m("nmt").mean_motor_torque_nm);
  EXPECT_EQ(m("nmt").mean_motor_torque_nm, 0.0);
}

// GIVEN Ho's conditions WHEN compared THEN SPPT and DPPT mean motor torque = rated × mean/peak of
// the simulated pedal waveform within 1 % (Ho prints 27.91 ≈ 45 × 30/48.78), over the assisted part.
TEST_F(HoReproductionTest, SpptAndDpptMeanMotorTorqueIsRatedTimesMeanOverPeak) {
  const double rated_nm = scenario_.bike.motor.max_torque_nm;
  for (const char* law : {"sppt", "dppt"}) {
    const Window w = window(law, 0.5);
    const double expected_nm = rated_nm * w.mean_pedal_nm / w.peak_pedal_nm;
    EXPECT_NEAR(w.mean_motor_nm, expected_nm, 0.01 * expected_nm) << law;
  }
}

// GIVEN Ho's conditions WHEN compared THEN max motor torque CT = SPPT = DPPT = rated > CGPT (row 3).
TEST_F(HoReproductionTest, Table3MaxMotorTorqueOrdering) {
  const double rated_nm = scenario_.bike.motor.max_torque_nm;
  for (const char* law : {"ct", "sppt", "dppt"})
    EXPECT_NEAR(m(law).max_motor_torque_nm, rated_nm, 0.05) << law;
  EXPECT_LT(m("cgpt").max_motor_torque_nm, rated_nm - 0.5);
  EXPECT_EQ(m("nmt").max_motor_torque_nm, 0.0);
}

// GIVEN Ho's conditions WHEN compared THEN mean speed orders CT > SPPT = DPPT > CGPT > NMT (row 5).
TEST_F(HoReproductionTest, Table3AverageSpeedOrdering) {
  EXPECT_GT(m("ct").mean_speed_rad_s, m("sppt").mean_speed_rad_s);
  EXPECT_TRUE(same(m("sppt").mean_speed_rad_s, m("dppt").mean_speed_rad_s));
  EXPECT_GT(m("dppt").mean_speed_rad_s, m("cgpt").mean_speed_rad_s);
  EXPECT_GT(m("cgpt").mean_speed_rad_s, m("nmt").mean_speed_rad_s);
}

// GIVEN Ho's conditions WHEN compared THEN acceleration ripple orders SPPT > CT > NMT > DPPT > CGPT (row 6).
TEST_F(HoReproductionTest, Table3AccelerationRippleOrdering) {
  EXPECT_GT(m("sppt").accel_ripple_rad_s2, m("ct").accel_ripple_rad_s2);
  EXPECT_GT(m("ct").accel_ripple_rad_s2, m("nmt").accel_ripple_rad_s2);
  EXPECT_GT(m("nmt").accel_ripple_rad_s2, m("dppt").accel_ripple_rad_s2);
  EXPECT_GT(m("dppt").accel_ripple_rad_s2, m("cgpt").accel_ripple_rad_s2);
}

// GIVEN Ho's conditions WHEN compared THEN mean acceleration orders CT > SPPT = DPPT > CGPT > NMT (row 7).
TEST_F(HoReproductionTest, Table3AverageAccelerationOrdering) {
  EXPECT_GT(m("ct").mean_accel_rad_s2, m("sppt").mean_accel_rad_s2);
  EXPECT_TRUE(same(m("sppt").mean_accel_rad_s2, m("dppt").mean_accel_rad_s2));
  EXPECT_GT(m("dppt").mean_accel_rad_s2, m("cgpt").mean_accel_rad_s2);
  EXPECT_GT(m("cgpt").mean_accel_rad_s2, m("nmt").mean_accel_rad_s2);
}

// GIVEN Ho's conditions WHEN compared THEN the speed-ripple pairs that agree with the acceleration
// ripples hold (SPPT, CT > NMT > DPPT, CGPT), and the two that contradict them come out as the
// physics says: SPPT > CT (twice CT's acceleration ripple at the same stroke frequency) and
// DPPT ≈ CGPT (DPPT's ripple is at twice the stroke frequency) — docs/ho-reproduction.md.
TEST_F(HoReproductionTest, Table3SpeedRippleOrdering) {
  EXPECT_GT(m("sppt").speed_ripple_rad_s, m("nmt").speed_ripple_rad_s);
  EXPECT_GT(m("ct").speed_ripple_rad_s, m("nmt").speed_ripple_rad_s);
  EXPECT_GT(m("nmt").speed_ripple_rad_s, m("dppt").speed_ripple_rad_s);
  EXPECT_GT(m("nmt").speed_ripple_rad_s, m("cgpt").speed_ripple_rad_s);
  // Deviations from the paper's row, asserted so that a change is noticed:
  EXPECT_GT(m("sppt").speed_ripple_rad_s, m("ct").speed_ripple_rad_s);
  EXPECT_TRUE(same(m("dppt").speed_ripple_rad_s, m("cgpt").speed_ripple_rad_s, 0.25));
}

// GIVEN Ho's conditions WHEN each method rides to 15 rad/s THEN the time orders
// NMT > CGPT > SPPT = DPPT > CT (Table 4; the quarter-turn start makes DPPT a little slower).
TEST_F(HoReproductionTest, Table4TimeToFifteenRadPerSecondOrdering) {
  for (const char* law : {"nmt", "ct", "sppt", "dppt", "cgpt"}) {
    ASSERT_TRUE(m(law).time_to_target_s.has_value()) << law << " never reached 15 rad/s";
  }
  EXPECT_GT(*m("nmt").time_to_target_s, *m("cgpt").time_to_target_s);
  EXPECT_GT(*m("cgpt").time_to_target_s, *m("dppt").time_to_target_s);
  EXPECT_GE(*m("dppt").time_to_target_s, *m("sppt").time_to_target_s);
  EXPECT_TRUE(same(*m("sppt").time_to_target_s, *m("dppt").time_to_target_s, 0.15));
  EXPECT_GT(*m("sppt").time_to_target_s, *m("ct").time_to_target_s);
}

}  // namespace
}  // namespace ebike::harness
