// Float law building blocks; see ebike/float/laws/common.hpp.
#include <algorithm>
#include <cmath>

#include "ebike/float/laws/common.hpp"

namespace ebike::flt::law_detail {

double bounded(double x, double limit) noexcept {
  if (std::isnan(x)) return 0.0;
  return std::clamp(x, -limit, limit);
}

Input sanitize(const Input& in) noexcept {
  Input out = in;
  out.pedal_torque_nm = bounded(in.pedal_torque_nm, kInputLimit);
  out.crank_angle = std::isfinite(in.crank_angle) ? in.crank_angle : 0.0;
  out.cadence_rad_s = bounded(in.cadence_rad_s, kInputLimit);
  out.wheel_speed_mps = bounded(in.wheel_speed_mps, kInputLimit);
  out.dt_s = std::clamp(bounded(in.dt_s, kMaxDtS), 0.0, kMaxDtS);
  out.est_rider_torque_nm = bounded(in.est_rider_torque_nm, kInputLimit);
  out.est_gradient_rad = bounded(in.est_gradient_rad, 4.0);
  return out;
}

double clamp_output(double torque_nm, double rated_nm) noexcept {
  if (std::isnan(torque_nm)) return 0.0;
  return std::clamp(torque_nm, 0.0, rated_nm);
}

std::uint32_t angle_counts(double angle_rad) noexcept {
  // Same arithmetic as fixed::angle_from_radians (host_convert.hpp), so both cores bin alike.
  // turns × 2^32 is exact (a power of two), as ldexp would be, without the libm call.
  if (!std::isfinite(angle_rad)) return 0;
  constexpr double kTwoPi = 6.283185307179586476925;
  double turns = angle_rad / kTwoPi;
  turns -= std::floor(turns);
  const auto counts = static_cast<std::uint64_t>(std::llround(turns * 4294967296.0));
  return static_cast<std::uint32_t>(counts & 0xFFFFFFFFULL);
}

int bin_step(std::uint32_t from, std::uint32_t to) noexcept {
  const auto forward = static_cast<int>((to - from) & kBinMask);
  return forward >= static_cast<int>(kCrankBins / 2) ? forward - static_cast<int>(kCrankBins)
                                                     : forward;
}

void PeakTracker::reset(double floor_nm) noexcept {
  bin_max_nm_.fill(0.0);
  floor_nm_ = floor_nm;
  max_nm_ = 0.0;
  bin_ = 0;
  has_bin_ = false;
}

void PeakTracker::recompute() noexcept {
  max_nm_ = *std::max_element(bin_max_nm_.begin(), bin_max_nm_.end());
}

double PeakTracker::update(std::uint32_t bin, double torque_nm) noexcept {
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
    bin_max_nm_[bin] = std::max(bin_max_nm_[bin], torque_nm);
    max_nm_ = std::max(max_nm_, torque_nm);
    return peak_nm();
  }
  const int span = step < 0 ? -step : step;
  if (span <= static_cast<int>(kMaxFillBins)) {
    // The crank passed the bins in between during this tick: they start afresh with this sample.
    const std::uint32_t dir = step > 0 ? 1U : kBinMask;  // +1 or -1 modulo kCrankBins
    std::uint32_t b = bin_;
    for (int i = 0; i < span; ++i) {
      b = (b + dir) & kBinMask;
      bin_max_nm_[b] = torque_nm;
    }
  } else {
    bin_max_nm_[bin] = torque_nm;  // a jump: only the landing bin is known
  }
  bin_ = bin;
  recompute();
  return peak_nm();
}

double PeakTracker::peak_nm() const noexcept { return std::max(floor_nm_, max_nm_); }

void Handover::start(double from_nm) noexcept {
  from_nm_ = from_nm;
  weight_ = rate_per_s_ > 0.0 ? 0.0 : 1.0;
}

double Handover::apply(double own_nm, double dt_s) noexcept {
  if (weight_ >= 1.0) return own_nm;
  weight_ = std::min(1.0, weight_ + dt_s * rate_per_s_);
  return from_nm_ + weight_ * (own_nm - from_nm_);
}

}  // namespace ebike::flt::law_detail
