#include "ebike/fixed/sqrt.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "fixed_test_util.hpp"

namespace ebike::fixed {
namespace {

using test::Int128;

class SqrtTest : public ::testing::Test {
 protected:
  // Exact reference: the largest m >= 0 with (m - 1/2)^2 <= raw * 2^e (ties up), saturated.
  static std::int32_t reference(std::int32_t raw, int e) {
    if (raw <= 0) return 0;
    const Int128 lhs_scale = e < 0 ? test::pow2(-e) : 1;  // multiplies (2m - 1)^2
    const Int128 rhs = 4 * Int128{raw} * (e > 0 ? test::pow2(e) : 1);
    auto ok = [&](Int128 m) { return (2 * m - 1) * (2 * m - 1) * lhs_scale <= rhs; };
    auto m =
        static_cast<Int128>(std::llround(std::sqrt(std::ldexp(static_cast<long double>(raw), e))));
    while (m > 0 && !ok(m)) --m;
    while (ok(m + 1)) ++m;
    return test::saturate(m);
  }
  template <QFormat Out, int I, int F>
  void check(Q<I, F> x) {
    const Out got = sqrt<Out>(x);
    const std::int32_t want = reference(x.raw(), 2 * Out::frac_bits - F);
    if (got.raw() != want) {
      if (++reported_ <= 10)
        ADD_FAILURE() << "raw " << x.raw() << " -> " << got.raw() << " want " << want;
    } else if (x.raw() > 0 && want != test::kRawMax) {
      worst_ = std::max(worst_, test::lsb_error(got, std::sqrt(test::to_ld(x))));
    }
  }
  void TearDown() override {
    EXPECT_EQ(reported_, 0) << "results differing from the exact rounded root";
  }
  long double worst_ = 0.0L;
  int reported_ = 0;
};

// GIVEN every raw value in [0, 2^20] WHEN taking sqrt in several formats THEN the result is correctly rounded
TEST_F(SqrtTest, ExhaustiveSmallRange) {
  for (std::int32_t r = 0; r <= (1 << 20); ++r) {
    check<Q16_15>(Q16_15::from_raw(r));
    check<Q8_23>(Q<31, 0>::from_raw(r));  // e = 46: radicand shifted far left
  }
  EXPECT_LE(worst_, 0.5L);
  RecordProperty("max_error_lsb", test::sci(worst_));
}

// GIVEN random values across the range WHEN taking sqrt for several format pairs (odd/even/negative scale) THEN the result is correctly rounded
TEST_F(SqrtTest, RandomAcrossFormats) {
  test::RawSampler sample(9);
  for (int i = 0; i < 40000; ++i) {
    const std::int32_t r = std::abs(sample());
    check<Q8_23>(Q8_23::from_raw(r));
    check<Q1_30>(Q1_30::from_raw(r));
    check<Q0_31>(Q0_31::from_raw(r));
    check<Q16_15>(Q0_31::from_raw(r));     // e = -1
    check<Q<31, 0>>(Q0_31::from_raw(r));   // e = -31
    check<Q<31, 0>>(Q16_15::from_raw(r));  // e = -15: ties possible
    check<Q0_31>(Q<31, 0>::from_raw(r));   // e = 62: saturates above 1
    check<Q2_29>(Q8_23::from_raw(r));
  }
  EXPECT_LE(worst_, 0.5L);
}

// GIVEN perfect squares and their neighbours WHEN taking sqrt THEN exact roots are exact and neighbours round correctly
TEST_F(SqrtTest, PerfectSquaresAndNeighbours) {
  // Q<31,0> -> Q<31,0> (e = 0): the radicand is the raw value itself.
  for (std::int64_t s = 1; s * s <= test::kRawMax; s += 37) {
    for (std::int64_t d : {-1, 0, 1}) {
      const std::int64_t v = s * s + d;
      if (v > 0 && v <= test::kRawMax) check<Q<31, 0>>(Q<31, 0>::from_raw(v));
    }
    EXPECT_EQ(sqrt(Q<31, 0>::from_raw(s * s)).raw(), s);
  }
  // (s + 1/2)^2 = s^2 + s + 1/4: s^2 + s rounds down, s^2 + s + 1 rounds up.
  EXPECT_EQ(sqrt(Q<31, 0>::from_int(12)).raw(), 3);
  EXPECT_EQ(sqrt(Q<31, 0>::from_int(13)).raw(), 4);
  static_assert(sqrt(Q8_23{4.0L}) == Q8_23{2.0L});
  static_assert(sqrt(Q8_23{0.25L}) == Q8_23{0.5L});
  static_assert(sqrt<Q1_30>(Q8_23{2.25L}) == Q1_30{1.5L});
  EXPECT_LE(worst_, 0.5L);
}

// GIVEN zero, negative values and out-of-range roots WHEN taking sqrt THEN 0, 0 and saturation result
TEST_F(SqrtTest, NegativeZeroAndSaturation) {
  static_assert(sqrt(Q8_23{}).raw() == 0);
  static_assert(sqrt(Q8_23{-1.0L}).raw() == 0);
  EXPECT_EQ(sqrt(Q8_23::min()).raw(), 0);
  EXPECT_EQ(sqrt(-Q8_23::lsb()).raw(), 0);
  EXPECT_EQ(sqrt<Q0_31>(Q8_23{4.0L}), Q0_31::max());
  EXPECT_EQ(sqrt<Q0_31>(Q<31, 0>::max()), Q0_31::max());
  EXPECT_EQ(sqrt(Q8_23::max()).raw(), reference(test::kRawMax, 23));
  EXPECT_EQ(sqrt(Q0_31::max()).raw(), reference(test::kRawMax, 31));
  EXPECT_EQ(sqrt(Q0_31::lsb()).raw(), 46341);  // sqrt(2^-31) * 2^31 = 46340.95
}

}  // namespace
}  // namespace ebike::fixed
