// Configuration: TOML parsing, strict keys, errors naming the key and position.
#include <gtest/gtest.h>

#include <string>

#include "ebike/assistd/config.hpp"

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
}

}  // namespace
}  // namespace ebike::assistd
