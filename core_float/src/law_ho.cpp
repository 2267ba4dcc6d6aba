// Ho et al. sec. 4 laws, float reference; see ebike/float/laws/ho.hpp.
#include <algorithm>

#include "ebike/float/laws/ho.hpp"

namespace ebike::flt {

using law_detail::crank_bin;
using law_detail::kBinMask;
using law_detail::kCrankBins;
using law_detail::kMaxFillBins;
using law_detail::level_on;
using law_detail::sanitize;

// --- NMT ---
law::AssistCommand<Numerics> Nmt::step(const law::AssistInput<Numerics>& raw) noexcept {
  return out_.finish(0.0, sanitize(raw).dt_s);
}

// --- CT ---
Ct::Ct(const law::AssistParams<Numerics>& params) noexcept
    : torque_nm_(params.ct_torque_nm),
      cadence_threshold_rad_s_(params.cadence_threshold_rad_s),
      out_(params) {}

law::AssistCommand<Numerics> Ct::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  const bool on = level_on(in.assist_level) && in.cadence_rad_s > cadence_threshold_rad_s_;
  return out_.finish(on ? torque_nm_ : 0.0, in.dt_s);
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
  // The tracker runs at every level, so that changing level does not start it afresh.
  const double peak_nm = peak_.update(crank_bin(in.crank_angle), in.pedal_torque_nm);
  double torque_nm = 0.0;
  if (level_on(in.assist_level) && in.cadence_rad_s >= -backpedal_rad_s_ &&
      in.pedal_torque_nm > 0.0) {
    torque_nm = rated_nm_ * (in.pedal_torque_nm / peak_nm);  // Ho et al. eq (14)
  }
  return out_.finish(torque_nm, in.dt_s);
}

void Sppt::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  // No waveform history is handed over: the tracker restarts from the seed's sample and
  // learns the peak within one revolution; the hand-over blend keeps the output continuous.
  const auto last = sanitize(seed.last_input);
  peak_.reset(floor_nm_);
  peak_.update(crank_bin(last.crank_angle), last.pedal_torque_nm);
  out_.start_handover(seed);
}

// --- DPPT delay line ---
void CrankDelayLine::restart() noexcept {
  travelled_bins_ = 0;
  still_s_ = 0.0;
}

void CrankDelayLine::fill(std::uint32_t bin, double torque_nm) noexcept {
  sample_nm_.fill(torque_nm);
  bin_ = bin & kBinMask;
  has_bin_ = true;
  travelled_bins_ = kCrankBins;
  still_s_ = 0.0;
}

void CrankDelayLine::update(std::uint32_t bin, double torque_nm, double dt_s,
                            double timeout_s) noexcept {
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
    sample_nm_[bin] = torque_nm;  // the latest sample of the bin the crank is in
    still_s_ = std::min(still_s_ + dt_s, law_detail::kMaxDtS);
    if (still_s_ >= timeout_s) travelled_bins_ = 0;  // a stop: the next start is a new start
    return;
  }
  still_s_ = 0.0;
  if (step > 0 && step <= static_cast<int>(kMaxFillBins)) {
    const auto span = static_cast<std::uint32_t>(step);
    for (std::uint32_t i = 1; i <= span; ++i) sample_nm_[(bin_ + i) & kBinMask] = torque_nm;
    travelled_bins_ = std::min<std::uint32_t>(travelled_bins_ + span, kCrankBins);
  } else {
    // Backwards or an angle jump: what the bins behind the crank hold is no longer the last
    // quarter turn of forward pedalling.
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
  const double peak_nm = peak_.update(bin, in.pedal_torque_nm);
  delay_.update(bin, in.pedal_torque_nm, in.dt_s, timeout_s_);
  double torque_nm = 0.0;
  if (level_on(in.assist_level) && delay_.ready() && in.cadence_rad_s >= -backpedal_rad_s_) {
    const double delayed_nm = delay_.delayed_nm();  // Ho et al. eq (16): T_pdl(θ − 90°)
    if (delayed_nm > 0.0) torque_nm = rated_nm_ * (delayed_nm / peak_nm);  // eq (15)
  }
  return out_.finish(torque_nm, in.dt_s);
}

void Dppt::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto last = sanitize(seed.last_input);
  const std::uint32_t bin = crank_bin(last.crank_angle);
  peak_.reset(floor_nm_);
  peak_.update(bin, last.pedal_torque_nm);
  if (last.cadence_rad_s > cadence_threshold_rad_s_) {
    // Taking over while pedalling: assume the last quarter turn carried the last torque
    // rather than dropping the assist for a quarter turn.
    delay_.fill(bin, last.pedal_torque_nm);
  } else {
    delay_ = CrankDelayLine{};
    delay_.update(bin, last.pedal_torque_nm, 0.0, timeout_s_);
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
  const double peak_nm = peak_.update(crank_bin(in.crank_angle), in.pedal_torque_nm);
  double torque_nm = 0.0;
  if (level_on(in.assist_level) && in.cadence_rad_s > cadence_threshold_rad_s_) {
    torque_nm = rated_nm_ * ((ref_nm_ - in.pedal_torque_nm) / peak_nm);  // Ho et al. eq (17)
  }
  return out_.finish(torque_nm, in.dt_s);  // eq (17): negative -> 0; and at most rated
}

void Cgpt::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto last = sanitize(seed.last_input);
  peak_.reset(floor_nm_);
  peak_.update(crank_bin(last.crank_angle), last.pedal_torque_nm);
  out_.start_handover(seed);
}

}  // namespace ebike::flt
