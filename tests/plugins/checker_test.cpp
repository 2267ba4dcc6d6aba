// ebike-plugin-check: passes a built-in plugin, fails a plugin whose float and fixed
// implementations differ; the engine (check_plugin) and the program's exit code.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <variant>

#include "ebike/plugincheck/check.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::plugincheck {
namespace {

namespace fs = std::filesystem;

struct ProcessRun {
  int exit_code = -1;
  std::string output;
};

ProcessRun run(const std::string& command) {
  ProcessRun r;
  std::FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, pipe) != nullptr) r.output += buf;
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

class PluginCheckerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One short scenario (the flat ride, 4 s) keeps the test fast under the sanitizers.
    std::ifstream in(EBIKE_SOURCE_DIR "/core_float/scenarios/flat.toml");
    std::stringstream text;
    text << in.rdbuf();
    std::string toml = text.str();
    const auto at = toml.find("duration_s = 60.0");
    ASSERT_NE(at, std::string::npos);
    toml.replace(at, std::string("duration_s = 60.0").size(), "duration_s = 4.0");
    std::ofstream(scenarios_.path() / "flat_4s.toml") << toml;
    options_.scenario_dir = scenarios_.path();
  }
  plugintest::TempDir scenarios_;
  CheckOptions options_;
};

TEST_F(PluginCheckerTest, BuiltinPluginPasses) {
  // GIVEN the built-in power plugin WHEN checked over a scenario THEN every sample agrees within 1e-4 N·m and the verdict is PASS
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libebike_strategy_power.so")));
  const CheckReport report = check_plugin(host, "power", options_);
  ASSERT_EQ(report.scenarios.size(), 1u);
  const ScenarioResult& s = report.scenarios[0];
  EXPECT_EQ(s.error, "");
  EXPECT_EQ(s.samples, 4000u);
  EXPECT_LE(s.max_motor_error_nm, 1e-4);
  EXPECT_EQ(s.faults, 0u);
  EXPECT_TRUE(report.passed());
}

TEST_F(PluginCheckerTest, InconsistentPluginFails) {
  // GIVEN a plugin whose fixed output is 1 N·m above its float output WHEN checked THEN the law error is 1 N·m and the verdict is FAIL
  pluginhost::PluginHost host(plugintest::kBadPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libinconsistent.so")));
  const CheckReport report = check_plugin(host, "inconsistent", options_);
  ASSERT_EQ(report.scenarios.size(), 1u);
  EXPECT_NEAR(report.scenarios[0].max_law_error_nm, 1.0, 1e-6);
  EXPECT_FALSE(report.passed());
}

TEST_F(PluginCheckerTest, ParametersFollowTheBikeAndAreSnapped) {
  // GIVEN the power plugin and a scenario WHEN the checker picks its parameters THEN the wheel radius is the bike's, snapped to 2^-15
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libebike_strategy_power.so")));
  sim::Scenario scenario;
  scenario.bike.wheel_radius_m = 0.3;
  const auto values = plugin_params(*host.find("power"), scenario, options_);
  const double r = values.at("wheel_radius_m");
  EXPECT_NEAR(r, 0.3, 1.0 / 65536.0);
  EXPECT_EQ(r * 32768.0, std::round(r * 32768.0));
}

TEST_F(PluginCheckerTest, ProgramExitCodesArePassAndFail) {
  // GIVEN the checker program WHEN run on a built-in and on the inconsistent plugin THEN exit 0 with PASS, then exit 1 with FAIL
  const std::string exe = EBIKE_PLUGIN_CHECK_EXE;
  const std::string scenarios = " --scenarios " + scenarios_.path().string() + " ";
  const ProcessRun good = run(exe + scenarios + plugintest::builtin_file("cadence").string());
  EXPECT_EQ(good.exit_code, 0) << good.output;
  EXPECT_NE(good.output.find("plugin      cadence"), std::string::npos) << good.output;
  EXPECT_NE(good.output.find("\nPASS"), std::string::npos) << good.output;
  const ProcessRun bad = run(exe + scenarios + plugintest::bad_file("inconsistent").string());
  EXPECT_EQ(bad.exit_code, 1) << bad.output;
  EXPECT_NE(bad.output.find("\nFAIL"), std::string::npos) << bad.output;
  const ProcessRun help = run(exe + " --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.output.find("--tolerance-nm"), std::string::npos);
}

TEST_F(PluginCheckerTest, CvtBuiltinPluginPassesOnThePresetRides) {
  // GIVEN the built-in cvt_cadence plugin WHEN checked on the five CVT presets cut to 2 s (EKF in the loop) THEN every ride has 2000 samples within the format bound, no fault, and PASS
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libebike_strategy_cvt_cadence.so")));
  options_.cvt_duration_s = 2.0;
  const CheckReport report = check_plugin(host, "cvt_cadence", options_);
  EXPECT_EQ(report.drivetrain, pluginhost::Drivetrain::kCvt);
  ASSERT_EQ(report.scenarios.size(), 5u);
  const CvtTolerance bound = cvt_tolerance(2000);
  double largest_mg1_error = 0.0;
  for (const ScenarioResult& s : report.scenarios) {
    SCOPED_TRACE(s.scenario);
    EXPECT_EQ(s.error, "");
    EXPECT_TRUE(s.cvt);
    EXPECT_EQ(s.samples, 2000u);
    EXPECT_EQ(s.cvt_tolerance.mg1_rad_s, bound.mg1_rad_s);
    EXPECT_EQ(s.cvt_tolerance.mg2_nm, bound.mg2_nm);
    EXPECT_LE(s.max_mg1_error_rad_s, bound.mg1_rad_s);
    EXPECT_LE(s.max_mg2_error_nm, bound.mg2_nm);
    EXPECT_EQ(s.out_of_range, 0u);
    EXPECT_EQ(s.faults, 0u);
    largest_mg1_error = std::max(largest_mg1_error, s.max_mg1_error_rad_s);
  }
  // The two numerics were really compared: the fixed arithmetic differs somewhere.
  EXPECT_GT(largest_mg1_error, 0.0);
  EXPECT_TRUE(report.passed());
}

TEST_F(PluginCheckerTest, InconsistentCvtPluginFails) {
  // GIVEN a CVT plugin whose fixed MG2 target is 1 N·m above its float one WHEN checked THEN the MG2 error is 1 N·m and the verdict is FAIL
  pluginhost::PluginHost host(plugintest::kBadPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libcvt_inconsistent.so")));
  options_.cvt_duration_s = 0.5;
  const CheckReport report = check_plugin(host, "cvt_inconsistent", options_);
  ASSERT_EQ(report.scenarios.size(), 5u);
  // 1 N·m, give or take the float-vs-Q8_23 rounding of 0.5 x the rider torque (2^-24 N·m).
  EXPECT_NEAR(report.scenarios[0].max_mg2_error_nm, 1.0, 1e-6);
  EXPECT_FALSE(report.scenarios[0].passed(report.tolerance_nm));
  EXPECT_FALSE(report.passed());
}

TEST_F(PluginCheckerTest, ProgramChecksCvtPlugins) {
  // GIVEN the checker program WHEN run on cvt_cadence and on the inconsistent CVT plugin THEN exit 0 with the drivetrain and PASS, then exit 1 with FAIL
  const std::string exe = std::string(EBIKE_PLUGIN_CHECK_EXE) + " --cvt-duration-s 1 ";
  const ProcessRun good = run(exe + plugintest::builtin_file("cvt_cadence").string());
  EXPECT_EQ(good.exit_code, 0) << good.output;
  EXPECT_NE(good.output.find("drivetrain  cvt"), std::string::npos) << good.output;
  EXPECT_NE(good.output.find("stop_pedalling_at_speed"), std::string::npos) << good.output;
  EXPECT_NE(good.output.find("\nPASS (tolerance MG1"), std::string::npos) << good.output;
  const ProcessRun bad = run(exe + plugintest::bad_file("cvt_inconsistent").string());
  EXPECT_EQ(bad.exit_code, 1) << bad.output;
  EXPECT_NE(bad.output.find("\nFAIL"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace ebike::plugincheck
