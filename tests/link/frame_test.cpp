#include "ebike/link/frame.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <string_view>
#include <vector>

namespace ebike::link {
namespace {

class FrameTest : public ::testing::Test {
 protected:
  static SlaveFrame sample_slave() {
    SlaveFrame s;
    s.echoed_sequence = 0xBEEF;
    s.pedal_torque_nm = 42.5;
    s.pedal_torque_adc = 2345;
    s.crank_angle_rad = 1.25;
    s.cadence_rad_s = 6.28;
    s.wheel_speed_mps = 6.9;
    s.applied_motor_torque_nm = -12.75;
    s.brake = true;
    s.walk = false;
    s.fault = true;
    s.interrupts_since_last_frame = 15;
    s.status = slave_status::kEnabled | (3u << slave_status::kCutCountShift);
    return s;
  }
  static FrameWords encoded(const SlaveFrame& s) {
    FrameWords w{};
    encode(s, w);
    return w;
  }
  static FrameWords encoded(const MasterFrame& m) {
    FrameWords w{};
    encode(m, w);
    return w;
  }
};

TEST_F(FrameTest, CrcKnownAnswer) {
  // GIVEN the CRC catalogue check string "123456789" WHEN CRC-16/CCITT-FALSE is computed THEN it is 0x29B1, and the word form equals the byte form MSB first
  constexpr std::string_view check = "123456789";
  std::vector<std::uint8_t> bytes(check.begin(), check.end());
  EXPECT_EQ(crc16_ccitt_false(bytes), 0x29B1);
  EXPECT_EQ(crc16_ccitt_false({}), 0xFFFF);
  const std::uint16_t words[] = {0x3132, 0x3334, 0x3536, 0x3738};
  const std::uint8_t same[] = {0x31, 0x32, 0x33, 0x34, 0x35, 0x36, 0x37, 0x38};
  EXPECT_EQ(crc16_words(words), crc16_ccitt_false(same));
}

TEST_F(FrameTest, MasterFrameRoundTrip) {
  // GIVEN a master frame with a negative torque and both flags WHEN encoded and decoded THEN every field comes back, the torque to one LSB, the layout as documented
  const MasterFrame m{0x1234, -37.3, true, true};
  const FrameWords w = encoded(m);
  EXPECT_EQ(w[0], kMasterStartWord);
  EXPECT_EQ(w[1], 0x1234);
  EXPECT_EQ(static_cast<std::int16_t>(w[2]), std::lround(-37.3 * 256.0));
  EXPECT_EQ(w[3], master_flag::kEnable | master_flag::kBrake);
  for (std::size_t i = 4; i < 11; ++i) EXPECT_EQ(w[i], 0) << "reserved word " << i;
  MasterFrame back;
  ASSERT_EQ(decode(w, back), LinkError::None);
  EXPECT_EQ(back.sequence, 0x1234);
  EXPECT_NEAR(back.motor_torque_nm, -37.3, 0.5 * kMotorTorqueLsbNm);
  EXPECT_TRUE(back.enable);
  EXPECT_TRUE(back.brake);
}

TEST_F(FrameTest, SlaveFrameRoundTrip) {
  // GIVEN a slave frame with every field set WHEN encoded and decoded THEN each value returns within half its LSB and flags, counts and status exactly
  const SlaveFrame s = sample_slave();
  SlaveFrame back;
  ASSERT_EQ(decode(encoded(s), back), LinkError::None);
  EXPECT_EQ(back.echoed_sequence, s.echoed_sequence);
  EXPECT_NEAR(back.pedal_torque_nm, s.pedal_torque_nm, 0.5 * kPedalTorqueLsbNm);
  EXPECT_EQ(back.pedal_torque_adc, s.pedal_torque_adc);
  EXPECT_NEAR(back.crank_angle_rad, s.crank_angle_rad, std::numbers::pi / 65536.0);
  EXPECT_NEAR(back.cadence_rad_s, s.cadence_rad_s, 0.5 * kCadenceLsbRadS);
  EXPECT_NEAR(back.wheel_speed_mps, s.wheel_speed_mps, 0.5 * kWheelSpeedLsbMps);
  EXPECT_NEAR(back.applied_motor_torque_nm, s.applied_motor_torque_nm, 0.5 * kMotorTorqueLsbNm);
  EXPECT_TRUE(back.brake);
  EXPECT_FALSE(back.walk);
  EXPECT_TRUE(back.fault);
  EXPECT_EQ(back.interrupts_since_last_frame, 15);
  EXPECT_EQ(back.status, s.status);
  EXPECT_EQ(back.cut_count_mod256(), 3);
  EXPECT_FALSE(back.torque_zeroed());
}

TEST_F(FrameTest, QFormatsSaturateAndAnglesWrap) {
  // GIVEN values beyond the int16 range, NaN and angles outside [0, 2π) WHEN encoded THEN they saturate, NaN gives 0 and angles wrap to [0, 2π)
  EXPECT_EQ(to_q(1000.0, kMotorTorqueLsbNm), 32767);
  EXPECT_EQ(to_q(-1000.0, kMotorTorqueLsbNm), -32768);
  EXPECT_EQ(to_q(std::nan(""), kMotorTorqueLsbNm), 0);
  EXPECT_EQ(to_q(1.0, kMotorTorqueLsbNm), 256);
  EXPECT_EQ(to_binary_angle(0.0), 0);
  EXPECT_EQ(to_binary_angle(std::numbers::pi), 0x8000);
  EXPECT_EQ(to_binary_angle(2.0 * std::numbers::pi), 0);
  EXPECT_EQ(to_binary_angle(-0.5 * std::numbers::pi), 0xC000);
  EXPECT_NEAR(from_binary_angle(0x4000), 0.5 * std::numbers::pi, 1e-12);
}

TEST_F(FrameTest, EveryBitFlipIsRejectedAndCounted) {
  // GIVEN valid master and slave frames WHEN each of the 192 bits is flipped in turn THEN every corrupted frame is rejected: start-word flips as BadStartWord, all others as BadCrc, and the counters add up
  LinkErrorCounters counters;
  const FrameWords good_m = encoded(MasterFrame{7, 12.0, true, false});
  const FrameWords good_s = encoded(sample_slave());
  int rejected = 0;
  for (std::size_t word = 0; word < kFrameWords; ++word) {
    for (unsigned bit = 0; bit < 16; ++bit) {
      FrameWords m = good_m;
      FrameWords s = good_s;
      m[word] = static_cast<std::uint16_t>(m[word] ^ (1u << bit));
      s[word] = static_cast<std::uint16_t>(s[word] ^ (1u << bit));
      MasterFrame mo;
      SlaveFrame so;
      const LinkError em = decode(m, mo);
      const LinkError es = decode(s, so);
      const LinkError expected = word == 0 ? LinkError::BadStartWord : LinkError::BadCrc;
      EXPECT_EQ(em, expected) << "master word " << word << " bit " << bit;
      EXPECT_EQ(es, expected) << "slave word " << word << " bit " << bit;
      counters.count(em);
      counters.count(es);
      rejected += (em != LinkError::None) + (es != LinkError::None);
    }
  }
  EXPECT_EQ(rejected, 2 * 192);
  EXPECT_EQ(counters.of(LinkError::BadStartWord), 2u * 16u);
  EXPECT_EQ(counters.of(LinkError::BadCrc), 2u * 176u);
  EXPECT_EQ(counters.total(), 2u * 192u);
}

TEST_F(FrameTest, DoubleBitFlipsInTheBodyAreRejected) {
  // GIVEN a valid slave frame WHEN every pair of body bits (words 1..11) is flipped THEN no corrupted frame decodes (CCITT detects all 2-bit errors at this length)
  const FrameWords good = encoded(sample_slave());
  int accepted = 0;
  for (unsigned a = 16; a < 192; ++a) {
    for (unsigned b = a + 1; b < 192; ++b) {
      FrameWords w = good;
      w[a / 16] = static_cast<std::uint16_t>(w[a / 16] ^ (1u << (a % 16)));
      w[b / 16] = static_cast<std::uint16_t>(w[b / 16] ^ (1u << (b % 16)));
      SlaveFrame out;
      accepted += decode(w, out) == LinkError::None;
    }
  }
  EXPECT_EQ(accepted, 0);
}

TEST_F(FrameTest, WrongLengthsAreRejected) {
  // GIVEN a valid slave frame WHEN decoded truncated to 0..11 words or with one extra word THEN each is BadLength and the output is untouched
  const FrameWords good = encoded(sample_slave());
  std::vector<std::uint16_t> longer(good.begin(), good.end());
  longer.push_back(0);
  LinkErrorCounters counters;
  for (std::size_t n = 0; n < kFrameWords; ++n) {
    SlaveFrame out;
    out.echoed_sequence = 99;
    const LinkError e = decode(std::span<const std::uint16_t>(good).first(n), out);
    EXPECT_EQ(e, LinkError::BadLength) << n << " words";
    EXPECT_EQ(out.echoed_sequence, 99);
    counters.count(e);
  }
  SlaveFrame out;
  const LinkError e = decode(longer, out);
  EXPECT_EQ(e, LinkError::BadLength);
  counters.count(e);
  EXPECT_EQ(counters.of(LinkError::BadLength), kFrameWords + 1);
}

TEST_F(FrameTest, MasterAndSlaveFramesAreNotInterchangeable) {
  // GIVEN a valid master frame WHEN decoded as a slave frame (a loop-back or swapped wire) THEN it is BadStartWord
  SlaveFrame out;
  EXPECT_EQ(decode(encoded(MasterFrame{1, 0.0, false, false}), out), LinkError::BadStartWord);
}

TEST_F(FrameTest, SlaveRejectsRepeatedAndOutOfOrderSequences) {
  // GIVEN a tracker that accepted 10 WHEN 10, 9, 11, a jump of 32767 and one of 32768 follow THEN repeat and older are rejected, forward steps (with gaps) accepted, wrap-around accepted, reset takes anything
  SequenceTracker t;
  EXPECT_EQ(t.check(10), LinkError::None);  // first frame: anything
  t.accept(10);
  EXPECT_EQ(t.check(10), LinkError::RepeatedSequence);
  EXPECT_EQ(t.check(9), LinkError::OutOfOrderSequence);
  EXPECT_EQ(t.check(11), LinkError::None);
  EXPECT_EQ(t.check(static_cast<std::uint16_t>(10 + 32767)), LinkError::None);
  EXPECT_EQ(t.check(static_cast<std::uint16_t>(10 + 32768)), LinkError::OutOfOrderSequence);
  t.accept(0xFFFF);
  EXPECT_EQ(t.check(0), LinkError::None);  // wraps
  EXPECT_EQ(t.check(0xFFFE), LinkError::OutOfOrderSequence);
  t.reset();
  EXPECT_EQ(t.check(0xFFFE), LinkError::None);
}

TEST_F(FrameTest, MasterRejectsRepeatedAndStaleEchoes) {
  // GIVEN the master sent 1, 2, 3 WHEN the replies echo (anything), 1, then 1 again, then a stale 0 THEN the first is accepted, 1 is right, the repeat and the stale echo are rejected by kind
  EchoChecker c;
  c.sending(1);
  EXPECT_EQ(c.check(500), LinkError::None);  // first exchange: the slave echoes whatever it had
  c.accept(500);
  c.sending(2);
  EXPECT_EQ(c.check(1), LinkError::None);
  c.accept(1);
  c.sending(3);
  EXPECT_EQ(c.check(2), LinkError::None);
  EXPECT_EQ(c.check(1), LinkError::RepeatedSequence);  // slave did not take frame 2
  EXPECT_EQ(c.check(0), LinkError::OutOfOrderSequence);
  EXPECT_EQ(c.check(3), LinkError::OutOfOrderSequence);  // cannot echo what it has not read
}

}  // namespace
}  // namespace ebike::link
