#include <algorithm>
#include <cmath>

#include "ebike/float/conditioning/torque_sensor.hpp"

namespace ebike::flt {

double TorqueSensorSpec::full_scale_counts() const noexcept {
  return std::ldexp(1.0, adc_bits) - 1.0;
}

double TorqueSensorSpec::counts_per_volt() const noexcept {
  return front_end_gain * full_scale_counts() / adc_ref_v;
}

std::int32_t TorqueSensorSpec::counts(double volts) const noexcept {
  const double c = std::clamp(volts * counts_per_volt(), 0.0, full_scale_counts());
  return static_cast<std::int32_t>(std::lround(c));
}

double TorqueSensorSpec::volts_at(double torque_nm) const noexcept {
  const double t = std::clamp(torque_nm, 0.0, max_torque_nm);
  if (calibration_points < 2) return zero_v + gain_v_per_nm * t;
  for (std::size_t i = 1; i < calibration_points; ++i) {
    const TorqueSensorPoint& a = calibration[i - 1];
    const TorqueSensorPoint& b = calibration[i];
    if (t <= b.torque_nm || i + 1 == calibration_points)
      return a.volts + (b.volts - a.volts) * (t - a.torque_nm) / (b.torque_nm - a.torque_nm);
  }
  return calibration[calibration_points - 1].volts;
}

TorqueSensorSpec product_torque_sensor() noexcept { return TorqueSensorSpec{}; }

TorqueSensorSpec ho_lab_torque_sensor() noexcept {
  TorqueSensorSpec s;
  s.front_end_gain = 1.0;
  return s;
}

namespace {
bool finite_positive(double v) noexcept { return std::isfinite(v) && v > 0.0; }
}  // namespace

const char* torque_sensor_error(const TorqueSensorSpec& s) noexcept {
  if (s.adc_bits < 8 || s.adc_bits > 16) return "adc_bits must be 8..16";
  if (!finite_positive(s.adc_ref_v)) return "adc_ref_v must be > 0";
  if (!finite_positive(s.front_end_gain) || s.front_end_gain > 1.0)
    return "front_end_gain must be in (0, 1]";
  if (s.calibration_points == 1 || s.calibration_points > law::kMaxCalibrationPoints)
    return "calibration needs 2..8 points (or none: the nominal line)";
  if (s.calibration_points >= 2) {
    if (s.calibration[0].torque_nm != 0.0) return "the first calibration point must be 0 N·m";
    for (std::size_t i = 0; i < s.calibration_points; ++i) {
      const TorqueSensorPoint& p = s.calibration[i];
      if (!std::isfinite(p.volts) || !std::isfinite(p.torque_nm))
        return "calibration values must be finite";
      if (i > 0 && (!(p.volts > s.calibration[i - 1].volts) ||
                    !(p.torque_nm > s.calibration[i - 1].torque_nm)))
        return "calibration points must increase in volts and torque";
    }
  } else {
    if (!std::isfinite(s.zero_v) || s.zero_v <= 0.0) return "zero_v must be > 0";
    if (!finite_positive(s.gain_v_per_nm)) return "gain_v_per_nm must be > 0";
    if (!finite_positive(s.max_torque_nm)) return "max_torque_nm must be > 0";
  }
  const TorqueSensorSpec& c = s;
  const double zero_v = c.calibration_points >= 2 ? c.calibration[0].volts : c.zero_v;
  const double top_v = c.calibration_points >= 2 ? c.calibration[c.calibration_points - 1].volts
                                                 : c.zero_v + c.gain_v_per_nm * c.max_torque_nm;
  if (!std::isfinite(s.zero_tolerance_v) || s.zero_tolerance_v < 0.0)
    return "zero_tolerance_v must be >= 0";
  if (!std::isfinite(s.open_below_v) || !(s.open_below_v <= zero_v - s.zero_tolerance_v))
    return "open_below_v must be at or below the lowest plausible zero (zero_v - zero_tolerance_v)";
  if (!std::isfinite(s.short_above_v) || !(s.short_above_v > top_v))
    return "short_above_v must be above the sensor's top (the voltage at max torque)";
  if (!(top_v * s.counts_per_volt() < s.full_scale_counts() + 0.5))
    return "the sensor's top is beyond the ADC's full scale (front_end_gain or adc_ref_v too "
           "small)";
  if (s.counts(s.open_below_v) >= s.counts(zero_v - s.zero_tolerance_v) ||
      s.counts(zero_v) >= s.counts(top_v))
    return "the ADC has too few counts per volt for these windows";
  if (!std::isfinite(s.drift_band_nm) || s.drift_band_nm < 0.0) return "drift_band_nm must be >= 0";
  if (!std::isfinite(s.drift_rate_nm_s) || s.drift_rate_nm_s < 0.0)
    return "drift_rate_nm_s must be >= 0";
  return nullptr;
}

bool apply_torque_sensor(const TorqueSensorSpec& s, ConditioningParams& p) noexcept {
  if (torque_sensor_error(s) != nullptr) return false;
  const double cpv = s.counts_per_volt();
  const std::int32_t fs = static_cast<std::int32_t>(s.full_scale_counts());
  const bool table = s.calibration_points >= 2;
  const double zero_v = table ? s.calibration[0].volts : s.zero_v;
  p.open_below_counts = static_cast<std::uint16_t>(s.counts(s.open_below_v));
  const std::int32_t short_counts = s.counts(s.short_above_v);
  p.short_above_counts = static_cast<std::uint16_t>(short_counts >= fs ? fs - 1 : short_counts);
  p.nominal_zero_counts = s.counts(zero_v);
  p.zero_min_counts = s.counts(zero_v - s.zero_tolerance_v);
  p.zero_max_counts = s.counts(zero_v + s.zero_tolerance_v);
  // Table points are counts ABOVE the zero: the voltage difference converted once (not the
  // difference of two rounded counts), so a point is at most 0.5 count off its line.
  if (table) {
    p.calibration_points = s.calibration_points;
    for (std::size_t i = 0; i < s.calibration_points; ++i) {
      p.calibration[i].counts_above_zero =
          static_cast<std::int32_t>(std::lround((s.calibration[i].volts - zero_v) * cpv));
      p.calibration[i].torque_nm = s.calibration[i].torque_nm;
    }
  } else {
    // The line as three points (0, half, top): the table's shape for a linear sensor.
    p.calibration_points = 3;
    for (std::size_t i = 0; i < 3; ++i) {
      const double t = s.max_torque_nm * static_cast<double>(i) / 2.0;
      p.calibration[i].counts_above_zero =
          static_cast<std::int32_t>(std::lround(s.gain_v_per_nm * t * cpv));
      p.calibration[i].torque_nm = t;
    }
  }
  for (std::size_t i = p.calibration_points; i < law::kMaxCalibrationPoints; ++i)
    p.calibration[i] = {};
  // Counts per N·m at the zero (first segment): the drift band and rate are small torques.
  const double counts_per_nm =
      static_cast<double>(p.calibration[1].counts_above_zero) / p.calibration[1].torque_nm;
  p.drift_band_counts = static_cast<std::int32_t>(std::lround(s.drift_band_nm * counts_per_nm));
  p.drift_rate_x256_per_s =
      static_cast<std::int32_t>(std::lround(s.drift_rate_nm_s * counts_per_nm * 256.0));
  return true;
}

}  // namespace ebike::flt
