// The float-free half of the plugin ABI conversions (ebike/pluginhost/abi_convert_q.hpp), the one
// copy that the host and the built-in plugins' fixed paths both use: C struct -> law types -> C
// struct keeps every raw word (but INT32_MIN, which Q::from_raw saturates to -(2^31 - 1)), the
// crank angle's bam32 and the mode byte, and writes every flag byte as 0 or 1. Includes only
// the fixed half, so this file also proves that the half is self-contained.
#include "ebike/pluginhost/abi_convert_q.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <random>

#include "ebike/plugin/abi.h"

namespace ebike::pluginhost {
namespace {

constexpr std::int32_t kMin = std::numeric_limits<std::int32_t>::min();
constexpr std::int32_t kMax = std::numeric_limits<std::int32_t>::max();

// What a Q word reads as: itself, but INT32_MIN (outside ±(2^31 − 1)) saturates (q.hpp).
constexpr std::int32_t q_word(std::int32_t w) { return w == kMin ? -kMax : w; }
constexpr std::uint8_t flag_byte(std::uint8_t b) { return b != 0 ? 1 : 0; }

class AbiConvertQTest : public ::testing::Test {
 protected:
  // Random words, with the edges (INT32_MIN saturates, INT32_MAX, 0, -1) often enough to be hit.
  std::int32_t word() {
    switch (pick_(rng_)) {
      case 0:
        return kMin;
      case 1:
        return kMax;
      case 2:
        return 0;
      case 3:
        return -1;
      default:
        return words_(rng_);
    }
  }
  std::uint8_t byte() { return static_cast<std::uint8_t>(bytes_(rng_)); }

  ebike_input_q torque_input() {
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
    return in;
  }

  ebike_cvt_input_q cvt_input() {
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
    in.estimator_mode = byte();  // unknown modes (3..255) too: copied as they are
    in.estimate_valid = byte();
    in.assist_level = byte();
    in.brake = byte();
    return in;
  }

  std::mt19937 rng_{20261212u};
  std::uniform_int_distribution<std::int32_t> words_{kMin, kMax};
  std::uniform_int_distribution<int> pick_{0, 9};
  std::uniform_int_distribution<int> bytes_{0, 255};
};

// Which C field lands in which law field. The host and the plugins share one copy of the
// conversion, so a swap made in both to_c and from_c (cadence <-> wheel speed) would survive
// every round trip: only the law side, checked field by field, catches it.
void expect_law_fields(const ebike_input_q& in, const abi::FixedInput& x) {
  EXPECT_EQ(x.pedal_torque_nm.raw(), q_word(in.pedal_torque_nm_q8_23));
  EXPECT_EQ(x.crank_angle.raw(), in.crank_angle_bam32);
  EXPECT_EQ(x.cadence_rad_s.raw(), q_word(in.cadence_rad_s_q8_23));
  EXPECT_EQ(x.wheel_speed_mps.raw(), q_word(in.wheel_speed_mps_q8_23));
  EXPECT_EQ(x.dt_s.raw(), q_word(in.dt_s_q0_31));
  EXPECT_EQ(x.est_rider_torque_nm.raw(), q_word(in.est_rider_torque_nm_q8_23));
  EXPECT_EQ(x.est_gradient_rad.raw(), q_word(in.est_gradient_rad_q2_29));
  EXPECT_EQ(x.assist_level, in.assist_level);
  EXPECT_EQ(x.brake, in.brake != 0);
  EXPECT_EQ(x.walk, in.walk != 0);
  EXPECT_EQ(x.estimate_valid, in.estimate_valid != 0);
}

void expect_law_fields(const ebike_cvt_input_q& in, const CvtInputFixed& x) {
  const fixed::cvt::Estimate& e = x.estimate;
  EXPECT_EQ(e.cyclist_torque_nm.raw(), q_word(in.cyclist_torque_nm_q8_23));
  EXPECT_EQ(e.cyclist_offset_nm.raw(), q_word(in.cyclist_offset_nm_q8_23));
  EXPECT_EQ(e.cyclist_max_nm.raw(), q_word(in.cyclist_max_nm_q8_23));
  EXPECT_EQ(e.cyclist_phase_rad.raw(), q_word(in.cyclist_phase_rad_q3_28));
  EXPECT_EQ(e.crank_angle.raw(), in.crank_angle_bam32);
  EXPECT_EQ(e.crank_speed_rad_s.raw(), q_word(in.crank_speed_rad_s_q8_23));
  EXPECT_EQ(e.wheel_speed_rad_s.raw(), q_word(in.wheel_speed_rad_s_q8_23));
  EXPECT_EQ(e.bike_speed_mps.raw(), q_word(in.bike_speed_mps_q8_23));
  EXPECT_EQ(e.mg1_speed_rad_s.raw(), q_word(in.mg1_speed_rad_s_q12_19));
  EXPECT_EQ(e.gradient_rad.raw(), q_word(in.gradient_rad_q2_29));
  EXPECT_EQ(e.fault_bits, in.estimator_fault_bits);
  EXPECT_EQ(static_cast<std::uint8_t>(e.mode), in.estimator_mode);
  EXPECT_EQ(e.valid, in.estimate_valid != 0);
  EXPECT_EQ(x.dt_s.raw(), q_word(in.dt_s_q0_31));
  EXPECT_EQ(x.assist_level, in.assist_level);
  EXPECT_EQ(x.brake, in.brake != 0);
}

void expect_round_trip(const ebike_input_q& in, const ebike_input_q& back) {
  EXPECT_EQ(back.pedal_torque_nm_q8_23, q_word(in.pedal_torque_nm_q8_23));
  EXPECT_EQ(back.crank_angle_bam32, in.crank_angle_bam32);  // a binary angle: every word is one
  EXPECT_EQ(back.cadence_rad_s_q8_23, q_word(in.cadence_rad_s_q8_23));
  EXPECT_EQ(back.wheel_speed_mps_q8_23, q_word(in.wheel_speed_mps_q8_23));
  EXPECT_EQ(back.dt_s_q0_31, q_word(in.dt_s_q0_31));
  EXPECT_EQ(back.est_rider_torque_nm_q8_23, q_word(in.est_rider_torque_nm_q8_23));
  EXPECT_EQ(back.est_gradient_rad_q2_29, q_word(in.est_gradient_rad_q2_29));
  EXPECT_EQ(back.assist_level, in.assist_level);
  EXPECT_EQ(back.brake, flag_byte(in.brake));
  EXPECT_EQ(back.walk, flag_byte(in.walk));
  EXPECT_EQ(back.estimate_valid, flag_byte(in.estimate_valid));
}

TEST_F(AbiConvertQTest, TorqueStructsRoundTripTheirRawWords) {
  // GIVEN random raw words (edges included) and flag bytes in ebike_input_q / _seed_q / _output_q WHEN converted to the law types and back THEN every law field holds the Q word of its own C field, every word is unchanged but INT32_MIN, which reads as -(2^31 - 1), and every flag is written 0 or 1
  for (int i = 0; i < 2000; ++i) {
    const ebike_input_q in = torque_input();
    const abi::FixedInput law_in = abi::from_c(in);
    expect_law_fields(in, law_in);
    expect_round_trip(in, abi::to_c(law_in));

    const ebike_seed_q seed{ebike_output_q{word()}, in};
    const abi::FixedSeed law_seed = abi::from_c(seed);
    EXPECT_EQ(law_seed.last_command.motor_torque_nm.raw(),
              q_word(seed.last_command.motor_torque_nm_q8_23));
    expect_law_fields(in, law_seed.last_input);
    const ebike_seed_q seed_back = abi::to_c(law_seed);
    EXPECT_EQ(seed_back.last_command.motor_torque_nm_q8_23,
              q_word(seed.last_command.motor_torque_nm_q8_23));
    expect_round_trip(in, seed_back.last_input);

    // From the law side, every Q value (all words but INT32_MIN) survives C and back exactly.
    const abi::FixedCommand c{fixed::Numerics::Torque::from_raw(word())};
    EXPECT_EQ(abi::from_c(abi::to_c(c)).motor_torque_nm.raw(), c.motor_torque_nm.raw());
  }
}

TEST_F(AbiConvertQTest, CvtStructsRoundTripTheirRawWords) {
  // GIVEN random raw words (edges included), mode bytes (unknown ones too) and flag bytes in ebike_cvt_input_q / _seed_q / _output_q WHEN converted to CvtInputFixed / fixed::cvt::Command and back THEN every law field holds the Q word of its own C field, every word, the fault bits and the mode byte are unchanged but INT32_MIN, which reads as -(2^31 - 1), and every flag is written 0 or 1
  for (int i = 0; i < 2000; ++i) {
    const ebike_cvt_input_q in = cvt_input();
    const ebike_cvt_seed_q seed{ebike_cvt_output_q{word(), word()}, in};
    expect_law_fields(in, abi::from_c(in));
    const CvtSeedFixed law_seed = abi::from_c(seed);
    EXPECT_EQ(law_seed.last_command.mg1_speed_target_rad_s.raw(),
              q_word(seed.last_command.mg1_speed_target_rad_s_q12_19));
    EXPECT_EQ(law_seed.last_command.mg2_torque_target_nm.raw(),
              q_word(seed.last_command.mg2_torque_target_nm_q8_23));
    expect_law_fields(in, law_seed.last_input);
    const ebike_cvt_seed_q back = abi::to_c(law_seed);
    const ebike_cvt_input_q& b = back.last_input;
    EXPECT_EQ(back.last_command.mg1_speed_target_rad_s_q12_19,
              q_word(seed.last_command.mg1_speed_target_rad_s_q12_19));
    EXPECT_EQ(back.last_command.mg2_torque_target_nm_q8_23,
              q_word(seed.last_command.mg2_torque_target_nm_q8_23));
    EXPECT_EQ(b.cyclist_torque_nm_q8_23, q_word(in.cyclist_torque_nm_q8_23));
    EXPECT_EQ(b.cyclist_offset_nm_q8_23, q_word(in.cyclist_offset_nm_q8_23));
    EXPECT_EQ(b.cyclist_max_nm_q8_23, q_word(in.cyclist_max_nm_q8_23));
    EXPECT_EQ(b.cyclist_phase_rad_q3_28, q_word(in.cyclist_phase_rad_q3_28));
    EXPECT_EQ(b.crank_angle_bam32, in.crank_angle_bam32);
    EXPECT_EQ(b.crank_speed_rad_s_q8_23, q_word(in.crank_speed_rad_s_q8_23));
    EXPECT_EQ(b.wheel_speed_rad_s_q8_23, q_word(in.wheel_speed_rad_s_q8_23));
    EXPECT_EQ(b.bike_speed_mps_q8_23, q_word(in.bike_speed_mps_q8_23));
    EXPECT_EQ(b.mg1_speed_rad_s_q12_19, q_word(in.mg1_speed_rad_s_q12_19));
    EXPECT_EQ(b.gradient_rad_q2_29, q_word(in.gradient_rad_q2_29));
    EXPECT_EQ(b.dt_s_q0_31, q_word(in.dt_s_q0_31));
    EXPECT_EQ(b.estimator_fault_bits, in.estimator_fault_bits);
    EXPECT_EQ(b.estimator_mode, in.estimator_mode);
    EXPECT_EQ(b.estimate_valid, flag_byte(in.estimate_valid));
    EXPECT_EQ(b.assist_level, in.assist_level);
    EXPECT_EQ(b.brake, flag_byte(in.brake));

    const fixed::cvt::Command c{fixed::cvt::MotorSpeed::from_raw(word()),
                                fixed::cvt::Torque::from_raw(word())};
    const fixed::cvt::Command c_back = abi::from_c(abi::to_c(c));
    EXPECT_EQ(c_back.mg1_speed_target_rad_s.raw(), c.mg1_speed_target_rad_s.raw());
    EXPECT_EQ(c_back.mg2_torque_target_nm.raw(), c.mg2_torque_target_nm.raw());
  }
}

TEST_F(AbiConvertQTest, EdgeWordsAndFlagBytes) {
  // GIVEN the words INT32_MIN, INT32_MAX, 0, -1 and the flag bytes 0, 1, 255 WHEN a torque input is read THEN the law sees -(2^31 - 1), 2^31 - 1, 0, -1 and false, true, true, and the estimator mode byte 3 (no mode) reads back as 3
  ebike_input_q in{};
  in.pedal_torque_nm_q8_23 = kMin;
  in.cadence_rad_s_q8_23 = kMax;
  in.wheel_speed_mps_q8_23 = 0;
  in.dt_s_q0_31 = -1;
  in.crank_angle_bam32 = 0xFFFFFFFFu;
  in.brake = 0;
  in.walk = 1;
  in.estimate_valid = 255;
  const abi::FixedInput x = abi::from_c(in);
  EXPECT_EQ(x.pedal_torque_nm.raw(), -kMax);
  EXPECT_EQ(x.cadence_rad_s.raw(), kMax);
  EXPECT_EQ(x.wheel_speed_mps.raw(), 0);
  EXPECT_EQ(x.dt_s.raw(), -1);
  EXPECT_EQ(x.crank_angle.raw(), 0xFFFFFFFFu);
  EXPECT_FALSE(x.brake);
  EXPECT_TRUE(x.walk);
  EXPECT_TRUE(x.estimate_valid);
  EXPECT_EQ(abi::to_c(x).estimate_valid, 1);

  ebike_cvt_input_q cvt{};
  cvt.estimator_mode = 3;
  cvt.brake = 255;
  const CvtInputFixed y = abi::from_c(cvt);
  EXPECT_EQ(static_cast<std::uint8_t>(y.estimate.mode), 3);
  EXPECT_TRUE(y.brake);
  EXPECT_EQ(abi::to_c(y).estimator_mode, 3);
  EXPECT_EQ(abi::to_c(y).brake, 1);
}

}  // namespace
}  // namespace ebike::pluginhost
