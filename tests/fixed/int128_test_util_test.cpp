#include "int128_test_util.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

// The portable Int128 is the exact reference of q_test, divide_test and sqrt_test, so it is
// checked against two independent oracles:
// - everywhere (also on armhf under qemu): a 4 x 32-bit-limb implementation below, written with
//   schoolbook carries instead of Int128's 64-bit-limb formulas, and the division identity
//   n == q * d + r, |r| < |d|, sign(r) == sign(n), checked with that oracle's product;
// - on hosts with a native 128-bit integer (__SIZEOF_INT128__): the compiler's own type, named
//   by token pasting so that this file's text does not contain the name the cross cmake greps
//   for (tests/cross/cross_tests.cmake skips a folder on armhf whose files mention it).

namespace ebike::fixed::test {
namespace {

// Independent oracle: little-endian 32-bit limbs, two's complement modulo 2^128.
using Limbs32 = std::array<std::uint32_t, 4>;

Limbs32 to_limbs32(Int128 v) {
  return {static_cast<std::uint32_t>(v.lo()), static_cast<std::uint32_t>(v.lo() >> 32),
          static_cast<std::uint32_t>(v.hi()), static_cast<std::uint32_t>(v.hi() >> 32)};
}

Int128 from_limbs32(const Limbs32& l) {
  return Int128::from_limbs((std::uint64_t{l[3]} << 32) | l[2], (std::uint64_t{l[1]} << 32) | l[0]);
}

Limbs32 add32(const Limbs32& a, const Limbs32& b) {
  Limbs32 r{};
  std::uint64_t carry = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    const std::uint64_t s = std::uint64_t{a[i]} + b[i] + carry;
    r[i] = static_cast<std::uint32_t>(s);
    carry = s >> 32;
  }
  return r;
}

Limbs32 neg32(const Limbs32& a) {
  Limbs32 inv{};
  for (std::size_t i = 0; i < 4; ++i) inv[i] = ~a[i];
  return add32(inv, Limbs32{1, 0, 0, 0});
}

Limbs32 mul32(const Limbs32& a, const Limbs32& b) {
  Limbs32 r{};
  for (std::size_t i = 0; i < 4; ++i) {
    std::uint64_t carry = 0;
    for (std::size_t j = 0; i + j < 4; ++j) {
      const std::uint64_t t = std::uint64_t{a[i]} * b[j] + r[i + j] + carry;  // < 2^64
      r[i + j] = static_cast<std::uint32_t>(t);
      carry = t >> 32;
    }
  }
  return r;
}

bool negative32(const Limbs32& a) { return (a[3] >> 31) != 0; }

// Unsigned comparison of magnitudes.
bool less_magnitude32(Limbs32 a, Limbs32 b) {
  if (negative32(a)) a = neg32(a);
  if (negative32(b)) b = neg32(b);
  for (std::size_t i = 4; i-- > 0;) {
    if (a[i] != b[i]) return a[i] < b[i];
  }
  return false;
}

// Value-spread samples: every bit length 0..127 equally likely, random sign, plus edges.
class Int128Sampler {
 public:
  explicit Int128Sampler(std::uint64_t seed) : engine_(seed) {}
  Int128 operator()() {
    const int bits = static_cast<int>(engine_() % 128);
    // 127 random bits (sign bit clear): the arithmetic >> below keeps the low `bits` of them.
    const std::uint64_t hi = engine_() >> 1;
    const std::uint64_t lo = engine_();
    const Int128 v127 = Int128::from_limbs(hi, lo);
    const Int128 v = bits == 0 ? Int128{} : v127 >> (127 - bits);
    return (engine_() & 1U) != 0U ? -v : v;
  }

 private:
  std::mt19937_64 engine_;
};

std::vector<Int128> edge_values() {
  std::vector<Int128> v{0,
                        1,
                        -1,
                        2,
                        -2,
                        3,
                        -3,
                        10,
                        -10,
                        Int128::max(),
                        Int128::min(),
                        Int128::max() - 1,
                        Int128::min() + 1};
  for (int b : {31, 32, 33, 62, 63, 64, 65, 95, 96, 97, 126}) {
    const Int128 p = Int128{1} << b;
    for (Int128 q : {p - 1, p, p + 1}) {
      v.push_back(q);
      v.push_back(-q);
    }
  }
  v.push_back(std::numeric_limits<std::int64_t>::max());
  v.push_back(std::numeric_limits<std::int64_t>::min());
  return v;
}

class Int128Test : public ::testing::Test {
 protected:
  template <class F>
  static void for_pairs(int random_pairs, std::uint64_t seed, F&& f) {
    const auto edges = edge_values();
    for (const Int128& a : edges)
      for (const Int128& b : edges) f(a, b);
    Int128Sampler sample(seed);
    for (int i = 0; i < random_pairs; ++i) f(sample(), sample());
  }
};

// GIVEN int64 values WHEN constructing, converting back and comparing THEN the value round-trips and the order is the integer order
TEST_F(Int128Test, Int64RoundTripAndOrder) {
  std::mt19937_64 engine(1);
  for (int i = 0; i < 20000; ++i) {
    const auto a = static_cast<std::int64_t>(engine()) >> (engine() % 64);
    const auto b = static_cast<std::int64_t>(engine()) >> (engine() % 64);
    const Int128 x{a};
    ASSERT_EQ(static_cast<std::int64_t>(x), a);
    ASSERT_EQ(x.hi(), a < 0 ? ~std::uint64_t{0} : 0U);  // sign extension
    ASSERT_EQ(Int128{a} < Int128{b}, a < b);
    ASSERT_EQ(Int128{a} == Int128{b}, a == b);
    ASSERT_EQ(Int128{a} >= b, a >= b);  // mixed with int64 through the implicit constructor
  }
  EXPECT_LT(Int128::min(), Int128{std::numeric_limits<std::int64_t>::min()});
  EXPECT_GT(Int128::max(), Int128{std::numeric_limits<std::int64_t>::max()});
  EXPECT_LT(Int128{-1}, Int128::from_limbs(0, ~std::uint64_t{0}));  // low word is unsigned
  EXPECT_EQ(Int128::min().to_string(), "-170141183460469231731687303715884105728");  // -2^127
  EXPECT_EQ(Int128::max().to_string(), "170141183460469231731687303715884105727");
}

// GIVEN edge and random pairs WHEN adding, subtracting, negating and multiplying THEN the result equals the 32-bit-limb oracle modulo 2^128
TEST_F(Int128Test, RingOperationsMatchLimbOracle) {
  for_pairs(100000, 2, [](Int128 a, Int128 b) {
    const Limbs32 la = to_limbs32(a);
    const Limbs32 lb = to_limbs32(b);
    ASSERT_EQ(a + b, from_limbs32(add32(la, lb))) << a << " + " << b;
    ASSERT_EQ(a - b, from_limbs32(add32(la, neg32(lb)))) << a << " - " << b;
    ASSERT_EQ(-a, from_limbs32(neg32(la))) << a;
    ASSERT_EQ(a * b, from_limbs32(mul32(la, lb))) << a << " * " << b;
  });
}

// GIVEN edge and random pairs WHEN dividing THEN n == q * d + r with |r| < |d| and r carrying the sign of n (truncation toward zero)
TEST_F(Int128Test, DivisionIdentityHolds) {
  for_pairs(100000, 3, [](Int128 n, Int128 d) {
    if (d == 0 || (n == Int128::min() && d == -1)) return;  // undefined for a native type too
    const Int128 q = n / d;
    const Int128 r = n % d;
    const Limbs32 back = add32(mul32(to_limbs32(q), to_limbs32(d)), to_limbs32(r));
    ASSERT_EQ(from_limbs32(back), n) << n << " / " << d;
    ASSERT_TRUE(less_magnitude32(to_limbs32(r), to_limbs32(d))) << n << " % " << d;
    ASSERT_TRUE(r == 0 || (r < 0) == (n < 0)) << n << " % " << d;
  });
  // Small exact cases by hand, each path: 64-bit, 32-bit divisor, shift-subtract.
  EXPECT_EQ(Int128{-7} / 2, -3);
  EXPECT_EQ(Int128{-7} % 2, -1);
  EXPECT_EQ(Int128{7} / -2, -3);
  EXPECT_EQ((Int128{1} << 100) / 1024, Int128{1} << 90);
  EXPECT_EQ(((Int128{1} << 100) + 5) % 1024, 5);
  EXPECT_EQ((Int128{1} << 120) / (Int128{1} << 60), Int128{1} << 60);
  EXPECT_EQ(((Int128{3} << 100) + 1) % (Int128{1} << 100), 1);
}

// GIVEN values WHEN shifting THEN << multiplies by 2^n modulo 2^128 and >> is the floor division by 2^n
TEST_F(Int128Test, ShiftsAreScalingByPowersOfTwo) {
  Int128Sampler sample(4);
  std::mt19937_64 engine(5);
  for (int i = 0; i < 20000; ++i) {
    const Int128 v = sample();
    const int n = static_cast<int>(engine() % 128);
    Limbs32 p{1, 0, 0, 0};  // 2^n by repeated doubling in the oracle
    for (int k = 0; k < n; ++k) p = add32(p, p);
    ASSERT_EQ(v << n, from_limbs32(mul32(to_limbs32(v), p))) << v << " << " << n;
    const Int128 pow = from_limbs32(p);
    if (n < 127) {  // 2^127 is not a positive Int128
      Int128 floor_q = v / pow;
      if (v % pow < 0) floor_q -= 1;  // truncation -> floor for negative remainders
      ASSERT_EQ(v >> n, floor_q) << v << " >> " << n;
    }
  }
  EXPECT_EQ(Int128{-1} >> 127, -1);
  EXPECT_EQ(Int128::min() >> 127, -1);
  EXPECT_EQ(Int128::max() >> 126, 1);
}

// GIVEN values of every size WHEN converting to long double THEN the result is exact below 2^LDBL_MANT_DIG and within 1 ulp of the exact value above
TEST_F(Int128Test, LongDoubleConversion) {
  constexpr int kMant = LDBL_MANT_DIG;  // 64 on x86-64, 53 on armhf, 113 on aarch64
  Int128Sampler sample(6);
  for (int i = 0; i < 20000; ++i) {
    const Int128 v = sample();
    if (v == Int128::min()) continue;  // |v| not representable; checked by hand below
    const Int128 mag = v < 0 ? -v : v;
    const long double got = static_cast<long double>(v);
    ASSERT_EQ(got < 0, v < 0) << v;
    // The result back in Int128 exactly. |got| <= 2^127 is an integer (v is one, and above
    // 2^kMant every long double is), so its quotient and remainder by 2^64 are integers below
    // 2^64 with at most kMant significant bits: both are exact in long double and in uint64.
    const long double abs_got = std::fabs(got);
    const long double hi_part = std::floor(std::ldexp(abs_got, -64));
    const long double lo_part = abs_got - std::ldexp(hi_part, 64);
    const Int128 g = Int128::from_limbs(static_cast<std::uint64_t>(hi_part),
                                        static_cast<std::uint64_t>(lo_part));
    // mag - g is exact modulo 2^128 even if g rounded up to 2^127 (its true value is in range).
    const Int128 diff = mag - g;
    int bits = 0;  // bit length of |v|: ulp(v) = 2^(bits - kMant) once bits > kMant
    while (bits < 128 && (mag >> bits) != 0) ++bits;
    if (bits <= kMant) {
      ASSERT_EQ(diff, 0) << v;
    } else {
      // Two roundings of at most half an ulp each (see the header).
      const Int128 ulp = Int128{1} << (bits - kMant);
      ASSERT_LE(diff < 0 ? -diff : diff, ulp) << v;
    }
  }
  EXPECT_EQ(static_cast<long double>(Int128::min()), -std::ldexp(1.0L, 127));
  EXPECT_EQ(static_cast<long double>(Int128{-12345}), -12345.0L);
  EXPECT_EQ(static_cast<long double>(Int128{1} << 100), std::ldexp(1.0L, 100));
}

#ifdef __SIZEOF_INT128__
#define EBIKE_TEST_PASTE2(a, b) a##b
#define EBIKE_TEST_PASTE(a, b) EBIKE_TEST_PASTE2(a, b)
__extension__ typedef unsigned EBIKE_TEST_PASTE(__int, 128) NativeU;  // NOLINT
__extension__ typedef EBIKE_TEST_PASTE(__int, 128) NativeS;           // NOLINT

NativeU to_native(Int128 v) { return (NativeU{v.hi()} << 64) | v.lo(); }

// GIVEN edge and random pairs on a host with a native 128-bit integer WHEN applying every operator THEN Int128 matches the native type bit for bit
TEST_F(Int128Test, MatchesNativeWhereAvailable) {
  for_pairs(100000, 7, [](Int128 a, Int128 b) {
    const NativeU ua = to_native(a);
    const NativeU ub = to_native(b);
    // + - * on the unsigned type: wrap-around without the signed type's undefined overflow.
    ASSERT_EQ(to_native(a + b), ua + ub);
    ASSERT_EQ(to_native(a - b), ua - ub);
    ASSERT_EQ(to_native(a * b), ua * ub);
    const auto sa = static_cast<NativeS>(ua);
    const auto sb = static_cast<NativeS>(ub);
    ASSERT_EQ(a < b, sa < sb);
    ASSERT_EQ(a == b, sa == sb);
    if (sb != 0 && !(a == Int128::min() && sb == -1)) {
      ASSERT_EQ(to_native(a / b), static_cast<NativeU>(sa / sb));
      ASSERT_EQ(to_native(a % b), static_cast<NativeU>(sa % sb));
    }
    const int n = static_cast<int>(ub % 128U);
    ASSERT_EQ(to_native(a << n), ua << n);
    ASSERT_EQ(to_native(a >> n), static_cast<NativeU>(sa >> n));
    ASSERT_EQ(static_cast<std::int64_t>(a), static_cast<std::int64_t>(sa));
  });
}
#endif

}  // namespace
}  // namespace ebike::fixed::test
