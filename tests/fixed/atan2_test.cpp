#include "ebike/fixed/atan2.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>

#include "fixed_test_util.hpp"

namespace ebike::fixed {
namespace {

constexpr long double kPi = std::numbers::pi_v<long double>;

class Atan2Test : public ::testing::Test {
 protected:
  // Signed angular distance in rad between a BinaryAngle and a reference angle.
  static long double angle_error(BinaryAngle got, long double reference) {
    long double d = static_cast<long double>(got.raw()) * (2.0L * kPi / 4294967296.0L) - reference;
    d = std::remainder(d, 2.0L * kPi);
    return std::fabs(d);
  }
  void check(std::int32_t y, std::int32_t x) {
    const Q8_23 qy = Q8_23::from_raw(y);
    const Q8_23 qx = Q8_23::from_raw(x);
    const long double ref = std::atan2(static_cast<long double>(y), static_cast<long double>(x));
    const long double e = angle_error(atan2(qy, qx), ref);
    const Q2_29 r = atan2_radians<Q2_29>(qy, qx);
    const long double er = std::fabs(test::to_ld(r) - ref);
    worst_ = std::max(worst_, e);
    worst_rad_ = std::max(worst_rad_, er);
    if ((e > kBound || er > kBoundRad) && ++reported_ <= 10) {  // worst_ catches the rest
      ADD_FAILURE() << "y=" << y << " x=" << x << " err " << static_cast<double>(e)
                    << " rad-out err " << static_cast<double>(er);
    }
  }
  // Required 1e-6 rad; the design reaches half a count (7.3e-10 rad) plus < 1e-11.
  static constexpr long double kBound = 0.5L * 2.0L * kPi / 4294967296.0L + 2e-11L;
  static constexpr long double kBoundRad = 0.5L / 536870912.0L + 2e-11L;  // 0.5 LSB of Q2_29
  long double worst_ = 0.0L;
  long double worst_rad_ = 0.0L;
  int reported_ = 0;
};

// GIVEN points at random directions for every radius binade from 1 LSB to full scale WHEN taking atan2 THEN the error is <= 0.5 count (<< 1e-6 rad)
TEST_F(Atan2Test, AllRadiiAllOctants) {
  std::mt19937_64 engine(3);
  std::uniform_real_distribution<long double> angle(-kPi, kPi);
  for (int bits = 0; bits <= 31; ++bits) {
    const long double radius = std::ldexp(1.0L, bits) * (bits == 31 ? 0.99999L : 1.0L);
    for (int i = 0; i < 6000; ++i) {
      const long double r =
          radius * (1.0L + 0.999L * static_cast<long double>(engine() % 1000) / 1000.0L);
      const long double t = angle(engine);
      const auto clampi = [](long double v) {
        return static_cast<std::int32_t>(std::clamp(std::llround(v), -2147483647LL, 2147483647LL));
      };
      check(clampi(r * std::sin(t)), clampi(r * std::cos(t)));
    }
  }
  RecordProperty("max_error_rad", test::sci(worst_));
  RecordProperty("max_error_rad_q2_29", test::sci(worst_rad_));
  EXPECT_LE(worst_, 1e-6L);
}

// GIVEN every integer pair with |x|, |y| <= 64 (tiny radii, all directions) WHEN taking atan2 THEN the error is <= 0.5 count
TEST_F(Atan2Test, ExhaustiveTinyRadii) {
  for (std::int32_t y = -64; y <= 64; ++y) {
    for (std::int32_t x = -64; x <= 64; ++x) {
      if (x != 0 || y != 0) check(y, x);
    }
  }
  EXPECT_LE(worst_, kBound);
}

// GIVEN points on and next to the axes and diagonals, at extreme magnitudes WHEN taking atan2 THEN the error is <= 0.5 count
TEST_F(Atan2Test, DiagonalsAndExtremes) {
  const std::int32_t m = test::kRawMax;
  for (std::int32_t s : {1, 2, 3, 1000, 1 << 20, m - 1, m}) {
    for (std::int32_t d : {-1, 0, 1}) {
      const auto t = static_cast<std::int32_t>(std::clamp<std::int64_t>(std::int64_t{s} + d, 1, m));
      for (std::int32_t sy : {-1, 1}) {
        for (std::int32_t sx : {-1, 1}) {
          check(sy * s, sx * t);
          check(sy * t, sx * s);
          check(sy * 1, sx * m);
          check(sy * m, sx * 1);
        }
      }
    }
  }
  EXPECT_LE(worst_, kBound);
}

// GIVEN the axes and the origin WHEN taking atan2 THEN the documented exact angles come out
TEST_F(Atan2Test, AxesAndOriginAreExact) {
  const Q8_23 z{};
  const Q8_23 p = Q8_23::lsb();
  static_assert(atan2(Q8_23{}, Q8_23{}).raw() == 0U);
  static_assert(atan2(Q8_23{}, Q8_23{3.0L}).raw() == 0U);
  static_assert(atan2(Q8_23{3.0L}, Q8_23{}).raw() == 1U << 30);
  static_assert(atan2(Q8_23{}, Q8_23{-3.0L}).raw() == 1U << 31);
  static_assert(atan2(Q8_23{-3.0L}, Q8_23{}).raw() == 3U << 30);
  static_assert(atan2(Q8_23{1.0L}, Q8_23{1.0L}).raw() == 1U << 29);
  static_assert(atan2(Q8_23{-1.0L}, Q8_23{-1.0L}).raw() == 5U << 29);
  EXPECT_EQ(atan2(p, z).raw(), 1U << 30);
  EXPECT_EQ(atan2(-p, z).raw(), 3U << 30);
  EXPECT_EQ(atan2(z, -p).raw(), 1U << 31);
  EXPECT_EQ(atan2(Q8_23::max(), Q8_23::max()).raw(), 1U << 29);
  EXPECT_EQ(atan2_radians<Q2_29>(z, z).raw(), 0);
  EXPECT_EQ(atan2_radians<Q2_29>(z, -p), Q2_29{std::numbers::pi_v<long double>});
  EXPECT_EQ(atan2_radians<Q2_29>(-p, z), Q2_29{-std::numbers::pi_v<long double> / 2});
  EXPECT_EQ(atan2_radians<Q1_30>(z, -p), Q1_30::max());  // pi does not fit Q1_30: saturates
}

// GIVEN random points WHEN mirroring them THEN the angle mirrors bit-exactly
TEST_F(Atan2Test, MirrorSymmetryIsExact) {
  test::RawSampler sample(5);
  for (int i = 0; i < 50000; ++i) {
    const Q16_15 y = Q16_15::from_raw(sample());
    const Q16_15 x = Q16_15::from_raw(sample());
    if (y.raw() == 0) continue;  // (0, x<0) is +pi on both sides by convention
    ASSERT_EQ(atan2(-y, x).raw(), 0U - atan2(y, x).raw());
    ASSERT_EQ(atan2_radians<Q2_29>(-y, x), -atan2_radians<Q2_29>(y, x));
    // Scaling both coordinates by 2 (when exact) must not change the angle: normalisation.
    if (std::abs(y.raw()) < (1 << 29) && std::abs(x.raw()) < (1 << 29)) {
      ASSERT_EQ(atan2(y + y, x + x), atan2(y, x));
    }
  }
}

// GIVEN the CORDIC table WHEN compared with atan(2^-i) THEN every entry is within 1e-18 rad
TEST_F(Atan2Test, TableMatchesArctangent) {
  for (std::size_t i = 0; i < detail::kAtanTable.size(); ++i) {
    const long double want = std::atan(std::ldexp(1.0L, -static_cast<int>(i)));
    EXPECT_LE(std::fabs(std::ldexp(static_cast<long double>(detail::kAtanTable[i]), -62) - want),
              1e-18L)
        << i;
  }
}

}  // namespace
}  // namespace ebike::fixed
