// The built-in strategy plugins: every law of the cores loads as a plugin with both numerics,
// lists the parameters it uses, and computes exactly what the core law it wraps computes.
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <set>
#include <string>
#include <variant>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/float/laws/all.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

using plugintest::builtin_file;
using plugintest::kPluginDir;
using plugintest::take;

class BuiltinPluginTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto errors = host_.load_all();
    for (const auto& e : errors) ADD_FAILURE() << e.message;
  }
  PluginHost host_{kPluginDir};
};

TEST_F(BuiltinPluginTest, EveryLawOfTheCoresHasALoadedPlugin) {
  // GIVEN the plugin directory WHEN every *.so is loaded THEN each law of flt::AllLaws and noassist is there, with both numerics
  for (std::string_view law : flt::AllLaws::names) {
    EXPECT_TRUE(std::filesystem::exists(builtin_file(law))) << law;
    const PluginInfo* info = host_.find(law);
    ASSERT_NE(info, nullptr) << law;
    EXPECT_TRUE(info->provides_float && info->provides_fixed) << law;
    EXPECT_EQ(info->abi_major, EBIKE_PLUGIN_ABI_MAJOR);
    EXPECT_FALSE(info->params.empty()) << law;
  }
  ASSERT_NE(host_.find("noassist"), nullptr);
  for (std::string_view law : flt::AllLaws::names)
    EXPECT_EQ(host_.find(law)->drivetrain, pluginhost::Drivetrain::kTorque) << law;
  // Plus noassist and the one CVT-drivetrain strategy, cvt_cadence (cvt_plugin_test.cpp).
  ASSERT_NE(host_.find("cvt_cadence"), nullptr);
  EXPECT_EQ(host_.list().size(), flt::AllLaws::size + 2);
}

TEST_F(BuiltinPluginTest, ParametersHaveUnitsDefaultsFromTheCoreAndSaneRanges) {
  // GIVEN the torque plugin WHEN its parameters are listed THEN they are the fields it reads, defaults equal to flt::default_assist_params()
  const PluginInfo* info = host_.find("torque");
  ASSERT_NE(info, nullptr);
  std::set<std::string> names;
  for (const ParamInfo& p : info->params) {
    names.insert(p.name);
    EXPECT_LE(p.min_value, p.default_value) << p.name;
    EXPECT_LE(p.default_value, p.max_value) << p.name;
    EXPECT_FALSE(p.description.empty()) << p.name;
  }
  const auto d = flt::default_assist_params();
  EXPECT_EQ(names, (std::set<std::string>{
                       "rated_torque_nm", "handover_rate_per_s", "backpedal_cadence_rad_s",
                       "drivetrain_ratio", "torque_factor_level1", "torque_factor_level2",
                       "torque_factor_level3", "torque_factor_level4", "torque_factor_level5"}));
  for (const ParamInfo& p : info->params) {
    if (p.name == "drivetrain_ratio") {
      EXPECT_EQ(p.default_value, d.drivetrain_ratio);
    }
    if (p.name == "torque_factor_level3") {
      EXPECT_EQ(p.default_value, d.torque_factor[3]);
    }
  }
}

TEST_F(BuiltinPluginTest, EveryPluginEqualsTheCoreLawSampleForSample) {
  // GIVEN each built-in plugin and its core laws WHEN both are stepped (with a seeded reset midway) THEN float outputs are bit-equal and fixed raw words equal
  const auto inputs = plugintest::varied_inputs();
  const auto params = flt::default_assist_params();
  std::size_t laws = 0;
  fixed::host::for_each_law_pair([&](auto pair) {
    using Pair = decltype(pair);
    SCOPED_TRACE(std::string(Pair::name));
    ++laws;
    auto float_plugin = take(host_.create(Pair::name, Numeric::kFloat));
    auto fixed_plugin = take(host_.create(Pair::name, Numeric::kFixed));
    ASSERT_TRUE(float_plugin && fixed_plugin);
    typename Pair::float_law float_law{params};
    typename Pair::fixed_law fixed_law{fixed::host::to_fixed(params)};
    std::size_t nonzero = 0;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      if (i == inputs.size() / 2) {
        const law::AssistSeed<flt::Numerics> seed{{12.5}, inputs[i - 1]};
        ASSERT_EQ(float_plugin->reset(seed), StepStatus::kOk);
        ASSERT_EQ(fixed_plugin->reset(fixed::host::to_fixed(seed)), StepStatus::kOk);
        float_law.reset(seed);
        fixed_law.reset(fixed::host::to_fixed(seed));
      }
      law::AssistCommand<flt::Numerics> f{};
      law::AssistCommand<fixed::Numerics> q{};
      ASSERT_EQ(float_plugin->step(inputs[i], f), StepStatus::kOk);
      const auto q_in = fixed::host::to_fixed(inputs[i]);
      ASSERT_EQ(fixed_plugin->step(q_in, q), StepStatus::kOk);
      const double f_ref = float_law.step(inputs[i]).motor_torque_nm;
      const auto q_ref = fixed_law.step(q_in).motor_torque_nm.raw();
      ASSERT_EQ(f.motor_torque_nm, f_ref) << "tick " << i;
      ASSERT_EQ(q.motor_torque_nm.raw(), q_ref) << "tick " << i;
      if (f_ref > 0.0) ++nonzero;
    }
    if (Pair::name != "nmt") {
      EXPECT_GT(nonzero, 0u) << "the ride never made this law assist";
    }
  });
  EXPECT_EQ(laws, flt::AllLaws::size);
}

TEST_F(BuiltinPluginTest, ParameterValuesReachBothNumerics) {
  // GIVEN torque_factor_level3 = 2.5 WHEN the plugin is created with it THEN both instances equal the core laws built with that factor
  auto params = flt::default_assist_params();
  params.torque_factor[3] = 2.5;
  const std::map<std::string, double, std::less<>> values{{"torque_factor_level3", 2.5}};
  auto f_plugin = take(host_.create("torque", Numeric::kFloat, values));
  auto q_plugin = take(host_.create("torque", Numeric::kFixed, values));
  ASSERT_TRUE(f_plugin && q_plugin);
  EXPECT_EQ(f_plugin->param_values().size(), host_.find("torque")->params.size());
  flt::TorqueAssist f_law{params};
  fixed::TorqueAssist q_law{fixed::host::to_fixed(params)};
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = 20.0;
  in.cadence_rad_s = 4.0;
  in.dt_s = 1e-3;
  in.assist_level = 3;
  law::AssistCommand<flt::Numerics> f{};
  law::AssistCommand<fixed::Numerics> q{};
  ASSERT_EQ(f_plugin->step(in, f), StepStatus::kOk);
  ASSERT_EQ(q_plugin->step(fixed::host::to_fixed(in), q), StepStatus::kOk);
  EXPECT_DOUBLE_EQ(f.motor_torque_nm, 2.5 * 20.0 * params.drivetrain_ratio);
  EXPECT_EQ(f.motor_torque_nm, f_law.step(in).motor_torque_nm);
  EXPECT_EQ(q.motor_torque_nm.raw(), q_law.step(fixed::host::to_fixed(in)).motor_torque_nm.raw());
}

TEST_F(BuiltinPluginTest, UnknownOrOutOfRangeParameterIsRefusedByName) {
  // GIVEN bad parameter values WHEN creating THEN the error names the parameter and its range
  auto unknown = host_.create("ct", Numeric::kFloat, {{"no_such_param", 1.0}});
  ASSERT_TRUE(std::holds_alternative<HostError>(unknown));
  EXPECT_NE(std::get<HostError>(unknown).message.find("has no parameter 'no_such_param'"),
            std::string::npos);
  auto too_big = host_.create("ct", Numeric::kFixed, {{"ct_torque_nm", 300.0}});
  ASSERT_TRUE(std::holds_alternative<HostError>(too_big));
  EXPECT_NE(
      std::get<HostError>(too_big).message.find("parameter 'ct_torque_nm' = 300 outside [0, 200]"),
      std::string::npos)
      << std::get<HostError>(too_big).message;
  auto nan = host_.create("ct", Numeric::kFloat, {{"ct_torque_nm", std::nan("")}});
  EXPECT_TRUE(std::holds_alternative<HostError>(nan));
  auto missing = host_.create("no_such_plugin", Numeric::kFloat);
  ASSERT_TRUE(std::holds_alternative<HostError>(missing));
  EXPECT_EQ(std::get<HostError>(missing).message, "no plugin named 'no_such_plugin' is loaded");
}

TEST_F(BuiltinPluginTest, NoassistIsAlwaysZero) {
  // GIVEN the noassist plugin WHEN stepped over a ride in both numerics THEN every output is exactly zero
  auto f_plugin = take(host_.create("noassist", Numeric::kFloat));
  auto q_plugin = take(host_.create("noassist", Numeric::kFixed));
  ASSERT_TRUE(f_plugin && q_plugin);
  for (const auto& in : plugintest::varied_inputs(2000)) {
    law::AssistCommand<flt::Numerics> f{1.0};
    law::AssistCommand<fixed::Numerics> q{fixed::Numerics::Torque::from_raw(5)};
    ASSERT_EQ(f_plugin->step(in, f), StepStatus::kOk);
    ASSERT_EQ(q_plugin->step(fixed::host::to_fixed(in), q), StepStatus::kOk);
    ASSERT_EQ(f.motor_torque_nm, 0.0);
    ASSERT_EQ(q.motor_torque_nm.raw(), 0);
  }
}

TEST_F(BuiltinPluginTest, OnlyTheEntryFunctionIsExported) {
  // GIVEN a built-in plugin file WHEN its dynamic symbol table is listed THEN the only defined symbol is ebike_plugin_entry
  const std::string cmd = "nm -D --defined-only " + builtin_file("dppt").string() + " 2>/dev/null";
  std::FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::vector<std::string> symbols;
  char line[512];
  while (std::fgets(line, sizeof line, pipe) != nullptr) symbols.emplace_back(line);
  ASSERT_EQ(::pclose(pipe), 0) << "nm failed";
  ASSERT_EQ(symbols.size(), 1u) << symbols.front();
  EXPECT_NE(symbols[0].find(" T ebike_plugin_entry"), std::string::npos) << symbols[0];
}

}  // namespace
}  // namespace ebike::pluginhost
