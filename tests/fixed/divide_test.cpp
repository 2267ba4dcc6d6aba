#include "ebike/fixed/divide.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ebike/fixed/math.hpp"
#include "fixed_test_util.hpp"

namespace ebike::fixed {
namespace {

using test::Int128;

class DivideTest : public ::testing::Test {
 protected:
  // Exact reference: round(A * 2^s / B) ties away from zero, saturated; B == 0 handled by rule.
  template <QFormat Out, int IA, int FA, int IB, int FB>
  static std::int32_t reference(Q<IA, FA> a, Q<IB, FB> b) {
    if (b.raw() == 0) return a.raw() == 0 ? 0 : (a.raw() > 0 ? test::kRawMax : -test::kRawMax);
    const int s = FB - FA + Out::frac_bits;
    Int128 num = a.raw();
    Int128 den = b.raw();
    if (s >= 0)
      num *= test::pow2(s);
    else
      den *= test::pow2(-s);
    if (den < 0) {
      num = -num;
      den = -den;
    }
    return test::saturate(test::round_div(num, den));
  }

  // Checks div<Out> on edge x edge and random pairs; returns the max error vs long double (LSB)
  // over the unsaturated results.
  template <QFormat Out, QFormat A, QFormat B>
  static long double check(int random_pairs, std::uint64_t seed) {
    long double max_err = 0.0L;
    auto one = [&](std::int32_t ra, std::int32_t rb) {
      const A a = A::from_raw(ra);
      const B b = B::from_raw(rb);
      const Out got = div<Out>(a, b);
      const std::int32_t want = reference<Out>(a, b);
      EXPECT_EQ(got.raw(), want) << "a=" << ra << " b=" << rb;
      if (rb != 0 && std::abs(want) != test::kRawMax) {
        max_err = std::max(max_err, test::lsb_error(got, test::to_ld(a) / test::to_ld(b)));
      }
    };
    const auto edges = test::edge_raws();
    for (auto ra : edges)
      for (auto rb : edges) one(ra, rb);
    test::RawSampler sample(seed);
    for (int i = 0; i < random_pairs; ++i) one(sample(), sample());
    return max_err;
  }
};

// GIVEN many format triples WHEN dividing edge and random pairs THEN the result is the exactly rounded, saturated quotient (<= 0.5 LSB vs long double)
TEST_F(DivideTest, MatchesExactRoundedQuotientAcrossFormats) {
  long double worst = 0.0L;
  worst = std::max(worst, check<Q8_23, Q8_23, Q8_23>(60000, 1));
  worst = std::max(worst, check<Q1_30, Q8_23, Q8_23>(30000, 2));
  worst = std::max(worst, check<Q16_15, Q1_30, Q0_31>(30000, 3));
  worst = std::max(worst, check<Q0_31, Q<31, 0>, Q<31, 0>>(30000, 4));  // shift 31
  worst = std::max(worst, check<Q0_31, Q<31, 0>, Q0_31>(30000, 5));     // shift 62: two-step path
  worst = std::max(worst, check<Q<31, 0>, Q0_31, Q<31, 0>>(30000, 6));  // shift -31
  worst = std::max(worst, check<Q2_29, Q16_15, Q8_23>(30000, 7));
  EXPECT_LE(worst, 0.5L + 1e-6L);
  RecordProperty("max_error_lsb", test::sci(worst));
}

// GIVEN quotients exactly halfway between two LSBs WHEN dividing THEN they round away from zero, symmetrically in sign
TEST_F(DivideTest, TiesRoundAwayFromZero) {
  const Q<31, 0> three = Q<31, 0>::from_int(3);
  const Q<31, 0> two = Q<31, 0>::from_int(2);
  EXPECT_EQ((div<Q<31, 0>>(three, two)).raw(), 2);  // 1.5 -> 2
  EXPECT_EQ((div<Q<31, 0>>(-three, two)).raw(), -2);
  EXPECT_EQ((div<Q<31, 0>>(three, -two)).raw(), -2);
  EXPECT_EQ((div<Q<31, 0>>(-three, -two)).raw(), 2);
  EXPECT_EQ((Q8_23::from_raw(3) / Q8_23{2.0L}).raw(), 2);  // 1.5 LSB -> 2 LSB
  EXPECT_EQ((Q8_23::from_raw(-3) / Q8_23{2.0L}).raw(), -2);
  EXPECT_EQ((Q8_23::from_raw(5) / Q8_23{4.0L}).raw(), 1);                // 1.25 LSB -> 1 LSB
  static_assert(div<Q8_23>(Q8_23{1.0L}, Q8_23{3.0L}).raw() == 2796203);  // 8388608/3 = 2796202.67
}

// GIVEN random pairs WHEN negating either operand THEN the quotient negates exactly
TEST_F(DivideTest, SignSymmetric) {
  test::RawSampler sample(11);
  for (int i = 0; i < 50000; ++i) {
    const Q8_23 a = Q8_23::from_raw(sample());
    const Q1_30 b = Q1_30::from_raw(sample());
    if (b.raw() == 0) continue;  // x / 0 follows the sign of x only
    const Q16_15 q = div<Q16_15>(a, b);
    ASSERT_EQ(div<Q16_15>(-a, b), -q);
    ASSERT_EQ(div<Q16_15>(a, -b), -q);
    ASSERT_EQ(div<Q16_15>(-a, -b), q);
  }
}

// GIVEN a zero divisor WHEN dividing THEN the result saturates with the sign of the dividend and 0/0 is 0
TEST_F(DivideTest, DivisionByZeroSaturatesWithSignOfDividend) {
  EXPECT_EQ(div<Q8_23>(Q8_23{1.0L}, Q8_23{}), Q8_23::max());
  EXPECT_EQ(div<Q8_23>(Q8_23::lsb(), Q1_30{}), Q8_23::max());
  EXPECT_EQ(div<Q8_23>(-Q8_23::lsb(), Q1_30{}), Q8_23::min());
  EXPECT_EQ(div<Q8_23>(Q8_23{}, Q8_23{}), Q8_23{});
  EXPECT_EQ(Q8_23{-3.0L} / Q8_23{}, Q8_23::min());
  EXPECT_EQ(Q8_23{} / Q8_23{}, Q8_23{});
  static_assert(div<Q1_30>(Q8_23{2.0L}, Q8_23{}) == Q1_30::max());
}

// GIVEN quotients beyond the output range WHEN dividing THEN they saturate and never wrap
TEST_F(DivideTest, SaturatesNeverWraps) {
  EXPECT_EQ(div<Q8_23>(Q8_23::max(), Q8_23::lsb()), Q8_23::max());
  EXPECT_EQ(div<Q8_23>(Q8_23::min(), Q8_23::lsb()), Q8_23::min());
  EXPECT_EQ(div<Q8_23>(Q8_23::max(), -Q8_23::lsb()), Q8_23::min());
  EXPECT_EQ(div<Q0_31>(Q8_23{1.0L}, Q8_23{1.0L}), Q0_31::max());
  EXPECT_EQ(div<Q0_31>(Q<31, 0>::max(), Q0_31::lsb()), Q0_31::max());  // 2^93 / 1 worth of shift
  EXPECT_EQ(Q8_23::max() / Q8_23{0.5L}, Q8_23::max());
  EXPECT_EQ(Q8_23::min() / Q8_23{0.5L}, Q8_23::min());
  // Largest quotient that still fits: max / 1 == max exactly.
  EXPECT_EQ(Q8_23::max() / Q8_23{1.0L}, Q8_23::max());
  EXPECT_EQ(div<Q8_23>(Q8_23::from_raw(1), Q8_23::max()).raw(), 0);  // 2^-54: rounds to 0
}

// GIVEN edge and random inputs WHEN taking reciprocal<Out> THEN it equals the exactly rounded 1/x, and 1/0 saturates to max
TEST_F(DivideTest, ReciprocalIsCorrectlyRounded) {
  auto check_one = [](auto x, auto out_tag) {
    using Out = decltype(out_tag);
    using In = decltype(x);
    const Out got = reciprocal<Out>(x);
    std::int32_t want = test::kRawMax;
    if (x.raw() != 0) {
      Int128 den = x.raw();
      Int128 num = test::pow2(In::frac_bits + Out::frac_bits);
      if (den < 0) {
        num = -num;
        den = -den;
      }
      want = test::saturate(test::round_div(num, den));
    }
    ASSERT_EQ(got.raw(), want) << x.raw();
  };
  test::RawSampler sample(21);
  for (auto r : test::edge_raws()) {
    check_one(Q8_23::from_raw(r), Q8_23{});
    check_one(Q0_31::from_raw(r), Q0_31{});
    check_one(Q0_31::from_raw(r), Q<31, 0>{});
  }
  for (int i = 0; i < 30000; ++i) {
    check_one(Q8_23::from_raw(sample()), Q16_15{});
    check_one(Q0_31::from_raw(sample()), Q0_31{});  // shift 62
    check_one(Q1_30::from_raw(sample()), Q8_23{});
  }
  EXPECT_EQ(reciprocal<Q8_23>(Q8_23{}), Q8_23::max());
  static_assert(reciprocal<Q8_23>(Q8_23{4.0L}) == Q8_23{0.25L});
  static_assert(reciprocal<Q8_23>(Q8_23{-0.5L}) == Q8_23{-2.0L});
}

}  // namespace
}  // namespace ebike::fixed
