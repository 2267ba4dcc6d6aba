// The plugin host's ABI 1.1 side (plugin_host.hpp, abi_convert.hpp, cvt_io.hpp): the
// drivetrain rules of validation, a 1.0-sized descriptor as a torque plugin, step_cvt /
// reset_cvt and their fault rules, the wrong-drivetrain calls, and the CVT conversions.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <variant>

#include "ebike/pluginhost/abi_convert.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "plugin_test_support.hpp"

namespace ebike::pluginhost {
namespace {

using plugintest::bad_file;
using plugintest::kBadPluginDir;

constexpr double kTwoPi = 6.283185307179586476925;

using plugintest::take;

class CvtPluginHostTest : public ::testing::Test {
 protected:
  std::string refusal(std::string_view kind) { return plugintest::refusal(host_, kind); }
  static void expect_contains(const std::string& message, const std::string& part) {
    plugintest::expect_contains(message, part);
  }
  // A CVT input with distinct values in every field.
  static CvtInputFloat float_input() {
    CvtInputFloat in{};
    in.estimate.cyclist_torque_nm = 12.5;
    in.estimate.cyclist_offset_nm = 3.0;
    in.estimate.cyclist_max_nm = 9.0;
    in.estimate.cyclist_phase_rad = -0.75;
    in.estimate.crank_angle_rad = 1.25;
    in.estimate.crank_speed_rad_s = 7.0;
    in.estimate.wheel_speed_rad_s = 16.0;
    in.estimate.bike_speed_mps = 5.5;
    in.estimate.mg1_speed_rad_s = 150.0;
    in.estimate.gradient_rad = 0.03;
    in.estimate.mode = cvt::EstimatorMode::kSine;
    in.estimate.valid = true;
    in.estimate.fault_bits = 0x24;
    in.dt_s = 1e-3;
    in.assist_level = 4;
    in.brake = true;
    return in;
  }
  PluginHost host_{kBadPluginDir};
};

TEST_F(CvtPluginHostTest, DescriptorOfAbi10SizeLoadsAsTorquePlugin) {
  // GIVEN a descriptor with struct_size = the 1.0 size and garbage in the 1.1 fields WHEN loaded THEN it is a torque plugin that steps, and its CVT calls fault
  ASSERT_EQ(refusal("v10_size"), "");
  const PluginInfo* info = host_.find("ratio_v10");
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->drivetrain, Drivetrain::kTorque);
  auto f = take(host_.create("ratio_v10", Numeric::kFloat));
  ASSERT_NE(f, nullptr);
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = 20.0;
  law::AssistCommand<flt::Numerics> out{};
  EXPECT_EQ(f->step(in, out), StepStatus::kOk);
  EXPECT_EQ(out.motor_torque_nm, 10.0);  // gain 0.5 x 20 N·m
  cvt::Command c{5.0, 5.0};
  EXPECT_EQ(f->step_cvt(float_input(), c), StepStatus::kFault);
  EXPECT_EQ(c.mg1_speed_target_rad_s, 0.0);
  EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
  auto q = take(host_.create("ratio_v10", Numeric::kFixed));
  ASSERT_NE(q, nullptr);
  fixed::cvt::Command cq{fixed::cvt::MotorSpeed::from_raw(7), fixed::cvt::Torque::from_raw(7)};
  EXPECT_EQ(q->step_cvt(CvtInputFixed{}, cq), StepStatus::kFault);
  EXPECT_EQ(cq.mg1_speed_target_rad_s.raw(), 0);
  EXPECT_EQ(cq.mg2_torque_target_nm.raw(), 0);
  EXPECT_EQ(q->reset_cvt(CvtSeedFixed{}), StepStatus::kFault);
}

TEST_F(CvtPluginHostTest, SizeBetweenTheVersionsIsRefused) {
  // GIVEN struct_size = the 1.0 size + 4 (half a 1.1 field) WHEN loaded THEN refused naming both sizes
  expect_contains(refusal("between_sizes"),
                  "struct_size " + std::to_string(EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0 + 4) +
                      " bytes, between ABI 1.0 (" +
                      std::to_string(EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0) + ") and 1.1 (" +
                      std::to_string(sizeof(ebike_plugin_descriptor)) + ")");
}

TEST_F(CvtPluginHostTest, UnknownDrivetrainIsRefused) {
  // GIVEN a 1.1 descriptor with drivetrain 7 WHEN loaded THEN refused naming the value and the known ones
  expect_contains(refusal("unknown_drivetrain"),
                  "drivetrain 7, expected EBIKE_DRIVETRAIN_TORQUE (0) or EBIKE_DRIVETRAIN_CVT (1)");
}

TEST_F(CvtPluginHostTest, CvtPluginMissingStepCvtQIsRefused) {
  // GIVEN a CVT plugin declaring fixed numerics with step_cvt_q NULL WHEN loaded THEN refused naming the callback
  expect_contains(refusal("cvt_no_step_q"),
                  "CVT drivetrain declares fixed numerics but step_cvt_q is NULL, expected a "
                  "function");
}

TEST_F(CvtPluginHostTest, CvtPluginWithTorqueCallbackIsRefused) {
  // GIVEN a CVT plugin that also sets step_f64 WHEN loaded THEN refused: expected NULL
  expect_contains(refusal("cvt_with_torque"), "CVT drivetrain but step_f64 is set, expected NULL");
}

TEST_F(CvtPluginHostTest, TorquePluginWithCvtCallbackIsRefused) {
  // GIVEN a torque plugin that also sets step_cvt_q WHEN loaded THEN refused: expected NULL
  expect_contains(refusal("torque_with_cvt"),
                  "torque drivetrain but step_cvt_q is set, expected NULL");
}

TEST_F(CvtPluginHostTest, CvtPluginStepsInBothNumerics) {
  // GIVEN the cvt_echo test plugin (targets = 0.5 x MG1 speed / rider torque) WHEN stepped THEN float and fixed return those targets
  ASSERT_EQ(refusal("cvt_echo"), "");
  const PluginInfo* info = host_.find("cvt_echo");
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->drivetrain, Drivetrain::kCvt);
  EXPECT_EQ(info->abi_minor, 1);
  auto f = take(host_.create("cvt_echo", Numeric::kFloat));
  auto q = take(host_.create("cvt_echo", Numeric::kFixed));
  ASSERT_TRUE(f && q);
  const CvtInputFloat in = float_input();
  EXPECT_EQ(f->reset_cvt(CvtSeedFloat{{}, in}), StepStatus::kOk);
  cvt::Command c{};
  ASSERT_EQ(f->step_cvt(in, c), StepStatus::kOk);
  EXPECT_EQ(c.mg1_speed_target_rad_s, 75.0);
  EXPECT_EQ(c.mg2_torque_target_nm, 6.25);
  CvtInputFixed in_q{};
  in_q.estimate.mg1_speed_rad_s = fixed::cvt::MotorSpeed::from_raw(150 << 19);
  in_q.estimate.cyclist_torque_nm = fixed::cvt::Torque::from_raw(-(12 << 23));
  EXPECT_EQ(q->reset_cvt(CvtSeedFixed{{}, in_q}), StepStatus::kOk);
  fixed::cvt::Command cq{};
  ASSERT_EQ(q->step_cvt(in_q, cq), StepStatus::kOk);
  EXPECT_EQ(cq.mg1_speed_target_rad_s.raw(), 75 << 19);
  EXPECT_EQ(cq.mg2_torque_target_nm.raw(), -(6 << 23));
  // The other numeric's call on each instance faults with a zero command.
  cvt::Command wrong{1.0, 1.0};
  EXPECT_EQ(q->step_cvt(in, wrong), StepStatus::kFault);
  EXPECT_EQ(wrong.mg1_speed_target_rad_s, 0.0);
  EXPECT_EQ(wrong.mg2_torque_target_nm, 0.0);
  EXPECT_EQ(f->reset_cvt(CvtSeedFixed{}), StepStatus::kFault);
}

TEST_F(CvtPluginHostTest, TorqueCallsOnCvtPluginFault) {
  // GIVEN a CVT plugin instance WHEN the torque step / reset is called THEN kFault and a zero command, in both numerics
  ASSERT_EQ(refusal("cvt_echo"), "");
  auto f = take(host_.create("cvt_echo", Numeric::kFloat));
  auto q = take(host_.create("cvt_echo", Numeric::kFixed));
  ASSERT_TRUE(f && q);
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = 30.0;
  law::AssistCommand<flt::Numerics> out{17.0};
  EXPECT_EQ(f->step(in, out), StepStatus::kFault);
  EXPECT_EQ(out.motor_torque_nm, 0.0);
  EXPECT_EQ(f->reset(law::AssistSeed<flt::Numerics>{}), StepStatus::kFault);
  law::AssistCommand<fixed::Numerics> out_q{fixed::Numerics::Torque::from_raw(99)};
  EXPECT_EQ(q->step(law::AssistInput<fixed::Numerics>{}, out_q), StepStatus::kFault);
  EXPECT_EQ(out_q.motor_torque_nm.raw(), 0);
  EXPECT_EQ(q->reset(law::AssistSeed<fixed::Numerics>{}), StepStatus::kFault);
}

TEST_F(CvtPluginHostTest, ThrowingCvtPluginIsContained) {
  // GIVEN a CVT plugin whose callbacks throw after writing 42 WHEN stepped and reset THEN every call is kFault with a zero command
  ASSERT_EQ(refusal("throwing_cvt"), "");
  auto f = take(host_.create("throwing_cvt", Numeric::kFloat));
  auto q = take(host_.create("throwing_cvt", Numeric::kFixed));
  ASSERT_TRUE(f && q);
  cvt::Command c{1.0, 1.0};
  EXPECT_EQ(f->step_cvt(float_input(), c), StepStatus::kFault);
  EXPECT_EQ(c.mg1_speed_target_rad_s, 0.0);
  EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
  EXPECT_EQ(f->reset_cvt(CvtSeedFloat{}), StepStatus::kFault);
  fixed::cvt::Command cq{fixed::cvt::MotorSpeed::from_raw(1), fixed::cvt::Torque::from_raw(1)};
  EXPECT_EQ(q->step_cvt(CvtInputFixed{}, cq), StepStatus::kFault);
  EXPECT_EQ(cq.mg1_speed_target_rad_s.raw(), 0);
  EXPECT_EQ(cq.mg2_torque_target_nm.raw(), 0);
  EXPECT_EQ(q->reset_cvt(CvtSeedFixed{}), StepStatus::kFault);
}

TEST_F(CvtPluginHostTest, TorquePluginCvtCallsFault) {
  // GIVEN a torque plugin instance (the 1.1 ratio_half) WHEN step_cvt / reset_cvt are called THEN kFault with a zero command
  ASSERT_EQ(refusal("good_ratio"), "");
  EXPECT_EQ(host_.find("ratio_half")->drivetrain, Drivetrain::kTorque);
  auto f = take(host_.create("ratio_half", Numeric::kFloat));
  ASSERT_NE(f, nullptr);
  cvt::Command c{3.0, 3.0};
  EXPECT_EQ(f->step_cvt(float_input(), c), StepStatus::kFault);
  EXPECT_EQ(c.mg1_speed_target_rad_s, 0.0);
  EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
  EXPECT_EQ(f->reset_cvt(CvtSeedFloat{}), StepStatus::kFault);
}

TEST_F(CvtPluginHostTest, FloatConversionCopiesFieldsAndWrapsTheCrankAngle) {
  // GIVEN a CVT float input WHEN converted to the C struct THEN every field is copied, an angle in [0, 2π) bit for bit, others wrapped into [0, 2π)
  CvtInputFloat in = float_input();
  ebike_cvt_input_f64 c = abi::to_c(in);
  EXPECT_EQ(c.cyclist_torque_nm, 12.5);
  EXPECT_EQ(c.cyclist_offset_nm, 3.0);
  EXPECT_EQ(c.cyclist_max_nm, 9.0);
  EXPECT_EQ(c.cyclist_phase_rad, -0.75);
  EXPECT_EQ(c.crank_angle_rad, 1.25);
  EXPECT_EQ(c.crank_speed_rad_s, 7.0);
  EXPECT_EQ(c.wheel_speed_rad_s, 16.0);
  EXPECT_EQ(c.bike_speed_mps, 5.5);
  EXPECT_EQ(c.mg1_speed_rad_s, 150.0);
  EXPECT_EQ(c.gradient_rad, 0.03);
  EXPECT_EQ(c.dt_s, 1e-3);
  EXPECT_EQ(c.estimator_fault_bits, 0x24u);
  EXPECT_EQ(c.estimator_mode, EBIKE_CVT_MODE_SINE);
  EXPECT_EQ(c.estimate_valid, 1);
  EXPECT_EQ(c.assist_level, 4);
  EXPECT_EQ(c.brake, 1);
  // The estimator's angle is unwrapped: 3 turns + 1 rad, and -1 rad.
  in.estimate.crank_angle_rad = 3.0 * kTwoPi + 1.0;
  EXPECT_NEAR(abi::to_c(in).crank_angle_rad, 1.0, 1e-12);
  in.estimate.crank_angle_rad = -1.0;
  c = abi::to_c(in);
  EXPECT_NEAR(c.crank_angle_rad, kTwoPi - 1.0, 1e-12);
  EXPECT_LT(c.crank_angle_rad, kTwoPi);
  for (const double huge : {1e300, -1e300, 1e17, -7e15}) {
    in.estimate.crank_angle_rad = huge;
    c = abi::to_c(in);
    EXPECT_GE(c.crank_angle_rad, 0.0) << huge;
    EXPECT_LT(c.crank_angle_rad, kTwoPi) << huge;
  }
  in.estimate.crank_angle_rad = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(abi::to_c(in).crank_angle_rad));  // the law sanitises it
  // And back: a non-zero byte is true.
  c.estimate_valid = 7;
  c.brake = 0;
  c.estimator_mode = EBIKE_CVT_MODE_STANDSTILL;
  const CvtInputFloat back = abi::from_c(c);
  EXPECT_TRUE(back.estimate.valid);
  EXPECT_FALSE(back.brake);
  EXPECT_EQ(back.estimate.mode, cvt::EstimatorMode::kStandstill);
  EXPECT_EQ(back.estimate.mg1_speed_rad_s, 150.0);
  EXPECT_EQ(back.assist_level, 4);
}

TEST_F(CvtPluginHostTest, FixedConversionRoundTripsRawWords) {
  // GIVEN a fixed CVT input and seed with distinct raw words WHEN converted to the C structs and back THEN every raw word and flag is unchanged
  namespace fc = fixed::cvt;
  CvtInputFixed in{};
  in.estimate.cyclist_torque_nm = fc::Torque::from_raw(-123456789);
  in.estimate.cyclist_offset_nm = fc::Torque::from_raw(2);
  in.estimate.cyclist_max_nm = fc::Torque::from_raw(3);
  in.estimate.cyclist_phase_rad = fc::Phase::from_raw(-4);
  in.estimate.crank_angle = fixed::BinaryAngle::from_raw(0xFEDCBA98u);
  in.estimate.crank_speed_rad_s = fc::ShaftSpeed::from_raw(5);
  in.estimate.wheel_speed_rad_s = fc::ShaftSpeed::from_raw(6);
  in.estimate.bike_speed_mps = fc::BikeSpeed::from_raw(7);
  in.estimate.mg1_speed_rad_s = fc::MotorSpeed::from_raw(2147483647);
  in.estimate.gradient_rad = fc::Gradient::from_raw(-9);
  in.estimate.mode = fc::EstimatorMode::kConstantTorque;
  in.estimate.valid = true;
  in.estimate.fault_bits = 0x80000001u;
  in.dt_s = fc::Duration::from_raw(2147484);
  in.assist_level = 2;
  in.brake = false;
  const ebike_cvt_input_q c = abi::to_c(in);
  EXPECT_EQ(c.crank_angle_bam32, 0xFEDCBA98u);
  EXPECT_EQ(c.mg1_speed_rad_s_q12_19, 2147483647);
  EXPECT_EQ(c.dt_s_q0_31, 2147484);
  EXPECT_EQ(c.estimator_mode, EBIKE_CVT_MODE_CONSTANT_TORQUE);
  const CvtSeedFixed seed{fc::Command{fc::MotorSpeed::from_raw(-11), fc::Torque::from_raw(12)}, in};
  const CvtSeedFixed back = abi::from_c(abi::to_c(seed));
  const fc::Estimate& e = back.last_input.estimate;
  EXPECT_EQ(back.last_command.mg1_speed_target_rad_s.raw(), -11);
  EXPECT_EQ(back.last_command.mg2_torque_target_nm.raw(), 12);
  EXPECT_EQ(e.cyclist_torque_nm.raw(), -123456789);
  EXPECT_EQ(e.cyclist_offset_nm.raw(), 2);
  EXPECT_EQ(e.cyclist_max_nm.raw(), 3);
  EXPECT_EQ(e.cyclist_phase_rad.raw(), -4);
  EXPECT_EQ(e.crank_angle.raw(), 0xFEDCBA98u);
  EXPECT_EQ(e.crank_speed_rad_s.raw(), 5);
  EXPECT_EQ(e.wheel_speed_rad_s.raw(), 6);
  EXPECT_EQ(e.bike_speed_mps.raw(), 7);
  EXPECT_EQ(e.mg1_speed_rad_s.raw(), 2147483647);
  EXPECT_EQ(e.gradient_rad.raw(), -9);
  EXPECT_EQ(e.mode, fc::EstimatorMode::kConstantTorque);
  EXPECT_TRUE(e.valid);
  EXPECT_EQ(e.fault_bits, 0x80000001u);
  EXPECT_EQ(back.last_input.dt_s.raw(), 2147484);
  EXPECT_EQ(back.last_input.assist_level, 2);
  EXPECT_FALSE(back.last_input.brake);
  // INT32_MIN is outside every Q format: it reads as -(2^31 - 1), as every Q operation saturates.
  ebike_cvt_input_q extreme = c;
  extreme.cyclist_torque_nm_q8_23 = std::numeric_limits<std::int32_t>::min();
  EXPECT_EQ(abi::from_c(extreme).estimate.cyclist_torque_nm.raw(), -2147483647);
}

}  // namespace
}  // namespace ebike::pluginhost
