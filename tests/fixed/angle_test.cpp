#include "ebike/fixed/angle.hpp"

#include <gtest/gtest.h>

#include <cstdint>

#include "fixed_test_util.hpp"

namespace ebike::fixed {
namespace {

class AngleTest : public ::testing::Test {};

// GIVEN angles near the wrap point WHEN adding and subtracting THEN the arithmetic wraps modulo one turn
TEST_F(AngleTest, WrapsModuloOneTurn) {
  const BinaryAngle almost = BinaryAngle::from_raw(0xFFFFFFF0U);
  EXPECT_EQ((almost + BinaryAngle::from_raw(0x20U)).raw(), 0x10U);
  EXPECT_EQ((BinaryAngle{} - BinaryAngle::from_raw(1U)).raw(), 0xFFFFFFFFU);
  BinaryAngle a = almost;
  a += BinaryAngle::from_raw(0x10U);
  EXPECT_EQ(a.raw(), 0U);
  a -= BinaryAngle::from_raw(0x10U);
  EXPECT_EQ(a, almost);
}

// GIVEN degree constants WHEN converted at compile time THEN they round to the nearest count and reduce into one turn
TEST_F(AngleTest, FromDegreesRoundsAndReduces) {
  static_assert(BinaryAngle::from_degrees(90.0L).raw() == 1U << 30);
  static_assert(BinaryAngle::from_degrees(-90.0L).raw() == 3U << 30);
  static_assert(BinaryAngle::from_degrees(450.0L).raw() == 1U << 30);
  static_assert(BinaryAngle::from_degrees(0.0L).raw() == 0U);
  EXPECT_EQ(BinaryAngle::from_degrees(1.0L).raw(), 11930465U);  // 2^32 / 360 = 11930464.71
}

// GIVEN angles on both sides of the half turn WHEN read as signed half turns THEN they map to [-1, 1) of Q0_31
TEST_F(AngleTest, SignedHalfTurns) {
  EXPECT_EQ(BinaryAngle::from_raw(1U << 30).signed_half_turns(), Q0_31{0.5L});
  EXPECT_EQ(BinaryAngle::from_raw(3U << 30).signed_half_turns(), Q0_31{-0.5L});
  EXPECT_EQ(BinaryAngle::from_raw(1U).signed_half_turns().raw(), 1);
  EXPECT_EQ(BinaryAngle::from_raw(0xFFFFFFFFU).signed_half_turns().raw(), -1);
  // The half turn itself (raw -2^31) saturates to -max: Q never holds the asymmetric word.
  EXPECT_EQ(BinaryAngle::from_raw(1U << 31).signed_half_turns(), Q0_31::min());
  EXPECT_NEAR(BinaryAngle::from_raw(1U << 30).to_radians(), 1.5707963267948966, 1e-15);
}

}  // namespace
}  // namespace ebike::fixed
