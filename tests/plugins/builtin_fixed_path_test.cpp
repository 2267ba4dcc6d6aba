// The fixed path's own ABI conversions (ebike/plugin/builtin/abi_q.hpp, used by the built-in
// plugins' float-free translation units) against the host's (ebike/pluginhost/abi_convert.hpp):
// the same law-side values for the same raw words, including the saturated INT32_MIN word and
// any flag byte.
#include "ebike/plugin/builtin/abi_q.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <random>

#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/abi_convert.hpp"

namespace ebike::builtin {
namespace {

class BuiltinFixedPathTest : public ::testing::Test {
 protected:
  // Random words, with the extremes (INT32_MIN saturates in from_raw) often enough to be hit.
  std::int32_t word() {
    switch (pick_(rng_)) {
      case 0:
        return std::numeric_limits<std::int32_t>::min();
      case 1:
        return std::numeric_limits<std::int32_t>::max();
      default:
        return words_(rng_);
    }
  }
  std::uint8_t byte() { return static_cast<std::uint8_t>(bytes_(rng_)); }

  std::mt19937 rng_{20261212u};
  std::uniform_int_distribution<std::int32_t> words_{std::numeric_limits<std::int32_t>::min(),
                                                     std::numeric_limits<std::int32_t>::max()};
  std::uniform_int_distribution<int> pick_{0, 7};
  std::uniform_int_distribution<int> bytes_{0, 255};
};

void expect_same(const law::AssistInput<fixed::Numerics>& a,
                 const law::AssistInput<fixed::Numerics>& b) {
  EXPECT_EQ(a.pedal_torque_nm.raw(), b.pedal_torque_nm.raw());
  EXPECT_EQ(a.crank_angle.raw(), b.crank_angle.raw());
  EXPECT_EQ(a.cadence_rad_s.raw(), b.cadence_rad_s.raw());
  EXPECT_EQ(a.wheel_speed_mps.raw(), b.wheel_speed_mps.raw());
  EXPECT_EQ(a.dt_s.raw(), b.dt_s.raw());
  EXPECT_EQ(a.est_rider_torque_nm.raw(), b.est_rider_torque_nm.raw());
  EXPECT_EQ(a.est_gradient_rad.raw(), b.est_gradient_rad.raw());
  EXPECT_EQ(a.assist_level, b.assist_level);
  EXPECT_EQ(a.brake, b.brake);
  EXPECT_EQ(a.walk, b.walk);
  EXPECT_EQ(a.estimate_valid, b.estimate_valid);
}

TEST_F(BuiltinFixedPathTest, TorqueStructsConvertAsTheHostConverts) {
  // GIVEN random raw words and flag bytes in ebike_input_q / ebike_seed_q / ebike_output_q WHEN converted by abi_q and by pluginhost::abi THEN every field is the same word and flag, and the output round-trips
  for (int i = 0; i < 2000; ++i) {
    ebike_input_q in{};
    in.pedal_torque_nm_q8_23 = word();
    in.crank_angle_bam32 = static_cast<std::uint32_t>(word());
    in.cadence_rad_s_q8_23 = word();
    in.wheel_speed_mps_q8_23 = word();
    in.dt_s_q0_31 = word();
    in.est_rider_torque_nm_q8_23 = word();
    in.est_gradient_rad_q2_29 = word();
    in.assist_level = byte();
    in.brake = byte();
    in.walk = byte();
    in.estimate_valid = byte();
    expect_same(abi_q::from_c(in), pluginhost::abi::from_c(in));

    const ebike_seed_q seed{ebike_output_q{word()}, in};
    const auto mine = abi_q::from_c(seed);
    const auto host = pluginhost::abi::from_c(seed);
    EXPECT_EQ(mine.last_command.motor_torque_nm.raw(), host.last_command.motor_torque_nm.raw());
    expect_same(mine.last_input, host.last_input);

    const law::AssistCommand<fixed::Numerics> c{fixed::Numerics::Torque::from_raw(word())};
    EXPECT_EQ(abi_q::to_c(c).motor_torque_nm_q8_23, pluginhost::abi::to_c(c).motor_torque_nm_q8_23);
  }
}

TEST_F(BuiltinFixedPathTest, CvtStructsConvertAsTheHostConverts) {
  // GIVEN random raw words, modes and flag bytes in ebike_cvt_input_q and a random fixed CVT command WHEN converted by abi_q and by pluginhost::abi THEN every field is the same word, byte and flag
  for (int i = 0; i < 2000; ++i) {
    ebike_cvt_input_q in{};
    in.cyclist_torque_nm_q8_23 = word();
    in.cyclist_offset_nm_q8_23 = word();
    in.cyclist_max_nm_q8_23 = word();
    in.cyclist_phase_rad_q3_28 = word();
    in.crank_angle_bam32 = static_cast<std::uint32_t>(word());
    in.crank_speed_rad_s_q8_23 = word();
    in.wheel_speed_rad_s_q8_23 = word();
    in.bike_speed_mps_q8_23 = word();
    in.mg1_speed_rad_s_q12_19 = word();
    in.gradient_rad_q2_29 = word();
    in.dt_s_q0_31 = word();
    in.estimator_fault_bits = static_cast<std::uint32_t>(word());
    in.estimator_mode = byte();
    in.estimate_valid = byte();
    in.assist_level = byte();
    in.brake = byte();
    const abi_q::CvtInput a = abi_q::from_c(in);
    const pluginhost::CvtInputFixed b = pluginhost::abi::from_c(in);
    const fixed::cvt::Estimate& x = a.estimate;
    const fixed::cvt::Estimate& y = b.estimate;
    EXPECT_EQ(x.cyclist_torque_nm.raw(), y.cyclist_torque_nm.raw());
    EXPECT_EQ(x.cyclist_offset_nm.raw(), y.cyclist_offset_nm.raw());
    EXPECT_EQ(x.cyclist_max_nm.raw(), y.cyclist_max_nm.raw());
    EXPECT_EQ(x.cyclist_phase_rad.raw(), y.cyclist_phase_rad.raw());
    EXPECT_EQ(x.crank_angle.raw(), y.crank_angle.raw());
    EXPECT_EQ(x.crank_speed_rad_s.raw(), y.crank_speed_rad_s.raw());
    EXPECT_EQ(x.wheel_speed_rad_s.raw(), y.wheel_speed_rad_s.raw());
    EXPECT_EQ(x.bike_speed_mps.raw(), y.bike_speed_mps.raw());
    EXPECT_EQ(x.mg1_speed_rad_s.raw(), y.mg1_speed_rad_s.raw());
    EXPECT_EQ(x.gradient_rad.raw(), y.gradient_rad.raw());
    EXPECT_EQ(x.mode, y.mode);
    EXPECT_EQ(x.valid, y.valid);
    EXPECT_EQ(x.fault_bits, y.fault_bits);
    EXPECT_EQ(a.dt_s.raw(), b.dt_s.raw());
    EXPECT_EQ(a.assist_level, b.assist_level);
    EXPECT_EQ(a.brake, b.brake);

    const fixed::cvt::Command c{fixed::cvt::MotorSpeed::from_raw(word()),
                                fixed::cvt::Torque::from_raw(word())};
    const ebike_cvt_output_q mine = abi_q::to_c(c);
    const ebike_cvt_output_q host = pluginhost::abi::to_c(c);
    EXPECT_EQ(mine.mg1_speed_target_rad_s_q12_19, host.mg1_speed_target_rad_s_q12_19);
    EXPECT_EQ(mine.mg2_torque_target_nm_q8_23, host.mg2_torque_target_nm_q8_23);
  }
}

}  // namespace
}  // namespace ebike::builtin
