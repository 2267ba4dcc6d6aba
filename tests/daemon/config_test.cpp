// Configuration: TOML parsing, strict keys, errors naming the key and position.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cvt_test_support.hpp"
#include "daemon_test_support.hpp"
#include "ebike/assistd/backends.hpp"
#include "ebike/assistd/config.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/cvt_safe_strategy.hpp"

namespace ebike::assistd {
namespace {

class ConfigTest : public ::testing::Test {
 protected:
  static ConfigError error_of(std::string_view text) {
    const ConfigResult r = parse_config(text, "test.toml");
    EXPECT_TRUE(std::holds_alternative<ConfigError>(r)) << "expected an error for:\n" << text;
    return std::holds_alternative<ConfigError>(r) ? std::get<ConfigError>(r) : ConfigError{};
  }
  static DaemonConfig parsed(std::string_view text) {
    ConfigResult r = parse_config(text, "test.toml");
    if (auto* e = std::get_if<ConfigError>(&r)) ADD_FAILURE() << e->to_string();
    return std::holds_alternative<DaemonConfig>(r) ? std::get<DaemonConfig>(r) : DaemonConfig{};
  }
};

TEST_F(ConfigTest, ValuesReachTheirFields) {
  // GIVEN a file setting one key of each section WHEN parsed THEN each field holds its value
  const DaemonConfig c = parsed(R"(
[daemon]
plugin_dir = "/opt/plugins"
duration_s = 2.5
[strategy]
name = "torque"
numeric = "float"
assist_level = 4
[strategy.params]
rated_torque_nm = 40
[loop]
period_us = 500
overrun_limit = 5
[backend]
kind = "replay"
[backend.replay]
file = "ride.csv"
realtime = false
[telemetry]
csv = "/tmp/t.csv"
[limiter]
max_torque_nm = 40.0
speed_profile = "us_class1_20mph"
)");
  EXPECT_EQ(c.plugin_dir, "/opt/plugins");
  EXPECT_DOUBLE_EQ(c.duration_s, 2.5);
  EXPECT_EQ(c.strategy, "torque");
  EXPECT_EQ(c.loop.numeric, Numeric::kFloat);
  EXPECT_EQ(c.loop.assist_level, 4);
  EXPECT_DOUBLE_EQ(c.strategy_params.at("rated_torque_nm"), 40.0);
  EXPECT_EQ(c.loop.period_us, 500u);
  EXPECT_EQ(c.loop.overrun_limit, 5u);
  EXPECT_EQ(c.backend.kind, "replay");
  EXPECT_EQ(c.backend.replay.file, "ride.csv");
  EXPECT_FALSE(c.backend.replay.realtime);
  EXPECT_EQ(c.telemetry_csv, "/tmp/t.csv");
  EXPECT_DOUBLE_EQ(c.loop.limiter.max_torque_nm, 40.0);
  EXPECT_EQ(c.loop.limiter.speed_profile, law::SpeedProfile::kUsClass1_20mph);
}

TEST_F(ConfigTest, UnknownKeyIsAnErrorNamingTheKeyAndLine) {
  // GIVEN a misspelt key in [loop] WHEN parsed THEN the error names loop.period_ms at line 3
  const ConfigError e = error_of("[loop]\noverrun_limit = 3\nperiod_ms = 1\n");
  EXPECT_EQ(e.key, "loop.period_ms");
  EXPECT_EQ(e.line, 3u);
  EXPECT_NE(e.to_string().find("test.toml:3:"), std::string::npos) << e.to_string();
  EXPECT_NE(e.message.find("unknown key"), std::string::npos);
}

TEST_F(ConfigTest, UnknownSectionIsAnError) {
  // GIVEN a [motor] table WHEN parsed THEN the error names "motor"
  EXPECT_EQ(error_of("[motor]\nx = 1\n").key, "motor");
}

TEST_F(ConfigTest, WrongTypeAndRangeNameTheKey) {
  // GIVEN a string period and a too-short period WHEN parsed THEN each error names loop.period_us and says why
  const ConfigError type = error_of("[loop]\nperiod_us = \"fast\"\n");
  EXPECT_EQ(type.key, "loop.period_us");
  EXPECT_NE(type.message.find("integer"), std::string::npos);
  const ConfigError range = error_of("[loop]\nperiod_us = 10\n");
  EXPECT_EQ(range.key, "loop.period_us");
  EXPECT_NE(range.message.find("[100, 50000]"), std::string::npos) << range.message;
  EXPECT_EQ(error_of("[strategy]\nnumeric = \"double\"\n").key, "strategy.numeric");
  EXPECT_EQ(error_of("[telemetry]\nring_capacity = 1000\n").key, "telemetry.ring_capacity");
  EXPECT_EQ(error_of("[limiter]\nmax_torque_nm = -1\n").key, "limiter.max_torque_nm");
  EXPECT_EQ(error_of("[backend.sim]\nloop = 1\n").key, "backend.sim.loop");
}

TEST_F(ConfigTest, SyntaxErrorGivesThePosition) {
  // GIVEN broken TOML WHEN parsed THEN the error has the line of the problem
  const ConfigError e = error_of("[loop]\nperiod_us = = 3\n");
  EXPECT_EQ(e.line, 2u);
}

TEST_F(ConfigTest, ValidateRejectsAnUnknownBackend) {
  // GIVEN backend.kind = "can" WHEN validated THEN the message names backend.kind and the known backends
  DaemonConfig c = parsed("[backend]\nkind = \"can\"\n");
  const std::string error = validate(c);
  EXPECT_NE(error.find("backend.kind"), std::string::npos);
  EXPECT_NE(error.find("sim"), std::string::npos);
}

TEST_F(ConfigTest, ShippedConfigurationParsesAndSelectsFixed) {
  // GIVEN service/assistd/assistd.toml WHEN loaded and validated THEN it is accepted and production numerics are fixed
  const ConfigResult r =
      load_config_file(std::string(EBIKE_SOURCE_DIR) + "/service/assistd/assistd.toml");
  ASSERT_TRUE(std::holds_alternative<DaemonConfig>(r)) << std::get<ConfigError>(r).to_string();
  const DaemonConfig& c = std::get<DaemonConfig>(r);
  EXPECT_EQ(c.loop.numeric, Numeric::kFixed);
  EXPECT_EQ(c.loop.period_us, 1000u);
  EXPECT_EQ(c.fallback, "noassist");
  EXPECT_EQ(validate(c), "");
  // Its [cvt.limiter] lists the limiter's defaults, written to round-trip exactly.
  const cvt::CvtLimiterParams d{};
  const cvt::CvtLimiterParams& p = c.loop.cvt_limiter;
  EXPECT_EQ(p.assist_cutoff_speed_mps, d.assist_cutoff_speed_mps);
  EXPECT_EQ(p.cutoff_fade_mps, d.cutoff_fade_mps);
  EXPECT_EQ(p.mg2_max_torque_nm, d.mg2_max_torque_nm);
  EXPECT_EQ(p.mg2_max_power_w, d.mg2_max_power_w);
  EXPECT_EQ(p.mg2_max_rate_nm_s, d.mg2_max_rate_nm_s);
  EXPECT_EQ(p.mg1_max_speed_rad_s, d.mg1_max_speed_rad_s);
  EXPECT_EQ(p.mg1_max_accel_rad_s2, d.mg1_max_accel_rad_s2);
  EXPECT_EQ(p.safe_stop_time_s, d.safe_stop_time_s);
  EXPECT_EQ(p.mg1_max_torque_nm, d.mg1_max_torque_nm);
  EXPECT_EQ(p.safe_drive_power_w, d.safe_drive_power_w);
  EXPECT_EQ(p.mg1_safe_stop_torque_nm, d.mg1_safe_stop_torque_nm);
  EXPECT_EQ(p.fault_range_factor, d.fault_range_factor);
  EXPECT_EQ(p.max_bike_speed_mps, d.max_bike_speed_mps);
  EXPECT_EQ(p.max_wheel_speed_rad_s, d.max_wheel_speed_rad_s);
}

TEST_F(ConfigTest, ConditioningKeysReachTheStageParameters) {
  // GIVEN one key of each conditioning group WHEN parsed THEN each lands in
  // LoopConfig::conditioning with its value, untouched keys keep the defaults
  const DaemonConfig c = parsed(R"(
[conditioning]
enabled = true
electrical_set_ms = 5
zero_learn_ms = 300
filter_tau_us = 4000
stuck_torque_nm = 9.5
stuck_turns = 4
pas_edges_per_rev = 48
pas_rate_edges = 8
pas_stop_distance_m = 0.4
wheel_source = "encoder"
wheel_edges_per_rev = 243
wheel_radius_m = 0.33
max_accel_mps2 = 12.0
wheel_lost_ms = 2500
limp_scale = 0.25
max_wheel_per_crank = 3.5
info_clear_ms = 800
crank_interpolate = false
crank_abs_counts_per_rev = 4096
crank_abs_zero_counts = 17
)");
  const law::ConditioningParams<flt::Numerics>& p = c.loop.conditioning;
  EXPECT_TRUE(c.loop.conditioning_enabled);
  EXPECT_EQ(p.electrical_set_ms, 5u);
  EXPECT_EQ(p.zero_learn_ms, 300u);
  EXPECT_EQ(p.filter_tau_us, 4000u);
  EXPECT_EQ(p.stuck_torque_nm, 9.5);
  EXPECT_EQ(p.stuck_turns, 4);
  EXPECT_EQ(p.pas_edges_per_rev, 48);
  EXPECT_EQ(p.pas_rate_edges, 8);
  EXPECT_EQ(p.pas_stop_distance_m, 0.4);
  EXPECT_EQ(p.wheel_source, law::WheelSource::kEncoder);
  EXPECT_EQ(p.wheel_edges_per_rev, 243);
  EXPECT_EQ(p.wheel_radius_m, 0.33);
  EXPECT_EQ(p.max_accel_mps2, 12.0);
  EXPECT_EQ(p.wheel_lost_ms, 2500u);
  EXPECT_EQ(p.limp_scale, 0.25);
  EXPECT_EQ(p.max_wheel_per_crank, 3.5);
  EXPECT_EQ(p.info_clear_ms, 800u);
  EXPECT_FALSE(p.crank_interpolate);
  EXPECT_EQ(p.crank_abs_counts_per_rev, 4096);
  EXPECT_EQ(p.crank_abs_zero_counts, 17);
  EXPECT_EQ(p.no_cadence_ms, law::ConditioningParams<flt::Numerics>{}.no_cadence_ms);
  EXPECT_FALSE(c.torque_sensor_set);
  EXPECT_EQ(validate(c), "");
}

TEST_F(ConfigTest, ConditioningErrorsNameTheKeyAndWhy) {
  // GIVEN out-of-range, mistyped and unknown conditioning keys WHEN parsed THEN each error
  // names the dotted key, its line, and the rule
  ConfigError e = error_of("[conditioning]\nlimp_scale = 1.5\n");
  EXPECT_EQ(e.key, "conditioning.limp_scale");
  EXPECT_EQ(e.line, 2u);
  EXPECT_NE(e.message.find("[0, 1]"), std::string::npos) << e.message;
  e = error_of("[conditioning]\npas_rate_edges = 16\n");  // the edge ring holds 16
  EXPECT_EQ(e.key, "conditioning.pas_rate_edges");
  EXPECT_NE(e.message.find("[1, 15]"), std::string::npos) << e.message;
  e = error_of("[conditioning]\nwheel_source = \"radar\"\n");
  EXPECT_EQ(e.key, "conditioning.wheel_source");
  EXPECT_EQ(e.message, "must be \"hall\" or \"encoder\"");
  e = error_of("[conditioning]\nstuck_turns = 2.5\n");
  EXPECT_EQ(e.key, "conditioning.stuck_turns");
  EXPECT_EQ(e.message, "must be an integer");
  e = error_of("[conditioning]\nopen_below_counts = 400\n");  // windows are set in volts
  EXPECT_EQ(e.key, "conditioning.open_below_counts");
  EXPECT_EQ(e.message, "unknown key");
  e = error_of("[conditioning.torque_sensor]\nshort_above_v = 3.0\n");  // below the 3.3 V top
  EXPECT_EQ(e.key, "conditioning.torque_sensor");
  EXPECT_NE(e.message.find("short_above_v"), std::string::npos) << e.message;
  e = error_of("[conditioning.torque_sensor]\npreset = \"tsdz2\"\n");
  EXPECT_EQ(e.key, "conditioning.torque_sensor.preset");
  e = error_of("[conditioning.torque_sensor]\ncalibration = [[0.7, 0.0]]\n");
  EXPECT_EQ(e.key, "conditioning.torque_sensor.calibration");
  EXPECT_NE(e.message.find("2..8"), std::string::npos) << e.message;
  e = error_of("[conditioning.torque_sensor]\ncalibration = [[0.7, 0.0], [\"x\", 5.0]]\n");
  EXPECT_EQ(e.key, "conditioning.torque_sensor.calibration[1]");
  // Cross-key rule: checked by validate() (after the command line).
  const DaemonConfig c = parsed("[conditioning]\npas_stop_floor_ms = 600\npas_stop_max_ms = 500\n");
  EXPECT_NE(validate(c).find("conditioning.pas_stop_floor_ms"), std::string::npos);
  const DaemonConfig abs =
      parsed("[conditioning]\ncrank_abs_counts_per_rev = 1024\ncrank_abs_zero_counts = 1024\n");
  EXPECT_NE(validate(abs).find("conditioning.crank_abs_zero_counts"), std::string::npos);
}

TEST_F(ConfigTest, TorqueSensorTableDerivesTheCountWindows) {
  // GIVEN [conditioning.torque_sensor] with the Ho lab preset and a 3-point calibration WHEN
  // resolved THEN the counts follow the described ADC (4095/3.3 = 1241 counts/V): zero
  // round(0.68 · 1241) = 844, open round(0.5 · 1241) = 620, the points (V − 0.68) · 1241
  // above the zero, and a backend's own sensor does not override the table
  const DaemonConfig c = parsed(R"(
[conditioning.torque_sensor]
preset = "ho_lab"
calibration = [[0.68, 0.0], [1.9, 37.5], [3.2, 78.0]]
)");
  ASSERT_TRUE(c.torque_sensor_set);
  EXPECT_EQ(c.torque_sensor.front_end_gain, 1.0);
  law::ConditioningParams<flt::Numerics> p;
  ASSERT_EQ(resolve_conditioning(c, flt::product_torque_sensor(), p), "");
  EXPECT_EQ(p.nominal_zero_counts, 844);
  EXPECT_EQ(p.open_below_counts, 620);
  EXPECT_EQ(p.calibration_points, 3);
  EXPECT_EQ(p.calibration[1].counts_above_zero, 1514);  // 1.22 V · 1240.9 = 1513.9
  EXPECT_EQ(p.calibration[2].counts_above_zero, 3127);  // 2.52 V · 1240.9 = 3127.1
  EXPECT_EQ(p.calibration[2].torque_nm, 78.0);
  law::ConditioningParams<flt::Numerics> from_backend;
  ASSERT_EQ(resolve_conditioning(c, flt::ho_lab_torque_sensor(), from_backend), "");
  EXPECT_EQ(from_backend.nominal_zero_counts, 844);
}

TEST_F(ConfigTest, WithoutATorqueSensorTableTheBackendsSensorIsUsed) {
  // GIVEN no [conditioning.torque_sensor] WHEN resolved with the simulator's sensor (Ho lab)
  // THEN the stage reads the simulator's counts (zero 869 = round(0.7 · 1241)); with no
  // backend sensor it is the product default (the stage's defaults, zero 573 = 0.7 · 819)
  const DaemonConfig c = parsed("[conditioning]\nenabled = true\n");
  law::ConditioningParams<flt::Numerics> p;
  ASSERT_EQ(resolve_conditioning(c, flt::ho_lab_torque_sensor(), p), "");
  EXPECT_EQ(p.nominal_zero_counts, 869);
  ASSERT_EQ(resolve_conditioning(c, std::nullopt, p), "");
  EXPECT_EQ(p.nominal_zero_counts, 573);
  EXPECT_EQ(p.short_above_counts, law::ConditioningParams<flt::Numerics>{}.short_above_counts);
}

TEST_F(ConfigTest, CvtSimBackendAndEstimatorKeysReachTheirFields) {
  // GIVEN [backend.cvt_sim] and [cvt.estimator] set WHEN parsed and validated THEN each field holds its value and the configuration is accepted
  const DaemonConfig c = parsed(R"(
[strategy]
name = "cvt_cadence"
numeric = "float"
[backend]
kind = "cvt_sim"
[backend.cvt_sim]
scenario = "uphill_constant"
loop = false
duration_s = 3.5
mg2_fitted = false
[cvt.estimator]
scheme = "tustin"
)");
  EXPECT_EQ(c.backend.kind, "cvt_sim");
  EXPECT_EQ(c.backend.cvt_sim.scenario, "uphill_constant");
  EXPECT_FALSE(c.backend.cvt_sim.loop);
  EXPECT_DOUBLE_EQ(c.backend.cvt_sim.duration_s, 3.5);
  EXPECT_FALSE(c.backend.cvt_sim.mg2_fitted);
  EXPECT_EQ(c.loop.cvt_scheme, cvt::Discretisation::kTustin);
  EXPECT_EQ(validate(c), "");
  // Every preset name is accepted (cvt::scenarios).
  for (const std::string& name : cvt_scenario_names()) {
    const DaemonConfig p = parsed("[backend.cvt_sim]\nscenario = \"" + name + "\"\n");
    EXPECT_EQ(p.backend.cvt_sim.scenario, name);
  }
}

TEST_F(ConfigTest, CvtErrorsNameTheKeyPositionAndWhy) {
  // GIVEN an unknown scenario, a mistyped mg2_fitted, an unknown key, an unknown scheme, and a fixed loop with the ZOH scheme WHEN parsed or validated THEN each error names its key (with file:line:column where parsed) and the reason
  const ConfigError scenario =
      error_of("[backend]\nkind = \"cvt_sim\"\n[backend.cvt_sim]\nscenario = \"everest\"\n");
  EXPECT_EQ(scenario.key, "backend.cvt_sim.scenario");
  EXPECT_EQ(scenario.line, 4u);
  EXPECT_EQ(scenario.column, 12u);
  EXPECT_NE(scenario.message.find("start_from_standstill"), std::string::npos) << scenario.message;
  const ConfigError type = error_of("[backend.cvt_sim]\nmg2_fitted = 1\n");
  EXPECT_EQ(type.key, "backend.cvt_sim.mg2_fitted");
  EXPECT_NE(type.message.find("boolean"), std::string::npos);
  EXPECT_EQ(error_of("[backend.cvt_sim]\nlaps = 3\n").key, "backend.cvt_sim.laps");
  EXPECT_EQ(error_of("[backend.cvt_sim]\nduration_s = -1\n").key, "backend.cvt_sim.duration_s");
  const ConfigError scheme = error_of("[cvt.estimator]\nscheme = \"rk4\"\n");
  EXPECT_EQ(scheme.key, "cvt.estimator.scheme");
  EXPECT_NE(scheme.to_string().find("test.toml:2:10"), std::string::npos) << scheme.to_string();
  EXPECT_EQ(error_of("[cvt]\nlimiter = 1\n").key, "cvt.limiter");
  const DaemonConfig fixed_zoh = parsed(
      "[strategy]\nnumeric = \"fixed\"\n[backend]\nkind = \"cvt_sim\"\n[cvt.estimator]\nscheme = "
      "\"zoh\"\n");
  if (fixed::cvt::kZohIsExact) {
    EXPECT_EQ(validate(fixed_zoh), "") << "an EBIKE_FIXED_CVT_ZOH build has the exact ZOH";
  } else {
    EXPECT_NE(validate(fixed_zoh).find("cvt.estimator.scheme"), std::string::npos);
  }
  // The fixed filter has the other three schemes.
  for (const char* ok : {"explicit_euler", "implicit_euler", "tustin"}) {
    const DaemonConfig fixed_ok = parsed(
        std::string("[strategy]\nnumeric = \"fixed\"\n[cvt.estimator]\nscheme = \"") + ok + "\"\n");
    EXPECT_EQ(validate(fixed_ok), "") << ok;
  }
}

TEST_F(ConfigTest, CvtLimiterKeysReachTheirFields) {
  // GIVEN every [cvt.limiter] key set away from its default (an integer among them) under the 20 mph profile WHEN parsed and validated THEN each cvt::CvtLimiterParams field holds its value and the set is accepted; a file setting one key leaves the others at their defaults
  const DaemonConfig c = parsed(R"(
[limiter]
speed_profile = "us_class1_20mph"
[cvt.limiter]
assist_cutoff_speed_mps = 8.5
cutoff_fade_mps = 1.0
mg2_max_torque_nm = 30.0
mg2_max_power_w = 500
mg2_max_rate_nm_s = 1500.0
mg1_max_speed_rad_s = 350.0
mg1_max_accel_rad_s2 = 3000.0
safe_stop_time_s = 0.25
mg1_max_torque_nm = 10.0
safe_drive_power_w = 40.0
mg1_safe_stop_torque_nm = 4.5
fault_range_factor = 3.0
max_bike_speed_mps = 25.0
max_wheel_speed_rad_s = 80.0
)");
  const cvt::CvtLimiterParams& p = c.loop.cvt_limiter;
  EXPECT_EQ(p.assist_cutoff_speed_mps, 8.5);
  EXPECT_EQ(p.cutoff_fade_mps, 1.0);
  EXPECT_EQ(p.mg2_max_torque_nm, 30.0);
  EXPECT_EQ(p.mg2_max_power_w, 500.0);
  EXPECT_EQ(p.mg2_max_rate_nm_s, 1500.0);
  EXPECT_EQ(p.mg1_max_speed_rad_s, 350.0);
  EXPECT_EQ(p.mg1_max_accel_rad_s2, 3000.0);
  EXPECT_EQ(p.safe_stop_time_s, 0.25);
  EXPECT_EQ(p.mg1_max_torque_nm, 10.0);
  EXPECT_EQ(p.safe_drive_power_w, 40.0);
  EXPECT_EQ(p.mg1_safe_stop_torque_nm, 4.5);
  EXPECT_EQ(p.fault_range_factor, 3.0);
  EXPECT_EQ(p.max_bike_speed_mps, 25.0);
  EXPECT_EQ(p.max_wheel_speed_rad_s, 80.0);
  EXPECT_EQ(validate(c), "");

  const DaemonConfig one = parsed("[cvt.limiter]\nmg2_max_power_w = 100.0\n");
  const cvt::CvtLimiterParams defaults{};
  EXPECT_EQ(one.loop.cvt_limiter.mg2_max_power_w, 100.0);
  EXPECT_EQ(one.loop.cvt_limiter.assist_cutoff_speed_mps, defaults.assist_cutoff_speed_mps);
  EXPECT_EQ(one.loop.cvt_limiter.mg2_max_rate_nm_s, defaults.mg2_max_rate_nm_s);
  EXPECT_EQ(one.loop.cvt_limiter.safe_stop_time_s, defaults.safe_stop_time_s);
  EXPECT_EQ(validate(one), "");
  // The limiter's defaults pass the file's own rules (the shipped file lists them).
  EXPECT_EQ(validate(DaemonConfig{}), "");
}

TEST_F(ConfigTest, CvtLimiterRangeErrorsNameTheKeyPositionAndRange) {
  // GIVEN each [cvt.limiter] key just below and just above its documented range (docs/daemon.md "[cvt.limiter] keys") WHEN parsed THEN the error names cvt.limiter.<key> at line 2, column 5 + the key's length (the value), with "must be in [lo, hi], found v"
  struct Case {
    const char* key;
    const char* below;
    const char* above;
    const char* range;
  };
  const std::vector<Case> cases = {
      {"assist_cutoff_speed_mps", "0.4", "12.6", "[0.5, 12.5171]"},
      {"cutoff_fade_mps", "0.04", "12.6", "[0.05, 12.5171]"},
      {"mg2_max_torque_nm", "0.05", "101", "[0.1, 100]"},
      {"mg2_max_power_w", "0.5", "751", "[1, 750]"},
      {"mg2_max_rate_nm_s", "0", "100001", "[1, 100000]"},
      {"mg1_max_speed_rad_s", "0.5", "419", "[1, 418.879]"},
      {"mg1_max_accel_rad_s2", "-1", "2e+06", "[1, 1e+06]"},
      {"safe_stop_time_s", "0.005", "0.6", "[0.01, 0.5]"},
      {"mg1_max_torque_nm", "0.05", "12.5", "[0.1, 12]"},
      {"safe_drive_power_w", "0.5", "251", "[1, 250]"},
      {"mg1_safe_stop_torque_nm", "-0.1", "12.5", "[0, 12]"},
      {"fault_range_factor", "0.9", "11", "[1, 10]"},
      {"max_bike_speed_mps", "0.5", "101", "[1, 100]"},
      {"max_wheel_speed_rad_s", "0.5", "201", "[1, 200]"},
  };
  ASSERT_EQ(cases.size(), 14u) << "one case per key";
  for (const Case& k : cases) {
    for (const char* value : {k.below, k.above}) {
      const ConfigError e = error_of(std::string("[cvt.limiter]\n") + k.key + " = " + value + "\n");
      EXPECT_EQ(e.key, std::string("cvt.limiter.") + k.key);
      EXPECT_EQ(e.line, 2u) << k.key;
      EXPECT_EQ(e.column, static_cast<unsigned>(std::string(k.key).size() + 4)) << k.key;
      EXPECT_EQ(e.message, std::string("must be in ") + k.range + ", found " + value) << k.key;
    }
  }
  // Wrong type, unknown key, not a table.
  ConfigError e = error_of("[cvt.limiter]\nmg2_max_power_w = \"250 W\"\n");
  EXPECT_EQ(e.key, "cvt.limiter.mg2_max_power_w");
  EXPECT_EQ(e.message, "must be a number");
  e = error_of("[cvt.limiter]\nmg2_max_power_kw = 0.25\n");
  EXPECT_EQ(e.key, "cvt.limiter.mg2_max_power_kw");
  EXPECT_EQ(e.message, "unknown key");
  EXPECT_EQ(e.to_string(), "test.toml:2:1: cvt.limiter.mg2_max_power_kw: unknown key");
  e = error_of("[cvt]\nlimiter = 1\n");
  EXPECT_EQ(e.key, "cvt.limiter");
  EXPECT_EQ(e.message, "must be a table");
}

TEST_F(ConfigTest, CvtLimiterCrossKeyRulesAreCheckedByValidate) {
  // GIVEN [cvt.limiter] sets that pass each key's range but break a rule between keys WHEN validated THEN each is refused with its own message: the cut-off above the [limiter] speed profile's (and accepted once the profile allows it), the fade band not below the cut-off, the estimate bound not above it, a safe stop shorter than a tick, fault ranges beyond the fixed core's Q8_23 / Q12_19 words, and a set only the limiter itself can refuse
  DaemonConfig c = parsed("[cvt.limiter]\nassist_cutoff_speed_mps = 8.5\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.assist_cutoff_speed_mps: 8.5 m/s is above the limiter.speed_profile "
            "cut-off (6.94444 m/s)");
  c = parsed(
      "[limiter]\nspeed_profile = \"us_class1_20mph\"\n[cvt.limiter]\n"
      "assist_cutoff_speed_mps = 9.0\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.assist_cutoff_speed_mps: 9 m/s is above the limiter.speed_profile "
            "cut-off (8.9408 m/s)");
  c = parsed(
      "[limiter]\nspeed_profile = \"us_class3_28mph\"\n[cvt.limiter]\n"
      "assist_cutoff_speed_mps = 9.0\n");
  EXPECT_EQ(validate(c), "");
  c = parsed("[cvt.limiter]\nassist_cutoff_speed_mps = 2.0\ncutoff_fade_mps = 2.0\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.cutoff_fade_mps: must be below cvt.limiter.assist_cutoff_speed_mps");
  c = parsed("[cvt.limiter]\nmg1_max_torque_nm = 4.0\nmg1_safe_stop_torque_nm = 4.5\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.mg1_safe_stop_torque_nm: must not exceed cvt.limiter.mg1_max_torque_nm "
            "(the cap the stop torque is clipped to)");
  c = parsed("[cvt.limiter]\nmg2_max_power_w = 20.0\nsafe_drive_power_w = 25.0\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.safe_drive_power_w: must not exceed cvt.limiter.mg2_max_power_w (safe "
            "mode may not drive harder than assist)");
  c = parsed("[cvt.limiter]\nmg2_max_power_w = 25.0\nsafe_drive_power_w = 25.0\n");
  EXPECT_EQ(validate(c), "");
  c = parsed("[cvt.limiter]\nmax_bike_speed_mps = 6.9\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.max_bike_speed_mps: must be above cvt.limiter.assist_cutoff_speed_mps (a "
            "legal speed would read as an implausible estimate)");
  // (A window shorter than a 50 ms tick that the full 12 N·m still fills: 41 ms derived stop,
  // so the stop-torque rule of the parser lets it through to this one.)
  c = parsed(
      "[loop]\nperiod_us = 50000\n[cvt.limiter]\nsafe_stop_time_s = 0.045\n"
      "mg1_safe_stop_torque_nm = 12.0\n");
  EXPECT_EQ(validate(c),
            "cvt.limiter.safe_stop_time_s: shorter than one loop period (loop.period_us)");
  c = parsed("[cvt.limiter]\nfault_range_factor = 3.0\nmg2_max_torque_nm = 90.0\n");  // 270 N·m
  EXPECT_EQ(validate(c),
            "cvt.limiter.fault_range_factor: fault_range_factor x mg2_max_torque_nm must be below "
            "256 N·m (the fixed core's Q8_23 range)");
  c = parsed("[cvt.limiter]\nfault_range_factor = 3.0\nmg2_max_torque_nm = 85.0\n");  // 255 N·m
  EXPECT_EQ(validate(c), "");
  c = parsed(
      "[cvt.limiter]\nfault_range_factor = 10.0\nmg2_max_torque_nm = 20.0\n"
      "mg1_max_speed_rad_s = 410.0\n");  // 4100 rad/s
  EXPECT_EQ(validate(c),
            "cvt.limiter.fault_range_factor: fault_range_factor x mg1_max_speed_rad_s must be "
            "below 4096 rad/s (the fixed core's Q12_19 range)");
  // The file cannot express a set the limiter refuses after the rules above (every key is
  // positive and finite by its range); a program setting the fields can, and validate() asks
  // the limiter itself.
  c = DaemonConfig{};
  c.loop.cvt_limiter.mg2_max_rate_nm_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(validate(c),
            "cvt.limiter: the parameter set is rejected by the CVT limiter (docs/cvt-control.md "
            "\"CVT safety limiter\")");
}

TEST_F(ConfigTest, ALoweredCvtPowerBoundLimitsMg2OnTheCvtSimLoop) {
  // GIVEN mg2_max_power_w = 100 read from [cvt.limiter] and a strategy asking 40 N·m of MG2 on the 5 % climb at 12 km/h (40 x 9.5 rad/s = 380 W) WHEN the CVT loop runs 1 s in each numeric THEN on every tick |T_MG2 w_wheel| <= 100 W plus the rounding derived below, with w_wheel the estimate the limiter saw, and the bound is what held MG2 (power-limited ticks, power within 1 W of 100)
  const DaemonConfig c = parsed("[cvt.limiter]\nmg2_max_power_w = 100\n");
  ASSERT_EQ(validate(c), "");
  constexpr std::uint32_t kPeriodUs = 1000;
  for (const Numeric numeric : {Numeric::kFloat, Numeric::kFixed}) {
    cvt::Scenario s = cvt::scenarios::uphill_constant();
    s.dt_s = static_cast<double>(kPeriodUs) * 1e-6;
    CvtSimBackend backend(s, false);
    const double r_w = backend.cvt_drivetrain().wheel_radius_m;
    LoopConfig config = test::test_loop_config(kPeriodUs, numeric);
    config.cvt_limiter = c.loop.cvt_limiter;
    ControlLoop loop(config, backend,
                     std::make_unique<test::ScriptedCvtStrategy>("mg2_40", 0.0, 40.0, numeric),
                     std::make_unique<CvtSafeStrategy>(numeric));
    loop.start();
    std::vector<TelemetryRecord> records;
    ASSERT_TRUE(test::wait_for(
        [&] {
          test::drain(loop.telemetry(), records);
          return loop.cycles() >= 1000;
        },
        std::chrono::seconds(30)));
    loop.stop();
    test::drain(loop.telemetry(), records);
    // The limiter clips |T| to P / |w| with w its Estimate's wheel speed; the record carries the
    // bike speed v = w r_w, so w is recovered as v / r_w. Slack:
    // - float: P / |w| and the clamp round once (u = 2^-53 relative), v = w r_w and v / r_w
    //   twice more: |T w| <= P (1 + 4u), 4 x 100 x 2^-53 = 4.4e-14 W.
    // - fixed: the Q8_23 quotient P / |w| and the product |T w| round to 2^-24 each (docs/cvt-
    //   control.md, "Fixed point"): <= 2 x 2^-24 x (w <= 100 rad/s) = 1.2e-5 W; the bike speed is
    //   a separate Q8_23 word, mul(w_x, r_q), so v / r_w differs from the limiter's w by
    //   2^-24 / r_w (its rounding) + 2^-24 (w's own) + w 2^-32 / r_w (r_q's): <= 2.4e-7 rad/s,
    //   x |T| <= 40 N·m = 9.6e-6 W.
    const double slack_w =
        numeric == Numeric::kFloat
            ? 4.0 * 100.0 * 0x1p-53
            : 2.0 * 0x1p-24 * 100.0 + 40.0 * (0x1p-24 / r_w + 0x1p-24 + 100.0 * 0x1p-32 / r_w);
    double worst_w = 0.0;
    std::size_t limited = 0;
    for (const TelemetryRecord& r : records) {
      ASSERT_TRUE(r.cvt);
      const double power_w = std::fabs(r.cvt_mg2_torque_nm * r.est_bike_speed_mps / r_w);
      EXPECT_LE(power_w, 100.0 + slack_w) << to_string(numeric) << " cycle " << r.cycle;
      worst_w = std::max(worst_w, power_w);
      if ((r.cvt_limiter_faults & cvt::kCvtLimPowerLimited) != 0u) ++limited;
    }
    // Not vacuous: the strategy's 380 W was cut to the bound on most ticks, and the bound was
    // reached (to 1 W: the MG2 slew of 2 N·m per tick approaches it within one step).
    EXPECT_GT(limited, 500u) << to_string(numeric);
    EXPECT_GT(worst_w, 99.0) << to_string(numeric);
    EXPECT_EQ(loop.status().strategy_faults, 0u);
  }
}

// The least MG1 stop torque for the seed 002 bike, written out from its physical constants (the
// Lagrange model of docs/cvt-model.md sec. 2, derivation in docs/cvt-control.md "The stop
// torque's lower bound"): MG1 at T brakes a crank at 130 rpm, no rider torque, carrier free, in
// t = w K_ms K_rc det M / (rho J_c T), so the window T_safe needs T >= t(1 N·m) / T_safe.
double least_stop_torque_nm(double safe_stop_time_s) {
  const cvt::DrivetrainParams d{};
  const double c = d.j_crank_kgm2 / (d.k_ring_crank * d.k_ring_crank);
  const double j_c = d.j_wheels_kgm2 + d.mass_kg * d.wheel_radius_m * d.wheel_radius_m;
  const double m11 = d.j_mg1_kgm2 / (d.k_mg1_sun * d.k_mg1_sun) + c * d.rho * d.rho;
  const double m12 = -c * d.rho * (1.0 + d.rho);
  const double m22 = j_c + c * (1.0 + d.rho) * (1.0 + d.rho);
  const double cadence_rad_s = 130.0 * 2.0 * 3.14159265358979323846 / 60.0;
  const double t_at_1nm =
      cadence_rad_s * d.k_mg1_sun * d.k_ring_crank * (m11 * m22 - m12 * m12) / (d.rho * j_c);
  return t_at_1nm / safe_stop_time_s;
}

std::string number_text(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

// The least torque as the message must print it: rounded UP to 1e-3 N·m, so that the printed
// value passes (a rounding down would print a value that is itself refused).
std::string printed_least(double least_nm) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3f", std::ceil(least_nm * 1e3) / 1e3);
  return text;
}

TEST_F(ConfigTest, CvtStopTorqueThatCannotStopTheCrankInTimeIsRefusedAtItsKey) {
  // GIVEN [cvt.limiter] mg1_safe_stop_torque_nm 0.1 % below the least torque derived for the default 200 ms window (2.4565 N·m) WHEN parsed THEN refused at the value's file:line:column, naming the window, the least torque rounded up (2.457) and the condition as a necessary one; the printed 2.457 itself THEN accepted, 2.456 refused; 0.1 % above THEN accepted and validated; a window of 100 ms with the default 3 N·m THEN refused at safe_stop_time_s; a 250 ms window THEN the smaller torque passes; the shipped defaults pass
  const double least = least_stop_torque_nm(0.2);
  ASSERT_GT(least, 2.0);
  ASSERT_LT(least, 3.0) << "the shipped 3 N·m must pass";
  const std::string below = number_text(least * 0.999);
  ConfigError e = error_of("[cvt.limiter]\nmg1_safe_stop_torque_nm = " + below + "\n");
  EXPECT_EQ(e.key, "cvt.limiter.mg1_safe_stop_torque_nm");
  EXPECT_EQ(e.line, 2u);
  EXPECT_EQ(e.column, 27u);  // the value, after "mg1_safe_stop_torque_nm = "
  EXPECT_EQ(e.to_string().rfind("test.toml:2:27: cvt.limiter.mg1_safe_stop_torque_nm: ", 0), 0u)
      << e.to_string();
  const std::string least_text = printed_least(least);
  EXPECT_NE(e.message.find("cannot stop a crank at 130 rpm within the stop window of 200 ms (200 "
                           "ticks of loop.period_us) below " +
                           least_text + " N·m"),
            std::string::npos)
      << e.message;
  EXPECT_NE(e.message.find("(a necessary condition; the stop also depends on the safe target's "
                           "ramp, see docs/cvt-control.md)"),
            std::string::npos)
      << e.message;
  DaemonConfig c = parsed("[cvt.limiter]\nmg1_safe_stop_torque_nm = " + least_text + "\n");
  EXPECT_EQ(validate(c), "") << "the printed least torque is accepted";
  char one_less[32];
  std::snprintf(one_less, sizeof one_less, "%.3f", std::stod(least_text) - 1e-3);
  EXPECT_EQ(
      error_of("[cvt.limiter]\nmg1_safe_stop_torque_nm = " + std::string(one_less) + "\n").key,
      "cvt.limiter.mg1_safe_stop_torque_nm")
      << one_less;

  c = parsed("[cvt.limiter]\nmg1_safe_stop_torque_nm = " + number_text(least * 1.001) + "\n");
  EXPECT_EQ(validate(c), "");

  e = error_of("[cvt.limiter]\nsafe_stop_time_s = 0.1\n");
  EXPECT_EQ(e.key, "cvt.limiter.safe_stop_time_s");
  EXPECT_EQ(e.line, 2u);
  EXPECT_GT(least_stop_torque_nm(0.1), cvt::CvtLimiterParams{}.mg1_safe_stop_torque_nm);

  c = parsed("[cvt.limiter]\nsafe_stop_time_s = 0.25\nmg1_safe_stop_torque_nm = " + below + "\n");
  EXPECT_EQ(validate(c), "");

  EXPECT_EQ(validate(DaemonConfig{}), "");
  EXPECT_EQ(std::holds_alternative<DaemonConfig>(
                load_config_file(std::string(EBIKE_SOURCE_DIR) + "/service/assistd/assistd.toml")),
            true);
}

TEST_F(ConfigTest, CvtStopTorqueBoundUsesTheClippedTorqueAndTheWindowOfWholeTicks) {
  // GIVEN mg1_max_torque_nm = 2 N·m with the default 3 N·m stop torque (the window applies min(3, 2) = 2 N·m, which needs t(2) > 200 ms) WHEN parsed THEN refused at mg1_max_torque_nm naming the clipped torque; GIVEN loop.period_us = 50000 and safe_stop_time_s = 0.07 (llround(1.4) = 1 tick: a 50 ms window) with 8 N·m (t(8) = 61 ms: inside 70 ms, outside 50 ms) THEN refused at mg1_safe_stop_torque_nm naming the 50 ms window, also with [loop] written after [cvt]; the least torque for 50 ms as printed THEN accepted
  ASSERT_GT(least_stop_torque_nm(0.2), 2.0);
  ConfigError e = error_of("[cvt.limiter]\nmg1_max_torque_nm = 2.0\n");
  EXPECT_EQ(e.key, "cvt.limiter.mg1_max_torque_nm");
  EXPECT_EQ(e.line, 2u);
  EXPECT_NE(e.message.find("min(mg1_safe_stop_torque_nm, mg1_max_torque_nm) = 2 N·m takes"),
            std::string::npos)
      << e.message;

  const double t8_s = least_stop_torque_nm(1.0) / 8.0;  // t(T) = t(1 N·m) / T
  ASSERT_LT(t8_s, 0.07);
  ASSERT_GT(t8_s, 0.05);
  for (const std::string& text :
       {std::string("[loop]\nperiod_us = 50000\n[cvt.limiter]\nsafe_stop_time_s = 0.07\n"
                    "mg1_safe_stop_torque_nm = 8.0\n"),
        std::string("[cvt.limiter]\nsafe_stop_time_s = 0.07\nmg1_safe_stop_torque_nm = 8.0\n"
                    "[loop]\nperiod_us = 50000\n")}) {
    e = error_of(text);
    EXPECT_EQ(e.key, "cvt.limiter.mg1_safe_stop_torque_nm") << text;
    EXPECT_NE(e.message.find("within the stop window of 50 ms (1 ticks of loop.period_us) below " +
                             printed_least(least_stop_torque_nm(0.05)) + " N·m"),
              std::string::npos)
        << e.message;
  }
  const DaemonConfig c = parsed(
      "[loop]\nperiod_us = 50000\n[cvt.limiter]\nsafe_stop_time_s = 0.07\n"
      "mg1_safe_stop_torque_nm = " +
      printed_least(least_stop_torque_nm(0.05)) + "\n");
  EXPECT_EQ(validate(c), "");
}

}  // namespace
}  // namespace ebike::assistd
