#include "ebike/fixed/q.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>

#include "fixed_test_util.hpp"

namespace ebike::fixed {
namespace {

using test::Int128;

class QTest : public ::testing::Test {
 protected:
  // Exact reference of mul<Out>: round(A * B / 2^(FA + FB - F_out)) ties away, saturated.
  template <QFormat Out, int IA, int FA, int IB, int FB>
  static std::int32_t mul_reference(Q<IA, FA> a, Q<IB, FB> b) {
    const int s = FA + FB - Out::frac_bits;
    const Int128 p = Int128{a.raw()} * b.raw();
    return test::saturate(s >= 0 ? test::round_div(p, test::pow2(s)) : p * test::pow2(-s));
  }
  template <QFormat Out, QFormat A, QFormat B>
  static long double check_mul(int random_pairs, std::uint64_t seed) {
    long double worst = 0.0L;
    auto one = [&](std::int32_t ra, std::int32_t rb) {
      const A a = A::from_raw(ra);
      const B b = B::from_raw(rb);
      const Out got = mul<Out>(a, b);
      const std::int32_t want = mul_reference<Out>(a, b);
      if (got.raw() != want)
        ADD_FAILURE() << "a=" << ra << " b=" << rb << " got " << got.raw() << " want " << want;
      if (std::abs(want) != test::kRawMax) {
        worst = std::max(worst, test::lsb_error(got, test::to_ld(a) * test::to_ld(b)));
      }
    };
    const auto edges = test::edge_raws();
    for (auto ra : edges)
      for (auto rb : edges) one(ra, rb);
    test::RawSampler sample(seed);
    for (int i = 0; i < random_pairs; ++i) one(sample(), sample());
    return worst;
  }
};

// GIVEN edge and random pairs in several format triples WHEN multiplying THEN the product is the exactly rounded one (<= 0.5 LSB vs long double)
TEST_F(QTest, MultiplyWithinHalfLsbAcrossFormats) {
  long double worst = 0.0L;
  worst = std::max(worst, check_mul<Q8_23, Q8_23, Q8_23>(60000, 1));
  worst = std::max(worst, check_mul<Q1_30, Q1_30, Q1_30>(40000, 2));
  worst = std::max(worst, check_mul<Q8_23, Q8_23, Q1_30>(40000, 3));
  worst = std::max(worst, check_mul<Q16_15, Q0_31, Q8_23>(40000, 4));
  worst = std::max(worst, check_mul<Q0_31, Q0_31, Q0_31>(40000, 5));        // shift 31
  worst = std::max(worst, check_mul<Q0_31, Q<31, 0>, Q<31, 0>>(20000, 6));  // left shift 31
  worst = std::max(worst, check_mul<Q<31, 0>, Q0_31, Q0_31>(20000, 7));     // shift 62
  EXPECT_LE(worst, 0.5L);
  RecordProperty("max_error_lsb", test::sci(worst));
  // The same-format operator* is mul<Q>.
  test::RawSampler sample(8);
  for (int i = 0; i < 20000; ++i) {
    const Q8_23 a = Q8_23::from_raw(sample());
    const Q8_23 b = Q8_23::from_raw(sample());
    ASSERT_EQ(a * b, mul<Q8_23>(a, b));
  }
}

// GIVEN random pairs including exact half-LSB ties WHEN negating an operand THEN the product negates exactly
TEST_F(QTest, MultiplySignSymmetricIncludingTies) {
  test::RawSampler sample(12);
  std::mt19937_64 engine(13);
  int ties = 0;
  for (int i = 0; i < 100000; ++i) {
    Q8_23 a = Q8_23::from_raw(sample());
    Q8_23 b = Q8_23::from_raw(sample());
    if (i % 2 == 0) {
      // a = 2^j * odd, b = 2^(22-j) * odd: the product is odd * 2^22, exactly half an LSB.
      const int j = static_cast<int>(engine() % 23);
      const auto oa = static_cast<std::int32_t>((engine() % (std::uint64_t{1} << (30 - j))) | 1U);
      const auto ob = static_cast<std::int32_t>((engine() % (std::uint64_t{1} << (8 + j))) | 1U);
      a = Q8_23::from_raw(std::int64_t{oa} << j);
      b = Q8_23::from_raw(std::int64_t{ob} << (22 - j));
      const Int128 p = Int128{a.raw()} * b.raw();
      if (p % (Int128{1} << 23) == (Int128{1} << 22)) ++ties;
    }
    const Q8_23 p = a * b;
    ASSERT_EQ((-a) * b, -p);
    ASSERT_EQ(a * (-b), -p);
    ASSERT_EQ((-a) * (-b), p);
    ASSERT_EQ(mul<Q1_30>(-a, b), -mul<Q1_30>(a, b));
  }
  EXPECT_GT(ties, 40000);  // the tie generator really produced ties
  // A tie by hand: 1.5 LSB -> 2 LSB, -1.5 LSB -> -2 LSB.
  EXPECT_EQ((Q8_23::from_raw(3) * Q8_23{0.5L}).raw(), 2);
  EXPECT_EQ((Q8_23::from_raw(-3) * Q8_23{0.5L}).raw(), -2);
  EXPECT_EQ((Q8_23::from_raw(5) * Q8_23{0.25L}).raw(), 1);  // 1.25 -> 1
}

// GIVEN extreme operands WHEN adding, subtracting, multiplying, casting or dividing THEN results saturate to the symmetric range and never wrap
TEST_F(QTest, SaturationNeverWraps) {
  const Q8_23 mx = Q8_23::max();
  const Q8_23 mn = Q8_23::min();
  EXPECT_EQ(mx.raw(), 2147483647);
  EXPECT_EQ(mn.raw(), -2147483647);
  EXPECT_EQ(mx + mx, mx);
  EXPECT_EQ(mx + Q8_23::lsb(), mx);
  EXPECT_EQ(mn + mn, mn);
  EXPECT_EQ(mn - Q8_23::lsb(), mn);
  EXPECT_EQ(mx - mn, mx);
  EXPECT_EQ(mn - mx, mn);
  EXPECT_EQ(mx * mx, mx);
  EXPECT_EQ(mn * mx, mn);
  EXPECT_EQ(mn * mn, mx);
  EXPECT_EQ(-mn, mx);
  EXPECT_EQ(mx / Q8_23::lsb(), mx);
  EXPECT_EQ(mn / Q8_23::lsb(), mn);
  EXPECT_EQ(q_cast<Q1_30>(mx), Q1_30::max());
  EXPECT_EQ(q_cast<Q1_30>(mn), Q1_30::min());
  EXPECT_EQ(q_cast<Q0_31>(Q8_23{1.0L}), Q0_31::max());
  EXPECT_EQ(q_cast<Q0_31>(Q8_23{-1.0L}), Q0_31::min());
  EXPECT_EQ((mul<Q0_31>(mx, mx)), Q0_31::max());
  EXPECT_EQ((mul<Q0_31>(mn, mx)), Q0_31::min());
  Q8_23 acc = mx;
  acc += mx;
  acc *= Q8_23{2.0L};
  EXPECT_EQ(acc, mx);
  acc = mn;
  acc -= mx;
  EXPECT_EQ(acc, mn);
  EXPECT_EQ(Q8_23::from_raw(std::int64_t{1} << 40), mx);
  EXPECT_EQ(Q8_23::from_raw(-(std::int64_t{1} << 40)), mn);
  EXPECT_EQ(Q8_23::from_raw(std::numeric_limits<std::int64_t>::min()), mn);
  EXPECT_EQ(Q8_23::from_raw(-2147483648LL), mn);  // the asymmetric word is never produced
  static_assert(Q8_23::max() + Q8_23::max() == Q8_23::max());
  static_assert(Q8_23::min() * Q8_23{2.0L} == Q8_23::min());
  // Random sums against the exact saturated sum.
  test::RawSampler sample(14);
  for (int i = 0; i < 50000; ++i) {
    const auto a = Q16_15::from_raw(sample());
    const auto b = Q16_15::from_raw(sample());
    ASSERT_EQ((a + b).raw(), test::saturate(Int128{a.raw()} + b.raw()));
    ASSERT_EQ((a - b).raw(), test::saturate(Int128{a.raw()} - b.raw()));
  }
}

// GIVEN literals at and around half-LSB points WHEN evaluated at compile time THEN they round to nearest, ties away from zero
TEST_F(QTest, LiteralsRoundToNearestAtCompileTime) {
  constexpr long double lsb = 1.0L / 8388608.0L;  // 2^-23
  static_assert(Q8_23{1.5L}.raw() == 3 << 22);
  static_assert(Q8_23{0.5L * lsb}.raw() == 1);
  static_assert(Q8_23{-0.5L * lsb}.raw() == -1);
  static_assert(Q8_23{0.49L * lsb}.raw() == 0);
  static_assert(Q8_23{1.5L * lsb}.raw() == 2);
  static_assert(Q8_23{-2.5L * lsb}.raw() == -3);
  static_assert(Q8_23{2.4999L * lsb}.raw() == 2);
  static_assert(Q8_23{255.9999999L}.raw() == 2147483647);  // within half an LSB of max
  static_assert(Q8_23{-255.9999999L}.raw() == -2147483647);
  static_assert(Q1_30{1.0L}.raw() == 1 << 30);
  static_assert(Q0_31{-0.5L}.raw() == -(1 << 30));
  static_assert(Q<31, 0>{2.5L}.raw() == 3);
  static_assert(Q<31, 0>{-2.5L}.raw() == -3);
  static_assert(Q<31, 0>{2147483647.4L}.raw() == 2147483647);
  // The same literals checked at run time against llround of the scaled value.
  struct Case {
    Q8_23 q;
    long double v;
  };
  constexpr std::array<Case, 7> cases{{{Q8_23{0.1L}, 0.1L},
                                       {Q8_23{-0.1L}, -0.1L},
                                       {Q8_23{3.14159265358979L}, 3.14159265358979L},
                                       {Q8_23{-100.123456789L}, -100.123456789L},
                                       {Q8_23{1e-7L}, 1e-7L},
                                       {Q8_23{0.5L * lsb}, 0.5L * lsb},
                                       {Q8_23{-7.5L * lsb}, -7.5L * lsb}}};
  for (const auto& c : cases) {
    EXPECT_EQ(c.q.raw(), std::llround(std::ldexp(c.v, 23)))
        << static_cast<double>(c.v);  // llround: ties away
    EXPECT_LE(test::lsb_error(c.q, c.v), 0.5L);
  }
}

// GIVEN edge and random values WHEN converting with q_cast THEN the result is rounded to nearest (ties away) and saturated
TEST_F(QTest, QCastRoundsToNearest) {
  auto ref = [](std::int32_t raw, int shift) {  // raw / 2^shift (shift may be negative)
    return test::saturate(shift >= 0 ? test::round_div(raw, test::pow2(shift))
                                     : Int128{raw} * test::pow2(-shift));
  };
  test::RawSampler sample(15);
  auto one = [&](std::int32_t r) {
    ASSERT_EQ(q_cast<Q8_23>(Q1_30::from_raw(r)).raw(), ref(r, 7));
    ASSERT_EQ(q_cast<Q1_30>(Q8_23::from_raw(r)).raw(), ref(r, -7));
    ASSERT_EQ((q_cast<Q<31, 0>>(Q0_31::from_raw(r)).raw()), ref(r, 31));
    ASSERT_EQ(q_cast<Q16_15>(Q0_31::from_raw(r)).raw(), ref(r, 16));
    ASSERT_EQ((q_cast<Q0_31>(Q<31, 0>::from_raw(r)).raw()), ref(r, -31));
    ASSERT_EQ(q_cast<Q8_23>(Q8_23::from_raw(r)).raw(), r);
  };
  for (auto r : test::edge_raws()) one(r);
  for (int i = 0; i < 50000; ++i) one(sample());
  // Ties: 0.5 LSB of the target rounds away from zero on both signs.
  EXPECT_EQ(q_cast<Q8_23>(Q1_30::from_raw(64)).raw(), 1);
  EXPECT_EQ(q_cast<Q8_23>(Q1_30::from_raw(-64)).raw(), -1);
  EXPECT_EQ(q_cast<Q8_23>(Q1_30::from_raw(63)).raw(), 0);
  EXPECT_EQ(q_cast<Q8_23>(Q1_30::from_raw(192)).raw(), 2);  // 1.5 -> 2
  EXPECT_EQ(q_cast<Q8_23>(Q1_30::from_raw(-192)).raw(), -2);
}

// GIVEN integers inside and beyond a format's range WHEN using from_int THEN in-range values are exact and the rest saturate
TEST_F(QTest, FromIntSaturates) {
  EXPECT_EQ(Q8_23::from_int(255).raw(), 255 << 23);
  EXPECT_EQ(Q8_23::from_int(-255).raw(), -(255 << 23));
  EXPECT_EQ(Q8_23::from_int(256), Q8_23::max());
  EXPECT_EQ(Q8_23::from_int(-256), Q8_23::min());
  EXPECT_EQ(Q8_23::from_int(std::numeric_limits<std::int64_t>::max()), Q8_23::max());
  EXPECT_EQ(Q8_23::from_int(std::numeric_limits<std::int64_t>::min()), Q8_23::min());
  EXPECT_EQ(Q0_31::from_int(1), Q0_31::max());
  EXPECT_EQ(Q0_31::from_int(-1), Q0_31::min());
  EXPECT_EQ(Q0_31::from_int(0).raw(), 0);
  EXPECT_EQ(Q1_30::from_int(1).raw(), 1 << 30);
  EXPECT_EQ(Q1_30::from_int(2), Q1_30::max());
  EXPECT_EQ((Q<31, 0>::from_int(2147483647)).raw(), 2147483647);
  EXPECT_EQ((Q<31, 0>::from_int(2147483648LL)).raw(), 2147483647);
  static_assert(Q16_15::from_int(-65536) == Q16_15::min());
  static_assert(Q16_15::one().raw() == 1 << 15);
}

// GIVEN values WHEN using abs/min/max/clamp and comparisons THEN they follow the raw order and abs never overflows
TEST_F(QTest, HelpersAndOrdering) {
  const Q8_23 a{-2.5L};
  const Q8_23 b{1.25L};
  EXPECT_EQ(abs(a), Q8_23{2.5L});
  EXPECT_EQ(abs(Q8_23::min()), Q8_23::max());
  EXPECT_EQ(min(a, b), a);
  EXPECT_EQ(max(a, b), b);
  EXPECT_EQ(clamp(Q8_23{3.0L}, a, b), b);
  EXPECT_EQ(clamp(Q8_23{-3.0L}, a, b), a);
  EXPECT_EQ(clamp(Q8_23{0.5L}, a, b), Q8_23{0.5L});
  EXPECT_LT(a, b);
  EXPECT_NE(a, b);
  EXPECT_EQ(Q8_23{}.raw(), 0);
  EXPECT_DOUBLE_EQ(Q8_23{-2.5L}.to_double(), -2.5);
}

}  // namespace
}  // namespace ebike::fixed
