// The five torque-control methods of Ho et al. sec. 4, float reference versions:
// NMT (no motor torque), CT (constant torque), SPPT (eq 14), DPPT (eqs 15-16), CGPT (eq 17).
//
// Conventions
// - Torques in N·m (pedal torque at the crank, motor torque at the hub), angles in rad,
//   cadence in rad/s, positive forward. Output always within [0, rated_torque_nm].
// - Rate: one step per control tick; the crank-angle laws (SPPT, DPPT, CGPT) are indexed by
//   crank angle (128 bins per turn, common.hpp), not by time, so they hold at any tick rate.
// - Level 0 is off for every law; the paper's methods have no levels, so levels 1..5 all give
//   the paper's law (the level tables scale the standard modes only).
// - Backward pedalling (cadence < -backpedal_cadence_rad_s) gives no assist.
// - The fixed twins in ebike/fixed/laws/ho.hpp are the same algorithms step by step.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "ebike/float/laws/common.hpp"

namespace ebike::flt {

// Ho et al. sec. 4.1: the reference, no motor torque (after a hand-over, the seed's command
// is blended out like in every other law, so that switching to NMT is bumpless too).
class Nmt {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "nmt";
  explicit Nmt(const law::AssistParams<Numerics>& params) noexcept : out_(params) {}
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept { out_.start_handover(seed); }

 private:
  law_detail::Output out_;
};

// Ho et al. sec. 4.2: constant rated torque while pedalling forward.
class Ct {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "ct";
  explicit Ct(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

 private:
  double torque_nm_;
  double cadence_threshold_rad_s_;
  law_detail::Output out_;
};

// Ho et al. eq (14): T_M = T_M_rated × T_pdl / T_pdl_peak, the peak tracked over the last
// crank revolution by crank angle and never below pedal_peak_floor_nm.
class Sppt {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "sppt";
  explicit Sppt(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;
  [[nodiscard]] double peak_nm() const noexcept { return peak_.peak_nm(); }

 private:
  double rated_nm_;
  double floor_nm_;
  double backpedal_rad_s_;
  law_detail::PeakTracker peak_;
  law_detail::Output out_;
};

// The crank-angle delay line of Ho et al. eq (16): one sample per crank bin, written as the
// crank passes the bin; reads the bin a quarter turn behind the crank.
// - Forward steps of up to 45° fill the bins passed with the current sample.
// - Backward steps, jumps of more than 45° and a crank still for standstill_timeout_s restart
//   the history: no output until a quarter turn of forward travel has been recorded again
//   (Ho et al. sec. 4.4: "no assist during the first quarter of the pedalling cycle").
class CrankDelayLine {
 public:
  void restart() noexcept;
  void fill(std::uint32_t bin, double torque_nm) noexcept;  // whole turn known: ready at once
  void update(std::uint32_t bin, double torque_nm, double dt_s, double timeout_s) noexcept;
  [[nodiscard]] bool ready() const noexcept {
    return travelled_bins_ >= law_detail::kQuarterTurnBins;
  }
  [[nodiscard]] double delayed_nm() const noexcept {
    return sample_nm_[(bin_ - law_detail::kQuarterTurnBins) & law_detail::kBinMask];
  }
  [[nodiscard]] std::uint32_t travelled_bins() const noexcept { return travelled_bins_; }

 private:
  std::array<double, law_detail::kCrankBins> sample_nm_{};
  double still_s_ = 0.0;
  std::uint32_t bin_ = 0;
  std::uint32_t travelled_bins_ = 0;
  bool has_bin_ = false;
};

// Ho et al. eqs (15)-(16): the SPPT command on the pedal torque delayed by 90° of crank angle.
class Dppt {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "dppt";
  explicit Dppt(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;
  [[nodiscard]] double peak_nm() const noexcept { return peak_.peak_nm(); }
  [[nodiscard]] const CrankDelayLine& delay_line() const noexcept { return delay_; }

 private:
  double rated_nm_;
  double floor_nm_;
  double backpedal_rad_s_;
  double cadence_threshold_rad_s_;
  double timeout_s_;
  law_detail::PeakTracker peak_;
  CrankDelayLine delay_;
  law_detail::Output out_;
};

// Ho et al. eq (17): T_M = T_M_rated × (T_ref − T_pdl) / T_pdl_peak, clamped to [0, rated].
// Only while pedalling forward (cadence above the threshold): at a standstill T_pdl = 0 would
// otherwise command the whole gap with nobody pedalling.
class Cgpt {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "cgpt";
  explicit Cgpt(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;
  [[nodiscard]] double peak_nm() const noexcept { return peak_.peak_nm(); }

 private:
  double rated_nm_;
  double floor_nm_;
  double ref_nm_;
  double cadence_threshold_rad_s_;
  law_detail::PeakTracker peak_;
  law_detail::Output out_;
};

static_assert(law::AssistLaw<Nmt> && law::AssistLaw<Ct> && law::AssistLaw<Sppt> &&
              law::AssistLaw<Dppt> && law::AssistLaw<Cgpt>);

}  // namespace ebike::flt
