// Binary angle: one full turn = 2^32 counts, stored unsigned, so addition and subtraction
// wrap modulo one turn for free (the wrap is the intended arithmetic, not an overflow).
//
// Conventions
// - 0 = reference position (for the crank: right crank at top dead centre), positive in the
//   forward (pedalling) direction.
// - One count = 2π / 2^32 rad ≈ 1.46e-9 rad.
// - Differences between two angles read as a signed Q0_31 fraction of a half turn via
//   signed_turns(): in [-0.5, 0.5) turn.
#pragma once

#include <cstdint>

#include "ebike/fixed/q.hpp"

namespace ebike::fixed {

class BinaryAngle {
 public:
  constexpr BinaryAngle() noexcept = default;
  static constexpr BinaryAngle from_raw(std::uint32_t raw) noexcept { return BinaryAngle(raw); }
  // Compile-time constant in degrees, rounded to the nearest count.
  static consteval BinaryAngle from_degrees(long double degrees) {
    long double turns = degrees / 360.0L;
    turns -= static_cast<long double>(static_cast<std::int64_t>(turns));
    if (turns < 0.0L) turns += 1.0L;
    const long double counts = turns * 4294967296.0L + 0.5L;
    return BinaryAngle(
        static_cast<std::uint32_t>(static_cast<std::uint64_t>(counts) & 0xFFFFFFFFULL));
  }
  [[nodiscard]] constexpr std::uint32_t raw() const noexcept { return raw_; }

  friend constexpr BinaryAngle operator+(BinaryAngle a, BinaryAngle b) noexcept {
    return BinaryAngle(a.raw_ + b.raw_);
  }
  friend constexpr BinaryAngle operator-(BinaryAngle a, BinaryAngle b) noexcept {
    return BinaryAngle(a.raw_ - b.raw_);
  }
  constexpr BinaryAngle& operator+=(BinaryAngle o) noexcept { return *this = *this + o; }
  constexpr BinaryAngle& operator-=(BinaryAngle o) noexcept { return *this = *this - o; }
  friend constexpr bool operator==(BinaryAngle a, BinaryAngle b) noexcept = default;

  // The angle as a signed fraction of a turn in Q0_31 turns: [-0.5, 0.5) turn maps to
  // [-1, 1) of Q0_31, i.e. the raw word reinterpreted as two's complement half-turns.
  [[nodiscard]] constexpr Q0_31 signed_half_turns() const noexcept {
    return Q0_31::from_raw(static_cast<std::int32_t>(raw_));
  }

  [[nodiscard]] constexpr double to_radians() const noexcept {
    return static_cast<double>(raw_) * (6.283185307179586476925 / 4294967296.0);
  }

 private:
  constexpr explicit BinaryAngle(std::uint32_t raw) noexcept : raw_(raw) {}
  std::uint32_t raw_ = 0;
};

}  // namespace ebike::fixed
