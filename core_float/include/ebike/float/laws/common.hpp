// Building blocks shared by the float assist laws: input sanitising, crank-angle binning,
// the per-revolution pedal-peak tracker, the output clamp and the hand-over blend.
//
// Conventions
// - Signs and units as in ebike/law/interface.hpp; angles in rad, wrapped to one turn here.
// - Crank bins: kCrankBins = 128 per turn (2.8125° each). The bin of an angle is the top 7 bits
//   of its 32-bit binary-angle count, the count being round(turns × 2^32) exactly as
//   fixed::angle_from_radians() computes it, so the float law and its fixed twin (fed the
//   converted input) always choose the same bin.
// - Rate: one call per control tick; nothing here depends on the tick except through dt_s.
// - The fixed twin (ebike/fixed/laws/common.hpp) is the same algorithm step by step.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "ebike/float/numerics.hpp"
#include "ebike/law/params.hpp"

namespace ebike::flt::law_detail {

using Input = law::AssistInput<Numerics>;
using Command = law::AssistCommand<Numerics>;
using Seed = law::AssistSeed<Numerics>;
using Params = law::AssistParams<Numerics>;

// Inputs are bounded to the span of the fixed core's Q8_23 formats (±256 N·m, rad/s, m/s):
// far beyond any sensor, and the same saturation the fixed twin sees.
inline constexpr double kInputLimit = 256.0;
inline constexpr double kMaxDtS = 1.0;  // Q0_31 span

inline constexpr std::size_t kCrankBins = 128;
inline constexpr int kBinShift = 25;  // 32 - log2(kCrankBins)
inline constexpr std::uint32_t kBinMask = kCrankBins - 1;
inline constexpr std::uint32_t kQuarterTurnBins = kCrankBins / 4;  // Ho et al. eq (16): 90°
// A step of more than 45° of crank angle in one tick is a sensor jump, not pedalling
// (785 rad/s at 1 kHz): the bins in between are not filled, the history restarts.
inline constexpr std::uint32_t kMaxFillBins = kCrankBins / 8;

// NaN -> 0, ±inf and huge -> ±limit.
double bounded(double x, double limit) noexcept;
// Every field bounded; dt_s in [0, 1); a non-finite angle becomes 0 (as the host conversion).
Input sanitize(const Input& in) noexcept;
// The law output range [0, rated]; NaN -> 0.
double clamp_output(double torque_nm, double rated_nm) noexcept;

// 32-bit binary-angle count of a crank angle (round to nearest, wrapped), and its bin.
std::uint32_t angle_counts(double angle_rad) noexcept;
inline std::uint32_t crank_bin(double angle_rad) noexcept {
  return angle_counts(angle_rad) >> kBinShift;
}
// Signed shortest step from bin a to bin b, in [-kCrankBins/2, kCrankBins/2).
int bin_step(std::uint32_t from, std::uint32_t to) noexcept;

// Level gate shared by every law: level 0 (and any out-of-range level) is off.
inline bool level_on(std::uint8_t level) noexcept {
  return level >= 1 && level <= law::kMaxAssistLevel;
}

// T_pdl_peak of Ho et al. eq (14): the maximum pedal torque over the last crank revolution,
// by crank angle. Each bin holds the maximum seen during the latest pass of the crank through
// it; entering a bin starts that bin afresh, so a bin forgets what it saw one turn earlier.
class PeakTracker {
 public:
  void reset(double floor_nm) noexcept;
  // Record one sample at `bin`; returns the peak, never below the floor.
  double update(std::uint32_t bin, double torque_nm) noexcept;
  [[nodiscard]] double peak_nm() const noexcept;

 private:
  void recompute() noexcept;
  std::array<double, kCrankBins> bin_max_nm_{};
  double floor_nm_ = 0.0;
  double max_nm_ = 0.0;
  std::uint32_t bin_ = 0;
  bool has_bin_ = false;
};

// Bumpless hand-over: after reset(seed) the output moves from the seed's command to the law's
// own output with a weight rising at handover_rate_per_s (interface.hpp, AssistSeed).
class Handover {
 public:
  explicit Handover(double rate_per_s) noexcept : rate_per_s_(rate_per_s) {}
  void start(double from_nm) noexcept;
  double apply(double own_nm, double dt_s) noexcept;

 private:
  double rate_per_s_;
  double from_nm_ = 0.0;
  double weight_ = 1.0;  // 1 = no hand-over in progress
};

// The tail of every law's step: clamp to [0, rated], then the hand-over blend.
class Output {
 public:
  explicit Output(const Params& p) noexcept
      : rated_nm_(p.rated_torque_nm), handover_(p.handover_rate_per_s) {}
  Command finish(double torque_nm, double dt_s) noexcept {
    return Command{
        clamp_output(handover_.apply(clamp_output(torque_nm, rated_nm_), dt_s), rated_nm_)};
  }
  void start_handover(const Seed& seed) noexcept {
    handover_.start(clamp_output(seed.last_command.motor_torque_nm, rated_nm_));
  }

 private:
  double rated_nm_;
  Handover handover_;
};

}  // namespace ebike::flt::law_detail
