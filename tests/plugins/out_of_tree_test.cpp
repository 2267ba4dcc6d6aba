// The SDK as a third party uses it: install the sdk component into a temporary prefix, build
// the plain-C example (plugins/example) out of tree with find_package(ebike_plugin_sdk), then
// load the result with the host and step both numerics.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <variant>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

namespace fs = std::filesystem;

int sh(const std::string& command) {
  const int status = std::system((command + " > /dev/null 2>&1").c_str());
  return status == 0 ? 0 : 1;
}

class OutOfTreeTest : public ::testing::Test {
 protected:
  plugintest::TempDir tmp_;
};

TEST_F(OutOfTreeTest, ExampleBuildsAgainstTheInstalledSdkAndRuns) {
  // GIVEN the installed SDK WHEN the C example is configured and built out of tree and loaded THEN it steps ratio x pedal torque in both numerics
  const std::string cmake = EBIKE_CMAKE_COMMAND;
  const fs::path prefix = tmp_.path() / "prefix";
  const fs::path build = tmp_.path() / "build";
  ASSERT_EQ(
      sh(cmake + " --install " EBIKE_BINARY_DIR " --component sdk --prefix " + prefix.string()), 0);
  EXPECT_TRUE(fs::exists(prefix / "include/ebike/plugin/abi.h"));
  ASSERT_EQ(
      sh("env -u CFLAGS -u LDFLAGS " + cmake + " -S " EBIKE_SOURCE_DIR "/plugins/example -B " +
         build.string() + " -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=" + prefix.string()),
      0);
  ASSERT_EQ(sh(cmake + " --build " + build.string()), 0);

  PluginHost host(build);
  auto loaded = host.load("libebike_strategy_gentle_ratio.so");
  ASSERT_TRUE(std::holds_alternative<std::string>(loaded)) << std::get<HostError>(loaded).message;
  const PluginInfo* info = host.find("gentle_ratio");
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->params.size(), 3u);
  auto f = host.create("gentle_ratio", Numeric::kFloat, {{"ratio", 0.75}});
  auto q = host.create("gentle_ratio", Numeric::kFixed, {{"ratio", 0.75}});
  ASSERT_TRUE(std::holds_alternative<std::unique_ptr<StrategyInstance>>(f));
  ASSERT_TRUE(std::holds_alternative<std::unique_ptr<StrategyInstance>>(q));
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = 20.0;
  in.cadence_rad_s = 4.0;
  in.dt_s = 1e-3;
  in.assist_level = 1;
  law::AssistCommand<flt::Numerics> f_out{};
  law::AssistCommand<fixed::Numerics> q_out{};
  auto& fi = std::get<std::unique_ptr<StrategyInstance>>(f);
  auto& qi = std::get<std::unique_ptr<StrategyInstance>>(q);
  ASSERT_EQ(fi->step(in, f_out), StepStatus::kOk);
  ASSERT_EQ(qi->step(fixed::host::to_fixed(in), q_out), StepStatus::kOk);
  EXPECT_DOUBLE_EQ(f_out.motor_torque_nm, 15.0);
  EXPECT_EQ(q_out.motor_torque_nm.raw(), 15 << 23);
  in.cadence_rad_s = 0.5;  // below the 1 rad/s gate
  ASSERT_EQ(fi->step(in, f_out), StepStatus::kOk);
  EXPECT_EQ(f_out.motor_torque_nm, 0.0);
}

}  // namespace
}  // namespace ebike::pluginhost
