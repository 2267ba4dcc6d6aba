// Ho et al. sec. 4 laws, fixed point; see ebike/fixed/laws/ho.hpp. No floating point: the
// same algorithm as core_float/src/law_ho.cpp, step by step.
#include "ebike/fixed/laws/ho.hpp"

namespace ebike::fixed {

using law_detail::crank_bin;
using law_detail::kBinMask;
using law_detail::kCrankBins;
using law_detail::kMaxFillBins;
using law_detail::level_on;
using law_detail::sanitize;
using Torque = Numerics::Torque;
using Duration = Numerics::Duration;

// --- NMT ---
law::AssistCommand<Numerics> Nmt::step(const law::AssistInput<Numerics>& raw) noexcept {
  return out_.finish(Torque::zero(), sanitize(raw).dt_s);
}

// --- CT ---
Ct::Ct(const law::AssistParams<Numerics>& params) noexcept
    : torque_nm_(params.ct_torque_nm),
      cadence_threshold_rad_s_(params.cadence_threshold_rad_s),
      out_(params) {}

law::AssistCommand<Numerics> Ct::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  const bool on = level_on(in.assist_level) && in.cadence_rad_s > cadence_threshold_rad_s_;
  return out_.finish(on ? torque_nm_ : Torque::zero(), in.dt_s);
}

void Ct::reset(const law::AssistSeed<Numerics>& seed) noexcept { out_.start_handover(seed); }

// --- SPPT ---
Sppt::Sppt(const law::AssistParams<Numerics>& params) noexcept
    : rated_nm_(params.rated_torque_nm),
      floor_nm_(params.pedal_peak_floor_nm),
      backpedal_rad_s_(params.backpedal_cadence_rad_s),
      out_(params) {
  peak_.reset(floor_nm_);
}

law::AssistCommand<Numerics> Sppt::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  const Torque peak_nm = peak_.update(crank_bin(in.crank_angle), in.pedal_torque_nm);
  Torque torque_nm = Torque::zero();
  if (level_on(in.assist_level) && in.cadence_rad_s >= -backpedal_rad_s_ &&
      in.pedal_torque_nm > Torque::zero()) {
    // Ho et al. eq (14): rated × (T_pdl / peak), the ratio in Q8_23 (<= 1 here).
    torque_nm = mul<Torque>(rated_nm_, div<Numerics::Ratio>(in.pedal_torque_nm, peak_nm));
  }
  return out_.finish(torque_nm, in.dt_s);
}

void Sppt::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto last = sanitize(seed.last_input);
  peak_.reset(floor_nm_);
  peak_.update(crank_bin(last.crank_angle), last.pedal_torque_nm);
  out_.start_handover(seed);
}

// --- DPPT delay line ---
void CrankDelayLine::restart() noexcept {
  travelled_bins_ = 0;
  still_s_ = Duration::zero();
}

void CrankDelayLine::fill(std::uint32_t bin, Torque torque_nm) noexcept {
  sample_nm_.fill(torque_nm);
  bin_ = bin & kBinMask;
  has_bin_ = true;
  travelled_bins_ = kCrankBins;
  still_s_ = Duration::zero();
}

void CrankDelayLine::update(std::uint32_t bin, Torque torque_nm, Duration dt_s,
                            Duration timeout_s) noexcept {
  bin &= kBinMask;
  if (!has_bin_) {
    has_bin_ = true;
    bin_ = bin;
    sample_nm_[bin] = torque_nm;
    restart();
    return;
  }
  const int step = law_detail::bin_step(bin_, bin);
  if (step == 0) {
    sample_nm_[bin] = torque_nm;
    still_s_ = still_s_ + dt_s;  // saturates just below 1 s, as the float twin's min(., 1)
    if (still_s_ >= timeout_s) travelled_bins_ = 0;
    return;
  }
  still_s_ = Duration::zero();
  if (step > 0 && step <= static_cast<int>(kMaxFillBins)) {
    const auto span = static_cast<std::uint32_t>(step);
    for (std::uint32_t i = 1; i <= span; ++i) sample_nm_[(bin_ + i) & kBinMask] = torque_nm;
    const std::uint32_t travelled = travelled_bins_ + span;
    travelled_bins_ = travelled < kCrankBins ? travelled : kCrankBins;
  } else {
    sample_nm_[bin] = torque_nm;
    travelled_bins_ = 0;
  }
  bin_ = bin;
}

// --- DPPT ---
Dppt::Dppt(const law::AssistParams<Numerics>& params) noexcept
    : rated_nm_(params.rated_torque_nm),
      floor_nm_(params.pedal_peak_floor_nm),
      backpedal_rad_s_(params.backpedal_cadence_rad_s),
      cadence_threshold_rad_s_(params.cadence_threshold_rad_s),
      timeout_s_(params.standstill_timeout_s),
      out_(params) {
  peak_.reset(floor_nm_);
}

law::AssistCommand<Numerics> Dppt::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  const std::uint32_t bin = crank_bin(in.crank_angle);
  const Torque peak_nm = peak_.update(bin, in.pedal_torque_nm);
  delay_.update(bin, in.pedal_torque_nm, in.dt_s, timeout_s_);
  Torque torque_nm = Torque::zero();
  if (level_on(in.assist_level) && delay_.ready() && in.cadence_rad_s >= -backpedal_rad_s_) {
    const Torque delayed_nm = delay_.delayed_nm();  // Ho et al. eq (16)
    if (delayed_nm > Torque::zero()) {
      torque_nm = mul<Torque>(rated_nm_, div<Numerics::Ratio>(delayed_nm, peak_nm));  // eq (15)
    }
  }
  return out_.finish(torque_nm, in.dt_s);
}

void Dppt::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto last = sanitize(seed.last_input);
  const std::uint32_t bin = crank_bin(last.crank_angle);
  peak_.reset(floor_nm_);
  peak_.update(bin, last.pedal_torque_nm);
  if (last.cadence_rad_s > cadence_threshold_rad_s_) {
    delay_.fill(bin, last.pedal_torque_nm);
  } else {
    delay_ = CrankDelayLine{};
    delay_.update(bin, last.pedal_torque_nm, Duration::zero(), timeout_s_);
  }
  out_.start_handover(seed);
}

// --- CGPT ---
Cgpt::Cgpt(const law::AssistParams<Numerics>& params) noexcept
    : rated_nm_(params.rated_torque_nm),
      floor_nm_(params.pedal_peak_floor_nm),
      ref_nm_(params.cgpt_ref_torque_nm),
      cadence_threshold_rad_s_(params.cadence_threshold_rad_s),
      out_(params) {
  peak_.reset(floor_nm_);
}

law::AssistCommand<Numerics> Cgpt::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  const Torque peak_nm = peak_.update(crank_bin(in.crank_angle), in.pedal_torque_nm);
  Torque torque_nm = Torque::zero();
  if (level_on(in.assist_level) && in.cadence_rad_s > cadence_threshold_rad_s_) {
    // Ho et al. eq (17); the gap ratio saturates at 256 in Q8_23, far above rated / rated.
    torque_nm = mul<Torque>(rated_nm_, div<Numerics::Ratio>(ref_nm_ - in.pedal_torque_nm, peak_nm));
  }
  return out_.finish(torque_nm, in.dt_s);
}

void Cgpt::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto last = sanitize(seed.last_input);
  peak_.reset(floor_nm_);
  peak_.update(crank_bin(last.crank_angle), last.pedal_torque_nm);
  out_.start_handover(seed);
}

}  // namespace ebike::fixed
