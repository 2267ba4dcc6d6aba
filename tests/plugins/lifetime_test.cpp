// Instance lifetime and the control-thread contract: a library stays loaded while an instance
// exists, and a plugin that throws or returns non-zero gives kFault with a zero command.
#include <gtest/gtest.h>

#include <dlfcn.h>

#include <memory>
#include <variant>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

namespace fs = std::filesystem;

std::unique_ptr<StrategyInstance> make(PluginHost& host, std::string_view name, Numeric numeric) {
  return plugintest::take(host.create(name, numeric));
}

// True while the library is mapped in this process (RTLD_NOLOAD never loads it).
bool is_loaded(const fs::path& file) {
  void* h = ::dlopen(fs::canonical(file).c_str(), RTLD_NOW | RTLD_NOLOAD);
  if (h == nullptr) return false;
  ::dlclose(h);
  return true;
}

law::AssistInput<flt::Numerics> pedalling() {
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = 20.0;
  in.cadence_rad_s = 5.0;
  in.wheel_speed_mps = 3.0;
  in.dt_s = 1e-3;
  in.assist_level = 2;
  return in;
}

class PluginLifetimeTest : public ::testing::Test {};

TEST_F(PluginLifetimeTest, InstanceOutlivesTheHost) {
  // GIVEN an instance of ct WHEN the host is destroyed first THEN the instance still steps and gives ct's torque
  std::unique_ptr<StrategyInstance> instance;
  {
    PluginHost host(plugintest::kPluginDir);
    ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libebike_strategy_ct.so")));
    instance = make(host, "ct", Numeric::kFloat);
    ASSERT_TRUE(instance);
  }
  law::AssistCommand<flt::Numerics> out{};
  for (int i = 0; i < 10; ++i) ASSERT_EQ(instance->step(pedalling(), out), StepStatus::kOk);
  EXPECT_DOUBLE_EQ(out.motor_torque_nm, 45.0);  // ct_torque_nm default
  EXPECT_EQ(instance->info().name, "ct");
}

TEST_F(PluginLifetimeTest, LibraryIsUnloadedOnlyWithTheLastReference) {
  // GIVEN a C plugin loaded by a host with one instance WHEN the host goes, then the instance THEN the library stays mapped until the instance goes
  const fs::path file = plugintest::bad_file("good_ratio");
  ASSERT_FALSE(is_loaded(file));
  auto host = std::make_unique<PluginHost>(plugintest::kBadPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host->load(file)));
  auto instance = make(*host, "ratio_half", Numeric::kFixed);
  ASSERT_TRUE(instance);
  host.reset();
  EXPECT_TRUE(is_loaded(file));
  law::AssistCommand<fixed::Numerics> out{};
  EXPECT_EQ(instance->step(fixed::host::to_fixed(pedalling()), out), StepStatus::kOk);
  EXPECT_EQ(out.motor_torque_nm.raw(), 10 << 23);  // 0.5 × 20 N·m
  instance.reset();
  EXPECT_FALSE(is_loaded(file));
}

TEST_F(PluginLifetimeTest, ThrowingPluginGivesFaultAndZero) {
  // GIVEN a plugin whose callbacks throw after writing 42 N·m WHEN stepped and reset THEN kFault and a zero command
  PluginHost host(plugintest::kBadPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libthrowing.so")));
  auto f = make(host, "throwing", Numeric::kFloat);
  auto q = make(host, "throwing", Numeric::kFixed);
  ASSERT_TRUE(f && q);
  law::AssistCommand<flt::Numerics> f_out{7.0};
  law::AssistCommand<fixed::Numerics> q_out{fixed::Numerics::Torque::from_raw(7)};
  EXPECT_EQ(f->step(pedalling(), f_out), StepStatus::kFault);
  EXPECT_EQ(f_out.motor_torque_nm, 0.0);
  EXPECT_EQ(q->step(fixed::host::to_fixed(pedalling()), q_out), StepStatus::kFault);
  EXPECT_EQ(q_out.motor_torque_nm.raw(), 0);
  EXPECT_EQ(f->reset(law::AssistSeed<flt::Numerics>{}), StepStatus::kFault);
  EXPECT_EQ(q->reset(law::AssistSeed<fixed::Numerics>{}), StepStatus::kFault);
}

TEST_F(PluginLifetimeTest, NonZeroReturnGivesFaultAndZero) {
  // GIVEN a plugin returning 7 from step after writing a torque WHEN stepped THEN kFault and a zero command
  PluginHost host(plugintest::kBadPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libfails.so")));
  auto f = make(host, "fails", Numeric::kFloat);
  auto q = make(host, "fails", Numeric::kFixed);
  ASSERT_TRUE(f && q);
  law::AssistCommand<flt::Numerics> f_out{};
  law::AssistCommand<fixed::Numerics> q_out{};
  EXPECT_EQ(f->step(pedalling(), f_out), StepStatus::kFault);
  EXPECT_EQ(f_out.motor_torque_nm, 0.0);
  EXPECT_EQ(q->step(fixed::host::to_fixed(pedalling()), q_out), StepStatus::kFault);
  EXPECT_EQ(q_out.motor_torque_nm.raw(), 0);
}

TEST_F(PluginLifetimeTest, SteppingTheOtherNumericIsAFault) {
  // GIVEN a float instance WHEN stepped with fixed input THEN kFault and zero, without calling the plugin's missing path
  PluginHost host(plugintest::kPluginDir);
  ASSERT_TRUE(std::holds_alternative<std::string>(host.load("libebike_strategy_ct.so")));
  auto f = make(host, "ct", Numeric::kFloat);
  ASSERT_TRUE(f);
  law::AssistCommand<fixed::Numerics> q_out{fixed::Numerics::Torque::from_raw(3)};
  EXPECT_EQ(f->step(fixed::host::to_fixed(pedalling()), q_out), StepStatus::kFault);
  EXPECT_EQ(q_out.motor_torque_nm.raw(), 0);
  EXPECT_EQ(f->numeric(), Numeric::kFloat);
}

}  // namespace
}  // namespace ebike::pluginhost
