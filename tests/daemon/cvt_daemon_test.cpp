// The daemon on the CVT drivetrain: the cvt_sim backend with the built-in cvt_cadence plugin,
// driven through the ControlHandler calls: status (drivetrain, estimator block), swaps between
// cvt_cadence instances (set_param, switch) on one cycle boundary within the MG2 slew, and the
// refusal of strategies of the other drivetrain at start-up and on switch, both ways.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "cvt_test_support.hpp"
#include "daemon_test_support.hpp"
#include "ebike/assistd/cvt_safe_strategy.hpp"
#include "ebike/assistd/daemon.hpp"

namespace ebike::assistd {
namespace {

constexpr std::uint32_t kPeriodUs = 1000;  // the cvt_cadence law's dt_s

class CvtDaemonTest : public ::testing::TestWithParam<Numeric> {
 protected:
  ~CvtDaemonTest() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  DaemonConfig config(const std::string& tag, const std::string& scenario) {
    dir_ = test::make_plugin_dir(tag + "_" + std::string(to_string(GetParam())),
                                 {"cvt_cadence", "torque", "noassist"}, {});
    DaemonConfig c;
    c.plugin_dir = dir_;
    c.strategy = "cvt_cadence";
    c.loop = test::test_loop_config(kPeriodUs, GetParam());
    c.backend.kind = "cvt_sim";
    c.backend.cvt_sim.scenario = scenario;
    return c;
  }
  std::filesystem::path dir_;
};

TEST_P(CvtDaemonTest, StatusReportsTheCvtDrivetrainAndTheEstimate) {
  // GIVEN assistd's core on cvt_sim (start_from_standstill) with cvt_cadence WHEN it rides 1.5 s THEN status names the cvt drivetrain, the cvt_safe fallback and an estimator block whose bike speed follows the simulator's
  Daemon daemon(config("status", "start_from_standstill"));
  ASSERT_EQ(daemon.start(), "");
  ASSERT_TRUE(
      test::wait_for([&] { return daemon.loop().cycles() > 1500; }, std::chrono::seconds(10)));
  const ControlReply r = daemon.status();
  ASSERT_TRUE(r.ok);
  const auto& j = r.result;
  EXPECT_EQ(j.at("drivetrain"), "cvt");
  EXPECT_EQ(j.at("backend").at("name"), "cvt_sim");
  EXPECT_EQ(j.at("strategy").at("name"), "cvt_cadence");
  EXPECT_EQ(j.at("strategy").at("drivetrain"), "cvt");
  EXPECT_EQ(j.at("strategy").at("fallback"), std::string(CvtSafeStrategy::kName));
  const auto& e = j.at("estimator");
  EXPECT_EQ(e.at("enabled"), true);
  EXPECT_EQ(e.at("numeric"), std::string(to_string(GetParam())));
  EXPECT_EQ(e.at("scheme"), "explicit_euler");
  EXPECT_EQ(e.at("valid"), true);
  const double truth = static_cast<CvtSimBackend&>(daemon.backend()).bike_speed_mps();
  EXPECT_GT(truth, 0.3) << "the rider is under way after 1.5 s";
  // Status reads two different ticks (the estimate, then the backend): 1 ms apart at < 2 m/s².
  EXPECT_NEAR(e.at("bike_speed_mps").get<double>(), truth, 0.2);
  EXPECT_EQ(j.at("limiter").at("kind"), "cvt");
  EXPECT_EQ(j.at("limiter").at("state"), "normal");
  EXPECT_TRUE(j.at("cvt").contains("mg1_speed_target_rad_s"));
  EXPECT_TRUE(j.at("cvt").contains("mg2_torque_requested_nm"));
  const ControlReply plugins = daemon.list_plugins();
  for (const auto& p : plugins.result)
    EXPECT_EQ(p.at("drivetrain"), p.at("name") == "cvt_cadence" ? "cvt" : "torque") << p.dump();
  daemon.shutdown();
  EXPECT_EQ(daemon.run(), 0);
}

TEST_P(CvtDaemonTest, SetParamSwapsCvtCadenceInstancesOnOneBoundaryWithinTheMg2Slew) {
  // GIVEN cvt_cadence climbing (uphill_constant) WHEN set_param and switch swap in new cvt_cadence instances THEN each swap changes the generation exactly at its reply's swap_cycle, every cycle appears once, and MG2 moves across each boundary by at most the CVT limiter's slew step
  Daemon daemon(config("swap", "uphill_constant"));
  ASSERT_EQ(daemon.start(), "");
  auto sub = daemon.telemetry().subscribe(1 << 14);
  ASSERT_TRUE(
      test::wait_for([&] { return daemon.loop().cycles() > 500; }, std::chrono::seconds(10)));
  std::vector<std::uint64_t> swap_cycles;
  for (int i = 0; i < 6; ++i) {
    const ControlReply r = (i % 2 == 0) ? daemon.set_param("mg2_max_torque_nm", 20.0 + i)
                                        : daemon.switch_strategy("cvt_cadence", {});
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.result.at("drivetrain"), "cvt");
    swap_cycles.push_back(r.result.at("swap_cycle").get<std::uint64_t>());
    ASSERT_TRUE(test::wait_for([&] { return daemon.loop().cycles() > swap_cycles.back() + 100; }));
  }
  daemon.shutdown();
  ASSERT_EQ(daemon.run(), 0);
  std::vector<TelemetryRecord> records;
  sub->poll(records);
  ASSERT_EQ(sub->dropped(), 0u);
  ASSERT_FALSE(records.empty());
  const std::uint64_t first = records.front().cycle;
  const cvt::CvtLimiterParams p{};
  // Slew step per tick; +1e-6 N·m: the fixed step is rounded to a Q8_23 LSB (1.2e-7).
  const double step = p.mg2_max_rate_nm_s * static_cast<double>(kPeriodUs) * 1e-6 + 1e-6;
  double largest_mg2 = 0.0;
  for (std::size_t i = 1; i < records.size(); ++i)
    ASSERT_EQ(records[i].cycle, first + i) << "every cycle once, in order";
  for (const std::uint64_t swap : swap_cycles) {
    ASSERT_GT(swap, first);
    const TelemetryRecord& k = records[swap - 1 - first];
    const TelemetryRecord& k1 = records[swap - first];
    EXPECT_EQ(k1.strategy_generation, k.strategy_generation + 1) << "swap at " << swap;
    EXPECT_EQ(records[swap - 2 - first].strategy_generation, k.strategy_generation);
    EXPECT_LE(std::fabs(k1.cvt_mg2_torque_nm - k.cvt_mg2_torque_nm), step) << "swap at " << swap;
    largest_mg2 = std::max(largest_mg2, std::fabs(k.cvt_mg2_torque_nm));
  }
  std::printf("[ cvt swaps ] %zu records, largest |MG2| at a swap %.3f N·m, slew step %.3f N·m\n",
              records.size(), largest_mg2, step);
  const LoopStatus s = daemon.loop().status();
  EXPECT_EQ(s.strategy_faults, 0u);
  EXPECT_GE(s.swaps, 6u);
}

TEST_P(CvtDaemonTest, StrategiesOfTheOtherDrivetrainAreRefusedNamingBoth) {
  // GIVEN a CVT daemon and a torque daemon WHEN each is asked (at start-up or by switch) for a strategy of the other drivetrain THEN it refuses with a message naming both drivetrains and keeps running the strategy it had
  {
    DaemonConfig c = config("refuse_start", "uphill_constant");
    c.strategy = "torque";
    Daemon daemon(c);
    const std::string error = daemon.start();
    EXPECT_NE(error.find("strategy.name"), std::string::npos) << error;
    EXPECT_NE(error.find("torque drivetrain"), std::string::npos) << error;
    EXPECT_NE(error.find("cvt drivetrain"), std::string::npos) << error;
  }
  {
    Daemon daemon(config("refuse_cvt", "uphill_constant"));
    ASSERT_EQ(daemon.start(), "");
    const ControlReply r = daemon.switch_strategy("torque", {});
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("torque drivetrain"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("cvt_sim backend is a cvt drivetrain"), std::string::npos) << r.error;
    EXPECT_EQ(daemon.status().result.at("strategy").at("name"), "cvt_cadence");
    EXPECT_EQ(daemon.loop().status().generation, 0u);
    daemon.shutdown();
    EXPECT_EQ(daemon.run(), 0);
  }
  {
    DaemonConfig c = config("refuse_torque", "uphill_constant");
    c.strategy = "torque";
    c.backend.kind = "sim";
    Daemon daemon(c);
    ASSERT_EQ(daemon.start(), "");
    const ControlReply r = daemon.switch_strategy("cvt_cadence", {});
    ASSERT_FALSE(r.ok);
    EXPECT_NE(r.error.find("cvt drivetrain"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("sim backend is a torque drivetrain"), std::string::npos) << r.error;
    EXPECT_EQ(daemon.status().result.at("drivetrain"), "torque");
    EXPECT_EQ(daemon.status().result.at("estimator").at("enabled"), false);
    EXPECT_EQ(daemon.loop().status().generation, 0u);
    daemon.shutdown();
    EXPECT_EQ(daemon.run(), 0);
  }
}

INSTANTIATE_TEST_SUITE_P(Numerics, CvtDaemonTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const auto& param_info) {
                           return std::string(to_string(param_info.param));
                         });

}  // namespace
}  // namespace ebike::assistd
