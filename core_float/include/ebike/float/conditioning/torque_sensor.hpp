// One description of an analogue torque sensor and the ADC front end that reads it, from
// which both the simulator's sensor model (ebike/sim/sensors.hpp: sim::analog_torque_sensor)
// and the conditioning stage's count thresholds and calibration table
// (apply_torque_sensor) are derived, so that the two cannot disagree about volts per count.
//
// Conventions
// - Volts at the SENSOR's output (before the front end); the ADC sees volts × front_end_gain
//   (a resistive divider: 3.3/5 brings a 5 V-supplied sensor into a 3.3 V ADC).
// - counts(v) = round(v × front_end_gain × (2^adc_bits − 1) / adc_ref_v), saturating at the
//   ADC's full scale; 0 V reads 0 counts.
// - Torque in N·m at the crank axle, both legs; the sensor reads no backward torque.
// - Host/configuration side (doubles), called once at start-up: no per-tick use. No heap,
//   no exceptions, no I/O (platform-free like the rest of core_float).
#pragma once

#include <array>
#include <cstdint>

#include "ebike/float/conditioning/stage.hpp"

namespace ebike::flt {

struct TorqueSensorPoint {
  double volts = 0.0;  // sensor output
  double torque_nm = 0.0;
};

struct TorqueSensorSpec {
  // --- The sensor's nominal line (used when no calibration points are given) ---
  double zero_v = 0.7;                // output at 0 N·m (Ho: 0.7 V)
  double gain_v_per_nm = 2.6 / 80.0;  // Ho: 3.3 V at 80 N·m
  double max_torque_nm = 80.0;        // top of the sensor's range (saturates above)
  // --- Per-sensor calibration (optional): up to kMaxCalibrationPoints points of increasing
  //     volts and torque, the first at 0 N·m (its volts are the nominal zero). 0 = the line.
  std::array<TorqueSensorPoint, law::kMaxCalibrationPoints> calibration{};
  std::uint8_t calibration_points = 0;
  // --- Electrical window and zero plausibility (volts at the sensor) ---
  double open_below_v = 0.5;      // below: open wire / lost supply
  double short_above_v = 3.5;     // above: short to the supply (see apply_torque_sensor)
  double zero_tolerance_v = 0.1;  // learnt zero must lie within zero_v ± this
  // --- Drift tracking, in torque (converted to counts) ---
  double drift_band_nm = 0.94;      // "not pushing": within this of the zero
  double drift_rate_nm_s = 0.0751;  // the zero follows at most this fast (2 counts/s at 819/V)
  // --- ADC front end ---
  int adc_bits = 12;
  double adc_ref_v = 3.3;             // ADC range [0, adc_ref_v]
  double front_end_gain = 3.3 / 5.0;  // divider between sensor and ADC (1 = direct)

  [[nodiscard]] double full_scale_counts() const noexcept;
  [[nodiscard]] double counts_per_volt() const noexcept;  // sensor volts → ADC counts
  [[nodiscard]] std::int32_t counts(double volts) const noexcept;
  // The sensor's output at `torque_nm` on its nominal line (or calibration table).
  [[nodiscard]] double volts_at(double torque_nm) const noexcept;
};

// The product's default: Ho's sensor (0.7–3.3 V ↔ 0–80 N·m, seed-notes 000) supplied at 5 V,
// through a 3.3/5 divider into a 12-bit 3.3 V ADC = 819 counts per sensor volt. A short to the
// 5 V supply reads full scale (4095), a saturated sensor ≤ 3.5 V (2867): told apart.
// law::ConditioningParams' defaults are exactly apply_torque_sensor(product_torque_sensor()).
[[nodiscard]] TorqueSensorSpec product_torque_sensor() noexcept;
// Ho's lab set-up as the simulator models it (Ho sec. 5): the sensor straight into a 12-bit
// 3.3 V ADC (1241 counts/V). Its top (3.3 V) is the ADC's full scale, so a short to a supply
// at or above 3.3 V reads like saturation: see apply_torque_sensor.
[[nodiscard]] TorqueSensorSpec ho_lab_torque_sensor() noexcept;

// nullptr when the description is usable, else why not (for configuration errors).
[[nodiscard]] const char* torque_sensor_error(const TorqueSensorSpec& spec) noexcept;

// Sets the stage's torque-sensor fields from the description: open/short windows, nominal
// zero and its plausibility window, calibration table (counts above zero → N·m), drift band
// and rate. Other fields are left alone. When the ADC cannot read short_above_v (its count
// would be at or beyond full scale, as on Ho's direct 3.3 V ADC), a reading AT full scale is
// the short (short_above_counts = full scale − 1): the sensor's last count of range is given
// up so that a short to the supply still zeroes assist in 3 ms rather than reading as 80 N·m.
// Returns false (params unchanged) if torque_sensor_error(spec) is not null.
bool apply_torque_sensor(const TorqueSensorSpec& spec, ConditioningParams& params) noexcept;

}  // namespace ebike::flt
