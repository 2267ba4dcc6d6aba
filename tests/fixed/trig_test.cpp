#include "ebike/fixed/trig.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>

#include "fixed_test_util.hpp"

namespace ebike::fixed {
namespace {

class TrigTest : public ::testing::Test {
 protected:
  static long double radians(std::uint32_t counts) {
    return static_cast<long double>(counts) * (2.0L * std::numbers::pi_v<long double>) /
           4294967296.0L;
  }
  // Max |error| in LSB of Q1_30 of sin and cos at one angle, folded into worst_.
  void check(std::uint32_t counts) {
    const BinaryAngle a = BinaryAngle::from_raw(counts);
    const long double x = radians(counts);
    const long double es = test::lsb_error(sin(a), std::sin(x));
    const long double ec = test::lsb_error(cos(a), std::cos(x));
    worst_ = std::max({worst_, es, ec});
    if ((es > kBoundLsb || ec > kBoundLsb) && ++reported_ <= 10) {  // worst_ catches the rest
      ADD_FAILURE() << "angle " << counts << " sin err " << static_cast<double>(es) << " cos err "
                    << static_cast<double>(ec);
    }
  }
  // Required: 4 LSB; the implementation is expected to be correctly rounded (0.5 LSB) up to
  // the ~1e-5 LSB of polynomial error, so the test holds it to that.
  static constexpr long double kBoundLsb = 0.5L + 1e-4L;
  long double worst_ = 0.0L;
  int reported_ = 0;
};

// GIVEN every 2^12-th angle of the turn WHEN taking sin and cos THEN each is within 0.5 LSB of long double
TEST_F(TrigTest, DenseSweepWithinHalfLsb) {
  for (std::uint64_t c = 0; c < (std::uint64_t{1} << 32); c += 1U << 12)
    check(static_cast<std::uint32_t>(c));
  RecordProperty("max_error_lsb", test::sci(worst_));
  EXPECT_LE(worst_, kBoundLsb);
}

// GIVEN angles halfway between the sweep points (odd offsets) and random angles WHEN taking sin and cos THEN each is within 0.5 LSB
TEST_F(TrigTest, BetweenSweepPointsAndRandomWithinHalfLsb) {
  for (std::uint64_t c = 1U << 11; c < (std::uint64_t{1} << 32); c += 1U << 12) {
    check(static_cast<std::uint32_t>(c) + 0x5A5U);  // not a multiple of any small power of two
  }
  std::mt19937_64 engine(42);
  for (int i = 0; i < 200000; ++i) check(static_cast<std::uint32_t>(engine()));
  RecordProperty("max_error_lsb", test::sci(worst_));
  EXPECT_LE(worst_, kBoundLsb);
}

// GIVEN angles next to the octant and quadrant boundaries WHEN taking sin and cos THEN each is within 0.5 LSB (the polynomial switch is seamless)
TEST_F(TrigTest, OctantBoundariesWithinHalfLsb) {
  for (std::uint32_t octant = 0; octant < 8; ++octant) {
    const std::uint32_t base = octant << 29;
    for (std::uint32_t d = 0; d < 4096; ++d) {
      check(base + d);
      check(base - d);
    }
  }
  EXPECT_LE(worst_, kBoundLsb);
}

// GIVEN special angles WHEN taking sin and cos THEN the results are bit-exact
TEST_F(TrigTest, ExactAtSpecialAngles) {
  static_assert(sin(BinaryAngle{}).raw() == 0);
  static_assert(cos(BinaryAngle{}) == Q1_30{1.0L});
  static_assert(sin(BinaryAngle::from_raw(1U << 30)) == Q1_30{1.0L});
  static_assert(sin(BinaryAngle::from_raw(1U << 31)).raw() == 0);
  static_assert(sin(BinaryAngle::from_raw(3U << 30)) == Q1_30{-1.0L});
  static_assert(cos(BinaryAngle::from_raw(1U << 31)) == Q1_30{-1.0L});
  // sin(30 deg) = 0.5 exactly, and the degree constant rounds to the nearest count.
  EXPECT_LE(std::abs(sin(BinaryAngle::from_degrees(30.0L)).raw() - (1 << 29)), 1);
  static_assert(sin(BinaryAngle::from_degrees(45.0L)) == cos(BinaryAngle::from_degrees(45.0L)));
  EXPECT_EQ(sin(BinaryAngle::from_raw(1)).raw(), 2);  // 2 pi / 2^32 * 2^30 = 1.57 -> 2
}

// GIVEN random angles WHEN negating the angle or shifting it by a quarter turn THEN sin is odd and cos(a) == sin(a + quarter) exactly
TEST_F(TrigTest, SymmetriesAreBitExact) {
  std::mt19937_64 engine(7);
  for (int i = 0; i < 100000; ++i) {
    const BinaryAngle a = BinaryAngle::from_raw(static_cast<std::uint32_t>(engine()));
    ASSERT_EQ(sin(BinaryAngle{} - a), -sin(a));
    ASSERT_EQ(cos(BinaryAngle{} - a), cos(a));
    ASSERT_EQ(cos(a), sin(a + BinaryAngle::from_raw(1U << 30)));
    ASSERT_EQ(sin(a + BinaryAngle::from_raw(1U << 31)), -sin(a));
    const SinCos sc = sincos(a);
    ASSERT_EQ(sc.sin, sin(a));
    ASSERT_EQ(sc.cos, cos(a));
    // sin^2 + cos^2 == 1 within the rounding of two 0.5-LSB values (|d| <= ~2 LSB of Q1_30).
    const std::int64_t s = sc.sin.raw();
    const std::int64_t c = sc.cos.raw();
    ASSERT_LE(std::llabs(s * s + c * c - (std::int64_t{1} << 60)), std::int64_t{3} << 30);
  }
}

// GIVEN the polynomial coefficients WHEN compared with the exact Taylor coefficients THEN they agree to 1e-17
TEST_F(TrigTest, CoefficientsMatchTaylorSeries) {
  // The reference needs a long double finer than the 1e-17 bound: the x86-64 extended (64-bit
  // mantissa) or aarch64 quad type. On armhf long double is a double, whose own rounding near
  // the k = 1 coefficient (0.08: ulp 1.4e-17) exceeds the bound. The coefficients are integer
  // constants, the same on every target, so the host's run of this test covers them.
  if constexpr (LDBL_MANT_DIG < 64) {
    GTEST_SKIP() << "long double has " << LDBL_MANT_DIG << " mantissa bits here: too coarse";
  }
  const long double p = std::numbers::pi_v<long double> / 4.0L;
  long double fact = 1.0L;
  for (std::size_t k = 0; k < detail::kSinCoefficients.size(); ++k) {
    fact *= (k == 0 ? 1.0L : static_cast<long double>((2 * k) * (2 * k + 1)));
    const long double want = std::pow(p, static_cast<long double>(2 * k + 1)) / fact;
    EXPECT_LE(
        std::fabs(std::ldexp(static_cast<long double>(detail::kSinCoefficients[k]), -63) - want),
        1e-17L)
        << k;
  }
  fact = 1.0L;
  for (std::size_t k = 0; k < detail::kCosCoefficients.size(); ++k) {
    fact *= (k == 0 ? 1.0L : static_cast<long double>((2 * k - 1) * (2 * k)));
    const long double want = std::pow(p, static_cast<long double>(2 * k)) / fact;
    EXPECT_LE(
        std::fabs(std::ldexp(static_cast<long double>(detail::kCosCoefficients[k]), -63) - want),
        1e-17L)
        << k;
  }
}

}  // namespace
}  // namespace ebike::fixed
