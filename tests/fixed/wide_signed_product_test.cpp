// wide.hpp mul_shift_signed<k>: the signed product rounded and saturated in one signed
// 64 x 64 -> 128-bit multiply on the native targets. It must equal, bit for bit, the sign-
// magnitude form the fixed filters used before it (sign(a b) times mul_shift_mag_limbs(|a|,
// |b|, k), the portable kernel that WideKernelTest checks against an exact 128-bit reference),
// for every operand: the EKF's x86-64 prediction uses it and must stay bit-identical to the
// budgeted targets, which keep the sign-magnitude form. (No native type named here:
// tests/cross/cross_tests.cmake drops on armhf any folder whose sources mention it.)
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

#include "ebike/fixed/wide.hpp"

namespace ebike::fixed {
namespace {

constexpr std::int64_t kMax = 0x7FFFFFFFFFFFFFFFLL;
constexpr std::int64_t kMin = -kMax - 1;

class WideSignedProductTest : public ::testing::Test {
 protected:
  // The sign-magnitude reference (the portable limb kernel on the magnitudes).
  template <int kShift>
  static std::int64_t reference(std::int64_t a, std::int64_t b) {
    const std::uint64_t ua =
        a < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(a) : static_cast<std::uint64_t>(a);
    const std::uint64_t ub =
        b < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(b) : static_cast<std::uint64_t>(b);
    const auto r = static_cast<std::int64_t>(detail::mul_shift_mag_limbs(ua, ub, kShift));
    return (a < 0) != (b < 0) ? -r : r;
  }
  // Signed edge operands: zero, units, the 32-bit limb and rounding boundaries, the range ends.
  static std::vector<std::int64_t> edges() {
    std::vector<std::int64_t> e;
    for (const std::int64_t v :
         {std::int64_t{1}, std::int64_t{2}, std::int64_t{3}, std::int64_t{0x7FFFFFFF},
          std::int64_t{0x80000000}, std::int64_t{0xFFFFFFFF}, std::int64_t{0x100000000},
          std::int64_t{0x100000001}, std::int64_t{0x180000000}, std::int64_t{1} << 62,
          (std::int64_t{1} << 62) + 1, kMax - 1, kMax}) {
      e.push_back(v);
      e.push_back(-v);
    }
    e.push_back(0);
    e.push_back(kMin);
    return e;
  }
  // Random signed operands of every bit length.
  std::int64_t random_word() {
    const auto bits = static_cast<int>(rng_() % 64);  // magnitude below 2^bits
    const std::uint64_t w = rng_();
    const std::uint64_t mag = bits == 0 ? 0 : (w & ((std::uint64_t{1} << bits) - 1));
    return (rng_() & 1U) != 0 ? -static_cast<std::int64_t>(mag) : static_cast<std::int64_t>(mag);
  }
  template <int kShift>
  void check_all(const std::vector<std::int64_t>& ops) {
    for (const std::int64_t a : ops)
      for (const std::int64_t b : ops)
        ASSERT_EQ(detail::mul_shift_signed<kShift>(a, b), reference<kShift>(a, b))
            << "a=" << a << " b=" << b << " shift=" << kShift;
  }
  std::mt19937_64 rng_{20261212};
};

// GIVEN the edge operands and random ones of every bit length and sign WHEN multiplied with
// each shift the filters use (1 .. 64: Q31.32 32, the phase slope 33, the angle conversions 60
// and 63) THEN every result equals the sign-magnitude reference bit for bit, saturation and
// the rounding of ties included.
TEST_F(WideSignedProductTest, EqualsTheSignMagnitudeForm) {
  std::vector<std::int64_t> ops = edges();
  for (int i = 0; i < 300; ++i) ops.push_back(random_word());
  check_all<1>(ops);
  check_all<31>(ops);
  check_all<32>(ops);
  check_all<33>(ops);
  check_all<60>(ops);
  check_all<63>(ops);
  check_all<64>(ops);
}

// GIVEN products whose exact value is known (Q31.32: 2^32 is one) WHEN rounded by the
// kernel THEN ties go away from zero on both signs, the range ends saturate symmetrically to
// +-(2^63 - 1), and a zero operand gives zero even against -2^63.
TEST_F(WideSignedProductTest, RoundsTiesAwayFromZeroAndSaturatesSymmetrically) {
  constexpr std::int64_t kOne = std::int64_t{1} << 32;
  EXPECT_EQ(detail::mul_shift_signed<32>(kOne, kOne), kOne);
  EXPECT_EQ(detail::mul_shift_signed<32>(-kOne, kOne), -kOne);
  EXPECT_EQ(detail::mul_shift_signed<32>(1, std::int64_t{1} << 31), 1);         // +0.5 -> 1
  EXPECT_EQ(detail::mul_shift_signed<32>(-1, std::int64_t{1} << 31), -1);       // -0.5 -> -1
  EXPECT_EQ(detail::mul_shift_signed<32>(3, std::int64_t{1} << 31), 2);         // +1.5 -> 2
  EXPECT_EQ(detail::mul_shift_signed<32>(-3, std::int64_t{1} << 31), -2);       // -1.5 -> -2
  EXPECT_EQ(detail::mul_shift_signed<32>(1, (std::int64_t{1} << 31) - 1), 0);   // below half
  EXPECT_EQ(detail::mul_shift_signed<32>(-1, (std::int64_t{1} << 31) - 1), 0);  // -0 stays 0
  EXPECT_EQ(detail::mul_shift_signed<32>(kMax, kMax), kMax);
  EXPECT_EQ(detail::mul_shift_signed<32>(-kMax, kMax), -kMax);
  EXPECT_EQ(detail::mul_shift_signed<32>(kMin, kMin), kMax);
  EXPECT_EQ(detail::mul_shift_signed<32>(kMin, kOne), -kMax);  // -2^63 is outside the range
  EXPECT_EQ(detail::mul_shift_signed<32>(kMin, -kOne), kMax);
  EXPECT_EQ(detail::mul_shift_signed<32>(kMin, 0), 0);
  EXPECT_EQ(detail::mul_shift_signed<32>(0, kMin), 0);
  EXPECT_EQ(detail::mul_shift_signed<64>(kMin, kMin), std::int64_t{1} << 62);  // exact
}

}  // namespace
}  // namespace ebike::fixed
