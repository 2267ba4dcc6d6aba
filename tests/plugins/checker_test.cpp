// ebike-plugin-check: passes a built-in plugin, fails a plugin whose float and fixed
// implementations differ; the engine (check_plugin) and the program's exit code; every shipped
// plugin passes with the checker's defaults (the built-in laws' derived tolerances).
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "ebike/harness/chain.hpp"
#include "ebike/harness/law_tolerance.hpp"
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
    write_flat_ride(scenarios_, "4.0", "flat_4s.toml");
    options_.scenario_dir = scenarios_.path();
  }
  // The shipped flat ride with its duration_s replaced, as `name` in `dir`.
  static void write_flat_ride(const plugintest::TempDir& dir, const char* duration_s,
                              const char* name) {
    std::ifstream in(EBIKE_SOURCE_DIR "/core_float/scenarios/flat.toml");
    std::stringstream text;
    text << in.rdbuf();
    std::string toml = text.str();
    const std::string shipped = "duration_s = 60.0";
    const auto at = toml.find(shipped);
    ASSERT_NE(at, std::string::npos);
    toml.replace(at, shipped.size(), std::string("duration_s = ") + duration_s);
    std::ofstream(dir.path() / name) << toml;
  }
  // A plugin of the bad-plugin dir named like built-in law `law`, checked with the defaults: it
  // must get the generic tolerance, with `why` and the words "generic tolerance" in the reason.
  CheckReport check_named_like(const char* file, const char* law, const char* why) {
    pluginhost::PluginHost host(plugintest::kBadPluginDir);
    EXPECT_TRUE(std::holds_alternative<std::string>(host.load(file)));
    CheckReport report = check_plugin(host, law, options_);
    EXPECT_FALSE(report.tolerance.derived);
    EXPECT_EQ(report.tolerance.law_nm, kGenericToleranceNm);
    EXPECT_EQ(report.tolerance.motor_nm, kGenericToleranceNm);
    plugintest::expect_contains(report.tolerance.reason, why);
    plugintest::expect_contains(report.tolerance.reason, "generic tolerance");
    return report;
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
  EXPECT_FALSE(report.scenarios[0].passed(report.tolerance));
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

TEST_F(PluginCheckerTest, DefaultToleranceIsTheBuiltinLawsDerivedBound) {
  // GIVEN every law of the cores and a name that is none WHEN the candidate default tolerance is asked THEN a law gets its derived bound from the shared table (plus the limiter's 1e-4 on the motor) and any other plugin the generic 1e-4
  const std::vector<std::string_view> laws = harness::law_names();
  EXPECT_EQ(harness::kLawTolerances.size(), laws.size());  // one entry per law, no stale one
  for (std::string_view law : laws) {
    SCOPED_TRACE(law);
    const std::optional<double> bound = harness::law_tolerance_nm(law);
    ASSERT_TRUE(bound.has_value());
    EXPECT_GT(*bound, 0.0);
    const TorqueTolerance t = default_tolerance(law);
    EXPECT_TRUE(t.derived);
    EXPECT_EQ(t.law_nm, *bound);
    EXPECT_EQ(t.motor_nm, *bound + harness::kLimiterToleranceNm);
  }
  const TorqueTolerance other = default_tolerance("gentle_ratio");
  EXPECT_FALSE(other.derived);
  EXPECT_EQ(other.law_nm, kGenericToleranceNm);
  EXPECT_EQ(other.motor_nm, kGenericToleranceNm);
}

TEST_F(PluginCheckerTest, RealDobIsGrantedItsDerivedTolerance) {
  // GIVEN the built-in dob plugin WHEN checked with the defaults THEN its outputs are the core law's bit for bit and it gets dob's derived bound, with the reason
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load(plugintest::builtin_file("dob"))));
  const CheckReport report = check_plugin(host, "dob", options_);
  EXPECT_TRUE(report.tolerance.derived) << report.tolerance.reason;
  EXPECT_EQ(report.tolerance.law_nm, *harness::law_tolerance_nm("dob"));
  plugintest::expect_contains(report.tolerance.reason, "derived for the built-in law 'dob'");
  plugintest::expect_contains(report.tolerance.reason, "bit for bit");
  EXPECT_TRUE(report.passed());
}

TEST_F(PluginCheckerTest, PluginNamedDobButNotDobGetsTheGenericToleranceAndFails) {
  // GIVEN a third-party plugin named "dob" computing 0.5 x pedal torque with a fixed path 2^-10 N·m above its float path WHEN checked THEN the generic 1e-4 applies (not dob's 4.5e-2, which the gap is within), the reason says why, and the verdict is FAIL
  const CheckReport report =
      check_named_like("libnamed_dob.so", "dob", "named like the built-in law 'dob' but");
  ASSERT_EQ(report.scenarios.size(), 1u);
  // 2^13 LSB of Q8_23, give or take the fixed path's own error: the pedal torque rounded to
  // Q8_23 (2^-24) times the gain 0.5, plus the rounded product (2^-24): 1.5 x 2^-24 N·m.
  EXPECT_NEAR(report.scenarios[0].max_law_error_nm, 0x1p-10, 0x1.8p-24);
  EXPECT_LT(report.scenarios[0].max_law_error_nm, default_tolerance("dob").law_nm);
  EXPECT_FALSE(report.passed());
}

TEST_F(PluginCheckerTest, PluginNamedTorqueWithOtherOutputsGetsTheGenericToleranceAndPasses) {
  // GIVEN a third-party plugin named "torque" (with a parameter named like the law's) whose float and fixed paths differ by 2^-17 N·m WHEN checked THEN its outputs differ from the core torque law, the generic 1e-4 applies (not torque's 1e-6, which it exceeds) and the verdict is PASS
  const CheckReport report =
      check_named_like("libnamed_torque.so", "torque",
                       "named like the built-in law 'torque' but its outputs differ from it");
  ASSERT_EQ(report.scenarios.size(), 1u);
  EXPECT_NEAR(report.scenarios[0].max_law_error_nm, 0x1p-17, 0x1.8p-24);  // as for named_dob
  EXPECT_GT(report.scenarios[0].max_law_error_nm, default_tolerance("torque").law_nm);
  EXPECT_TRUE(report.passed());
}

TEST_F(PluginCheckerTest, DerivedToleranceNeedsTheEquivalenceSuitesSetUp) {
  // GIVEN the real dob plugin WHEN checked with --param, with --assist-level, without snapping, or on a ride longer than 70 s THEN the generic 1e-4 applies and the reason names the cause
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load(plugintest::builtin_file("dob"))));
  CheckOptions with_param = options_;
  with_param.params["fan_dob_bandwidth_rad_s"] = 1.0;
  CheckOptions with_level = options_;
  with_level.assist_level = 3;
  CheckOptions no_snap = options_;
  no_snap.snap_params = false;
  for (const auto& [options, cause] :
       {std::pair{with_param, "--param was given"}, std::pair{with_level, "--assist-level"},
        std::pair{no_snap, "--no-snap"}}) {
    SCOPED_TRACE(cause);
    const CheckReport report = check_plugin(host, "dob", options);
    EXPECT_FALSE(report.tolerance.derived);
    EXPECT_EQ(report.tolerance.law_nm, kGenericToleranceNm);
    plugintest::expect_contains(report.tolerance.reason, cause);
  }
  // A ride one second beyond the 70 s the accumulating bounds are derived for.
  plugintest::TempDir dir;
  write_flat_ride(dir, "71.0", "flat_71s.toml");
  CheckOptions long_ride = options_;
  long_ride.scenario_dir = dir.path();
  const CheckReport report = check_plugin(host, "dob", long_ride);
  EXPECT_FALSE(report.tolerance.derived);
  plugintest::expect_contains(report.tolerance.reason, "'flat_71s' lasts 71 s");
}

TEST_F(PluginCheckerTest, FloatOutputKeepsTheGenericRangeSlack) {
  // GIVEN a plugin whose float and fixed outputs are both -2^-10 N·m (-9.8e-4) on every tick WHEN checked with a 0.05 N·m tolerance THEN the float output's dips still count as range violations (its slack stays 1e-4) while the fixed output's do not; with the generic tolerance both count
  pluginhost::PluginHost host(plugintest::kBadPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libnegative_offset.so")));
  const CheckReport generic = check_plugin(host, "negative_offset", options_);
  CheckOptions wide = options_;
  wide.tolerance_nm = 0.05;
  const CheckReport loose = check_plugin(host, "negative_offset", wide);
  ASSERT_EQ(generic.scenarios.size(), 1u);
  ASSERT_EQ(loose.scenarios.size(), 1u);
  const std::size_t samples = loose.scenarios[0].samples;
  ASSERT_GT(samples, 0u);
  EXPECT_EQ(loose.scenarios[0].out_of_range, samples);  // every float sample, no fixed one
  EXPECT_FALSE(loose.passed());
  EXPECT_EQ(generic.scenarios[0].out_of_range, 2 * samples);  // both, on every tick
}

TEST_F(PluginCheckerTest, ProgramRejectsNonFiniteTolerances) {
  // GIVEN the checker program WHEN a tolerance is NaN, infinite or negative THEN it refuses with a clear error and a non-zero exit, before checking anything
  const std::string exe =
      std::string(EBIKE_PLUGIN_CHECK_EXE) + " --scenarios " + scenarios_.path().string() + " ";
  const std::string plugin = " " + plugintest::builtin_file("cadence").string();
  for (const std::string option :
       {"--tolerance-nm nan", "--tolerance-nm inf", "--tolerance-nm -1e-4",
        "--tolerance-mg1-rad-s nan", "--tolerance-mg2-nm -inf"}) {
    SCOPED_TRACE(option);
    const ProcessRun r = run(exe + option + plugin);
    EXPECT_NE(r.exit_code, 0) << r.output;
    plugintest::expect_contains(r.output, "must be a finite number >= 0");
    EXPECT_EQ(r.output.find("PASS"), std::string::npos) << r.output;
  }
}

TEST_F(PluginCheckerTest, ProgramPrintsTheToleranceAndWhyBeforeTheResults) {
  // GIVEN the checker program WHEN run on the real dob and on the plugin named "dob" that is not it THEN the tolerance line precedes the results table: derived for the first, generic with the reason for the second (which FAILs)
  const std::string exe =
      std::string(EBIKE_PLUGIN_CHECK_EXE) + " --scenarios " + scenarios_.path().string() + " ";
  const ProcessRun real = run(exe + plugintest::builtin_file("dob").string());
  EXPECT_EQ(real.exit_code, 0) << real.output;
  const auto real_line = real.output.find(
      "\ntolerance   0.045 N·m law, 0.0451 N·m motor: derived for the built-in law 'dob'");
  EXPECT_NE(real_line, std::string::npos) << real.output;
  EXPECT_LT(real_line, real.output.find("\nscenario ")) << real.output;
  const ProcessRun fake = run(exe + plugintest::bad_file("named_dob").string());
  EXPECT_EQ(fake.exit_code, 1) << fake.output;
  const auto fake_line = fake.output.find(
      "\ntolerance   0.0001 N·m law, 0.0001 N·m motor: named like the built-in law 'dob' but");
  EXPECT_NE(fake_line, std::string::npos) << fake.output;
  EXPECT_LT(fake_line, fake.output.find("\nscenario ")) << fake.output;
  EXPECT_NE(fake.output.find("\nFAIL (tolerance 0.0001 N·m law, 0.0001 N·m motor)"),
            std::string::npos)
      << fake.output;
}

TEST_F(PluginCheckerTest, ProgramTolerancesAroundTheMeasuredDobErrorDecideTheVerdict) {
  // GIVEN dob's largest |float - fixed| measured by check_plugin on the 60 s flat ride WHEN the program runs with --tolerance-nm just below it THEN FAIL; just above it THEN PASS; with its defaults THEN PASS against the derived bound
  plugintest::TempDir dir;
  std::filesystem::copy_file(EBIKE_SOURCE_DIR "/core_float/scenarios/flat.toml",
                             dir.path() / "flat.toml");
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load(plugintest::builtin_file("dob"))));
  CheckOptions options;
  options.scenario_dir = dir.path();
  const CheckReport measured = check_plugin(host, "dob", options);
  ASSERT_EQ(measured.scenarios.size(), 1u);
  // --tolerance-nm applies to the law and the motor output alike: the larger one decides.
  const double worst_nm =
      std::max(measured.scenarios[0].max_law_error_nm, measured.scenarios[0].max_motor_error_nm);
  ASSERT_GT(worst_nm, 0.0);  // the two numerics differ somewhere, else there is nothing to test
  const auto arg = [](double v) {
    std::ostringstream out;
    out.precision(17);  // round-trips a double exactly
    out << v;
    return out.str();
  };
  const std::string exe =
      std::string(EBIKE_PLUGIN_CHECK_EXE) + " --scenarios " + dir.path().string() + " ";
  const std::string dob = " " + plugintest::builtin_file("dob").string();
  const ProcessRun below = run(exe + "--tolerance-nm " + arg(worst_nm * (1.0 - 1e-9)) + dob);
  EXPECT_EQ(below.exit_code, 1) << below.output;
  EXPECT_NE(below.output.find("\nFAIL (tolerance"), std::string::npos) << below.output;
  const ProcessRun above = run(exe + "--tolerance-nm " + arg(worst_nm * (1.0 + 1e-9)) + dob);
  EXPECT_EQ(above.exit_code, 0) << above.output;
  EXPECT_NE(above.output.find("\nPASS (tolerance"), std::string::npos) << above.output;
  const ProcessRun defaults = run(exe + dob);
  EXPECT_EQ(defaults.exit_code, 0) << defaults.output;
  EXPECT_NE(defaults.output.find("\nPASS (tolerance 0.045 N·m law, 0.0451 N·m motor; derived for "
                                 "the built-in law 'dob')"),
            std::string::npos)
      << defaults.output;
}

// Every shipped strategy plugin: the 16 laws of the cores, noassist and cvt_cadence (18).
std::vector<std::string> shipped_plugins() {
  std::vector<std::string> names;
  for (std::string_view law : harness::law_names()) names.emplace_back(law);
  names.emplace_back("noassist");
  names.emplace_back("cvt_cadence");
  return names;
}

TEST(ShippedPluginsTest, EveryBuiltPluginIsInTheShippedSet) {
  // GIVEN the plugin directory of the build WHEN its libebike_strategy_*.so files are listed THEN they are exactly the 18 shipped plugins the checker test below covers
  std::vector<std::string> built;
  for (const auto& entry : std::filesystem::directory_iterator(plugintest::kPluginDir)) {
    const std::string file = entry.path().filename().string();
    const std::string prefix = "libebike_strategy_";
    if (file.rfind(prefix, 0) == 0 && entry.path().extension() == ".so")
      built.push_back(file.substr(prefix.size(), file.size() - prefix.size() - 3));
  }
  std::vector<std::string> shipped = shipped_plugins();
  std::sort(built.begin(), built.end());
  std::sort(shipped.begin(), shipped.end());
  EXPECT_EQ(shipped.size(), 18u);
  EXPECT_EQ(built, shipped);
}

class ShippedPluginCheckTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedPluginCheckTest, PassesWithTheCheckersDefaults) {
  // GIVEN a shipped plugin WHEN checked with default options over every shipped scenario (a CVT plugin: the five presets, 4 s) THEN PASS: no fault, no range violation, every sample within the default tolerance
  const std::string& name = GetParam();
  pluginhost::PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load(plugintest::builtin_file(name))));
  CheckOptions options;
  options.scenario_dir = EBIKE_SOURCE_DIR "/core_float/scenarios";
  const CheckReport report = check_plugin(host, name, options);
  EXPECT_TRUE(report.errors.empty());
  ASSERT_FALSE(report.scenarios.empty());
  for (const ScenarioResult& s : report.scenarios) {
    SCOPED_TRACE(s.scenario);
    EXPECT_EQ(s.error, "");
    EXPECT_GT(s.samples, 0u);
    EXPECT_EQ(s.faults, 0u);
    EXPECT_EQ(s.out_of_range, 0u);
    EXPECT_EQ(s.state_mismatches, 0u);
    EXPECT_TRUE(s.passed(report.tolerance))
        << "law " << s.max_law_error_nm << " / " << report.tolerance.law_nm << ", motor "
        << s.max_motor_error_nm << " / " << report.tolerance.motor_nm;
  }
  EXPECT_TRUE(report.passed());
}

INSTANTIATE_TEST_SUITE_P(AllShipped, ShippedPluginCheckTest, ::testing::ValuesIn(shipped_plugins()),
                         [](const ::testing::TestParamInfo<std::string>& param_info) {
                           return param_info.param;
                         });

}  // namespace
}  // namespace ebike::plugincheck
