// Fixed-point law building blocks; see ebike/fixed/laws/common.hpp. No floating point.
#include "ebike/fixed/laws/common.hpp"

namespace ebike::fixed::law_detail {

Input sanitize(const Input& in) noexcept {
  Input out = in;
  if (out.dt_s.raw() < 0) out.dt_s = Numerics::Duration::zero();
  return out;
}

int bin_step(std::uint32_t from, std::uint32_t to) noexcept {
  const auto forward = static_cast<int>((to - from) & kBinMask);
  return forward >= static_cast<int>(kCrankBins / 2) ? forward - static_cast<int>(kCrankBins)
                                                     : forward;
}

void PeakTracker::reset(Torque floor_nm) noexcept {
  bin_max_nm_.fill(Torque::zero());
  floor_nm_ = floor_nm;
  max_nm_ = Torque::zero();
  bin_ = 0;
  has_bin_ = false;
}

void PeakTracker::recompute() noexcept {
  Torque m = bin_max_nm_[0];
  for (const Torque t : bin_max_nm_) m = max(m, t);
  max_nm_ = m;
}

Torque PeakTracker::update(std::uint32_t bin, Torque torque_nm) noexcept {
  bin &= kBinMask;
  if (!has_bin_) {
    has_bin_ = true;
    bin_ = bin;
    bin_max_nm_[bin] = torque_nm;
    recompute();
    return peak_nm();
  }
  const int step = bin_step(bin_, bin);
  if (step == 0) {
    bin_max_nm_[bin] = max(bin_max_nm_[bin], torque_nm);
    max_nm_ = max(max_nm_, torque_nm);
    return peak_nm();
  }
  const int span = step < 0 ? -step : step;
  if (span <= static_cast<int>(kMaxFillBins)) {
    const std::uint32_t dir = step > 0 ? 1U : kBinMask;
    std::uint32_t b = bin_;
    for (int i = 0; i < span; ++i) {
      b = (b + dir) & kBinMask;
      bin_max_nm_[b] = torque_nm;
    }
  } else {
    bin_max_nm_[bin] = torque_nm;
  }
  bin_ = bin;
  recompute();
  return peak_nm();
}

void Handover::start(Torque from_nm) noexcept {
  from_nm_ = from_nm;
  weight_ = rate_per_s_.raw() > 0 ? Weight::zero() : Weight::one();
}

Torque Handover::apply(Torque own_nm, Numerics::Duration dt_s) noexcept {
  if (weight_ >= Weight::one()) return own_nm;
  weight_ = min(Weight::one(), weight_ + mul<Weight>(dt_s, rate_per_s_));
  return from_nm_ + mul<Torque>(weight_, own_nm - from_nm_);
}

}  // namespace ebike::fixed::law_detail
