// Shared helpers of the fixed-point tests: exact references and deterministic samples.
// The exact references use the portable Int128 of int128_test_util.hpp (no native 128-bit
// integer), so the folder also builds and runs on 32-bit ARM under qemu (docs/cross.md). The
// long double references have a 64-bit mantissa on x86-64 and are plain doubles on armhf.
#pragma once

#include <cmath>
#include <cstdint>
#include <ostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/q.hpp"
#include "int128_test_util.hpp"

namespace ebike::fixed {
// GoogleTest printers (found by ADL): show the raw word and the value.
template <int I, int F>
void PrintTo(Q<I, F> x, std::ostream* os) {
  *os << "Q" << I << "_" << F << "{raw=" << x.raw() << ", " << x.to_double() << "}";
}
inline void PrintTo(BinaryAngle a, std::ostream* os) {
  *os << "BinaryAngle{raw=" << a.raw() << "}";
}
}  // namespace ebike::fixed

namespace ebike::fixed::test {

inline constexpr std::int32_t kRawMax = 2147483647;

// Round an exact rational num / den (den > 0) to nearest, ties away from zero.
inline Int128 round_div(Int128 num, Int128 den) {
  const bool negative = num < 0;
  const Int128 mag = negative ? -num : num;
  const Int128 q = (2 * mag + den) / (2 * den);  // floor(mag / den + 1/2): ties up in magnitude
  return negative ? -q : q;
}

inline std::int32_t saturate(Int128 v) {
  if (v > kRawMax) return kRawMax;
  if (v < -kRawMax) return -kRawMax;
  return static_cast<std::int32_t>(v);
}

inline Int128 pow2(int e) { return Int128{1} << e; }

// Raw words that exercise edges: 0, ±1, ±2, powers of two and their neighbours, ±max.
inline std::vector<std::int32_t> edge_raws() {
  std::vector<std::int32_t> v{
      0, 1, -1, 2, -2, 3, -3, kRawMax, -kRawMax, kRawMax - 1, -(kRawMax - 1)};
  for (int b = 2; b < 31; ++b) {
    const std::int32_t p = std::int32_t{1} << b;
    for (std::int32_t d : {-1, 0, 1}) {
      v.push_back(p + d);
      v.push_back(-(p + d));
    }
  }
  return v;
}

// Random raw words whose magnitudes are spread log-uniformly (every bit length equally likely),
// so small and large values are both sampled; the raw word -2^31 is never produced by Q.
class RawSampler {
 public:
  explicit RawSampler(std::uint64_t seed) : engine_(seed) {}
  std::int32_t operator()() {
    const int bits = static_cast<int>(engine_() % 32);  // 0..31 significant bits
    std::uint32_t m = bits == 0 ? 0U : static_cast<std::uint32_t>(engine_() >> (64 - bits));
    if (m > static_cast<std::uint32_t>(kRawMax)) m = static_cast<std::uint32_t>(kRawMax);
    const auto s = static_cast<std::int32_t>(m);
    return (engine_() & 1U) != 0U ? -s : s;
  }
  std::uint64_t bits64() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

template <int I, int F>
long double to_ld(Q<I, F> x) {
  return std::ldexp(static_cast<long double>(x.raw()), -F);
}

// Error of a result in LSB of its format, against a long double reference.
template <int I, int F>
long double lsb_error(Q<I, F> got, long double reference) {
  return std::fabs(static_cast<long double>(got.raw()) - std::ldexp(reference, F));
}

// A measured figure for RecordProperty, in scientific notation.
inline std::string sci(long double v) {
  std::ostringstream os;
  os.precision(4);
  os << std::scientific << static_cast<double>(v);
  return os.str();
}

}  // namespace ebike::fixed::test
