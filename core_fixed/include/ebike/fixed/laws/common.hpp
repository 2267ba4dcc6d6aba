// Building blocks shared by the fixed-point assist laws; the twin of
// ebike/float/laws/common.hpp, the same algorithm step by step.
//
// Conventions
// - Formats from fixed::Numerics: Torque / Ratio / AngularSpeed / Speed Q8_23, Power Q16_15,
//   Duration Q0_31, Length Q16_15, Angle BinaryAngle (one turn = 2^32). Hand-over weight Q1_30.
// - Every product and quotient names its result format (mul<Out>, div<Out>); each rounds once
//   to nearest (<= 0.5 LSB) and saturates. No floating point anywhere.
// - Crank bins: kCrankBins = 128 per turn; bin = top 7 bits of the binary angle. The float core
//   bins round(turns × 2^32) the same way, so both choose the same bin for the same input.
// - Rate: one call per control tick; time enters only through dt_s.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "ebike/fixed/divide.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/law/params.hpp"

namespace ebike::fixed::law_detail {

using Input = law::AssistInput<Numerics>;
using Command = law::AssistCommand<Numerics>;
using Seed = law::AssistSeed<Numerics>;
using Params = law::AssistParams<Numerics>;
using Torque = Numerics::Torque;
using Weight = Q1_30;

inline constexpr std::size_t kCrankBins = 128;
inline constexpr int kBinShift = 25;  // 32 - log2(kCrankBins)
inline constexpr std::uint32_t kBinMask = kCrankBins - 1;
inline constexpr std::uint32_t kQuarterTurnBins = kCrankBins / 4;  // Ho et al. eq (16): 90°
inline constexpr std::uint32_t kMaxFillBins = kCrankBins / 8;      // > 45° per tick = a jump

// The Q formats already bound every field; only a negative tick is made zero.
Input sanitize(const Input& in) noexcept;
inline Torque clamp_output(Torque torque_nm, Torque rated_nm) noexcept {
  return clamp(torque_nm, Torque::zero(), rated_nm);
}

inline std::uint32_t crank_bin(BinaryAngle angle) noexcept { return angle.raw() >> kBinShift; }
int bin_step(std::uint32_t from, std::uint32_t to) noexcept;
inline bool level_on(std::uint8_t level) noexcept {
  return level >= 1 && level <= law::kMaxAssistLevel;
}

// T_pdl_peak of Ho et al. eq (14), by crank angle; see the float twin.
class PeakTracker {
 public:
  void reset(Torque floor_nm) noexcept;
  Torque update(std::uint32_t bin, Torque torque_nm) noexcept;
  [[nodiscard]] Torque peak_nm() const noexcept { return max(floor_nm_, max_nm_); }

 private:
  void recompute() noexcept;
  std::array<Torque, kCrankBins> bin_max_nm_{};
  Torque floor_nm_{};
  Torque max_nm_{};
  std::uint32_t bin_ = 0;
  bool has_bin_ = false;
};

class Handover {
 public:
  explicit Handover(Numerics::Ratio rate_per_s) noexcept : rate_per_s_(rate_per_s) {}
  void start(Torque from_nm) noexcept;
  Torque apply(Torque own_nm, Numerics::Duration dt_s) noexcept;

 private:
  Numerics::Ratio rate_per_s_;
  Torque from_nm_{};
  Weight weight_ = Weight::one();
};

class Output {
 public:
  explicit Output(const Params& p) noexcept
      : rated_nm_(p.rated_torque_nm), handover_(p.handover_rate_per_s) {}
  Command finish(Torque torque_nm, Numerics::Duration dt_s) noexcept {
    return Command{
        clamp_output(handover_.apply(clamp_output(torque_nm, rated_nm_), dt_s), rated_nm_)};
  }
  void start_handover(const Seed& seed) noexcept {
    handover_.start(clamp_output(seed.last_command.motor_torque_nm, rated_nm_));
  }

 private:
  Torque rated_nm_;
  Handover handover_;
};

}  // namespace ebike::fixed::law_detail
