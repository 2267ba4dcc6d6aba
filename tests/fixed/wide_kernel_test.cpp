// The two implementations of every wide.hpp kernel, the portable 32-bit-limb one and the one on
// the compiler's native 128-bit integer (where kHasNativeWide), must give bit-identical
// results: the fixed filters' equivalence tests and the cross builds rely on one arithmetic on
// every target. The limb path is also checked against the independent exact test::Int128.
// (This file must not name the native type: tests/cross/cross_tests.cmake drops on armhf any
// folder whose sources mention it.)
#include "ebike/fixed/wide.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "int128_test_util.hpp"

namespace ebike::fixed {
namespace {

using detail::U128;

class WideKernelTest : public ::testing::Test {
 protected:
  // Edge operands: 0, 1, the limb boundaries, the signed-magnitude limit 2^63 and all ones.
  static std::vector<std::uint64_t> edges() {
    return {0ULL,
            1ULL,
            2ULL,
            0x7FFFFFFFULL,
            0x80000000ULL,
            0xFFFFFFFFULL,
            0x100000000ULL,
            0x100000001ULL,
            0x7FFFFFFFFFFFFFFFULL,
            0x8000000000000000ULL,
            0x8000000000000001ULL,
            0xFFFFFFFF00000000ULL,
            0xFFFFFFFFFFFFFFFFULL};
  }
  // Random operands of every bit length (a uniform 64-bit word is almost always ~2^63).
  std::uint64_t random_word(std::uint64_t limit_bits = 64) {
    const auto bits = static_cast<int>(rng_() % (limit_bits + 1));
    if (bits == 0) return 0;
    const std::uint64_t w = rng_();
    return bits == 64 ? w
                      : (w & ((std::uint64_t{1} << bits) - 1)) | (std::uint64_t{1} << (bits - 1));
  }
  static test::Int128 exact(std::uint64_t a, std::uint64_t b) {
    return test::Int128::from_limbs(0, a) * test::Int128::from_limbs(0, b);  // mod 2^128: exact
  }
  std::mt19937_64 rng_{20261212};
};

// GIVEN edge and random 64-bit operands WHEN multiplied by the limb kernel THEN it equals the
// exact 128-bit product of test::Int128 (the reference the native path is compared against).
TEST_F(WideKernelTest, LimbProductIsExact) {
  std::vector<std::uint64_t> ops = edges();
  for (int i = 0; i < 200; ++i) ops.push_back(random_word());
  for (const std::uint64_t a : ops)
    for (const std::uint64_t b : ops) {
      const U128 p = detail::mul_wide_limbs(a, b);
      const test::Int128 e = exact(a, b);
      ASSERT_EQ(p.hi, e.hi()) << a << " * " << b;
      ASSERT_EQ(p.lo, e.lo()) << a << " * " << b;
    }
}

// GIVEN edge and random operands WHEN mul_wide (native where available) and mul_wide_limbs run
// THEN both halves are identical.
TEST_F(WideKernelTest, NativeProductEqualsLimbs) {
  if (!detail::kHasNativeWide) GTEST_SKIP() << "no native 128-bit integer: one implementation";
  std::vector<std::uint64_t> ops = edges();
  for (int i = 0; i < 300; ++i) ops.push_back(random_word());
  for (const std::uint64_t a : ops)
    for (const std::uint64_t b : ops) {
      const U128 n = detail::mul_wide(a, b);
      const U128 l = detail::mul_wide_limbs(a, b);
      ASSERT_EQ(n.hi, l.hi) << a << " * " << b;
      ASSERT_EQ(n.lo, l.lo) << a << " * " << b;
    }
}

// GIVEN 128-bit values below 2^127 and every shift 1..130 WHEN rounded and shifted by both
// paths THEN the results are identical; hand-derived cases pin the rounding (ties up).
TEST_F(WideKernelTest, NativeShiftRoundEqualsLimbs) {
  // 5 / 2 = 2.5 -> 3; 4 / 8 = 0.5 -> 1; 3 / 8 -> 0; 2^64 / 2^64 = 1; (2^127 - 1) / 2^127 -> 1.
  EXPECT_EQ(detail::shr_round_limbs(U128{0, 5}, 1), 3U);
  EXPECT_EQ(detail::shr_round_limbs(U128{0, 4}, 3), 1U);
  EXPECT_EQ(detail::shr_round_limbs(U128{0, 3}, 3), 0U);
  EXPECT_EQ(detail::shr_round_limbs(U128{1, 0}, 64), 1U);
  EXPECT_EQ(detail::shr_round_limbs(U128{0x7FFFFFFFFFFFFFFFULL, ~0ULL}, 127), 1U);
  EXPECT_EQ(detail::shr_round_limbs(U128{0x7FFFFFFFFFFFFFFFULL, ~0ULL}, 128), 0U);
  if (!detail::kHasNativeWide) GTEST_SKIP() << "no native 128-bit integer: one implementation";
  for (int i = 0; i < 4000; ++i) {
    const U128 p{random_word(63), random_word()};
    for (int r = 1; r <= 130; ++r)
      ASSERT_EQ(detail::shr_round(p, r), detail::shr_round_limbs(p, r))
          << p.hi << ":" << p.lo << " >> " << r;
  }
}

// GIVEN magnitudes up to 2^63 (edges, random bit lengths) and shifts from -70 to 130 WHEN the
// rounded, saturated product runs on both paths THEN the results are identical; hand-derived
// cases pin the rounding, the left shift and the saturation to 2^63 - 1.
TEST_F(WideKernelTest, NativeMulShiftEqualsLimbs) {
  constexpr std::uint64_t kMax = 0x7FFFFFFFFFFFFFFFULL;
  EXPECT_EQ(detail::mul_shift_mag_limbs(3, 5, 1), 8U);                         // 7.5 -> 8
  EXPECT_EQ(detail::mul_shift_mag_limbs(3, 5, 2), 4U);                         // 3.75 -> 4
  EXPECT_EQ(detail::mul_shift_mag_limbs(3, 5, -2), 60U);                       // exact left shift
  EXPECT_EQ(detail::mul_shift_mag_limbs(std::uint64_t{1} << 62, 4, 0), kMax);  // 2^64
  EXPECT_EQ(detail::mul_shift_mag_limbs(0, 5, -100), 0U);  // zero never saturates
  EXPECT_EQ(detail::mul_shift_mag_limbs(std::uint64_t{1} << 63, std::uint64_t{1} << 63, 126), 1U);
  EXPECT_EQ(detail::mul_shift_mag_limbs(std::uint64_t{1} << 63, std::uint64_t{1} << 63, 127), 0U);
  if (!detail::kHasNativeWide) GTEST_SKIP() << "no native 128-bit integer: one implementation";
  std::vector<std::uint64_t> ops;
  for (const std::uint64_t e : edges())
    if (e <= (std::uint64_t{1} << 63)) ops.push_back(e);
  for (int i = 0; i < 60; ++i) ops.push_back(random_word(63));
  for (const std::uint64_t a : ops)
    for (const std::uint64_t b : ops)
      for (int shift = -70; shift <= 130; ++shift)
        ASSERT_EQ(detail::mul_shift_mag(a, b, shift), detail::mul_shift_mag_limbs(a, b, shift))
            << a << " * " << b << " >> " << shift;
}

}  // namespace
}  // namespace ebike::fixed
