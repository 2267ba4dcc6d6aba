// The parameters of the built-in law plugins: the catalog of every AssistParams field a plugin
// exposes (name with its unit, range, the field it sets) and the fields each law reads. Shared
// by the plugin adapter (law_plugin.hpp: descriptors, create) and ebike-plugin-check (which
// rebuilds a core law's AssistParams from a plugin's parameter values to check that a plugin
// named like a built-in law computes exactly that law: docs/plugins.md, "The checker").
//
// Conventions
// - SI doubles (float numerics), per-level tables as <table>_level1..5; defaults are
//   flt::default_assist_params(). Ranges keep every value inside its Q format (numerics.hpp)
//   and away from divisions by zero. Header-only, constexpr data, no plugin ABI.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string_view>

#include "ebike/float/laws/defaults.hpp"
#include "ebike/law/params.hpp"

namespace ebike::builtin {

using Params = law::AssistParams<flt::Numerics>;
using Table = law::LevelTable<flt::Numerics>;

// One exposed parameter: a scalar field or one level of a per-level table.
struct ParamSpec {
  const char* name;
  const char* description;
  double min_value;
  double max_value;
  double Params::*scalar = nullptr;
  Table Params::*table = nullptr;
  std::size_t level = 0;

  [[nodiscard]] constexpr double get(const Params& p) const noexcept {
    return scalar != nullptr ? p.*scalar : (p.*table)[level];
  }
  constexpr void set(Params& p, double v) const noexcept {
    if (scalar != nullptr) {
      p.*scalar = v;
    } else {
      (p.*table)[level] = v;
    }
  }
};

enum class Id : std::uint8_t {
  kRatedTorque,
  kRatedPower,
  kCtTorque,
  kPeakFloor,
  kCgptRef,
  kStandstill,
  kProportional,
  kDrivetrain,
  kWheelRadius,
  kPowerMinSpeed,
  kCadenceThreshold,
  kBackpedal,
  kPowerFactor1,
  kPowerFactor2,
  kPowerFactor3,
  kPowerFactor4,
  kPowerFactor5,
  kTorqueFactor1,
  kTorqueFactor2,
  kTorqueFactor3,
  kTorqueFactor4,
  kTorqueFactor5,
  kCadenceFraction1,
  kCadenceFraction2,
  kCadenceFraction3,
  kCadenceFraction4,
  kCadenceFraction5,
  kEmtbSensitivity1,
  kEmtbSensitivity2,
  kEmtbSensitivity3,
  kEmtbSensitivity4,
  kEmtbSensitivity5,
  kEmtbMaxGain,
  kWalkTorque,
  kHandoverRate,
  // Chen: LMI velocity controller
  kChenGainSpeed,
  kChenGainIntegral,
  kChenWind,
  kChenRolling,
  kChenCommandRate,
  kChenTargetSpeed1,
  kChenTargetSpeed2,
  kChenTargetSpeed3,
  kChenTargetSpeed4,
  kChenTargetSpeed5,
  // Fan ch. 4-5: DOB and repetitive control
  kFanEquivMass,
  kFanDamping,
  kFanThrustPerVolt,
  kFanMotorNmPerVolt,
  kFanInputMax,
  kFanRiderThrust,
  kFanDobBandwidth,
  kFanRcSample,
  kFanRcEffort,
  kFanRcAssist,
  kCount
};

// Ranges: torques within ±256 N·m (Q8_23) with headroom, durations below 1 s (Q0_31), lengths
// and speeds bounded away from zero where a law divides by them.
inline constexpr std::array<ParamSpec, static_cast<std::size_t>(Id::kCount)> kCatalog{{
    {"rated_torque_nm", "motor rated torque at the wheel: every output is clamped to [0, rated]",
     0.0, 200.0, &Params::rated_torque_nm},
    {"rated_power_w", "cap of the motor power in the power-based modes", 0.0, 2000.0,
     &Params::rated_power_w},
    {"ct_torque_nm", "constant torque while pedalling forward (Ho et al. sec. 4.2)", 0.0, 200.0,
     &Params::ct_torque_nm},
    {"pedal_peak_floor_nm",
     "lower bound of the tracked pedal-torque peak (bounds the gain rated/peak)", 1.0, 200.0,
     &Params::pedal_peak_floor_nm},
    {"cgpt_ref_torque_nm", "reference pedal torque T_ref of CGPT (Ho et al. eq 17)", 0.0, 200.0,
     &Params::cgpt_ref_torque_nm},
    {"standstill_timeout_s",
     "crank still this long = a new start (DPPT quarter turn without assist)", 0.01, 0.99,
     &Params::standstill_timeout_s},
    {"proportional_ratio", "motor torque per rider torque at the wheel (1 = 1:1)", 0.0, 10.0,
     &Params::proportional_ratio},
    {"drivetrain_ratio", "wheel torque per crank torque of the rider", 0.1, 10.0,
     &Params::drivetrain_ratio},
    {"wheel_radius_m", "wheel radius (wheel angular speed = speed / radius)", 0.1, 1.0,
     &Params::wheel_radius_m},
    {"power_min_speed_mps", "lower bound of the speed used to turn power into torque", 0.1, 10.0,
     &Params::power_min_speed_mps},
    {"cadence_threshold_rad_s", "cadence above which the rider pedals forward", 0.0, 20.0,
     &Params::cadence_threshold_rad_s},
    {"backpedal_cadence_rad_s", "cadence below minus this = pedalling backwards (no assist)", 0.0,
     20.0, &Params::backpedal_cadence_rad_s},
    {"power_factor_level1", "motor power per rider power, level 1", 0.0, 10.0, nullptr,
     &Params::power_factor, 1},
    {"power_factor_level2", "motor power per rider power, level 2", 0.0, 10.0, nullptr,
     &Params::power_factor, 2},
    {"power_factor_level3", "motor power per rider power, level 3", 0.0, 10.0, nullptr,
     &Params::power_factor, 3},
    {"power_factor_level4", "motor power per rider power, level 4", 0.0, 10.0, nullptr,
     &Params::power_factor, 4},
    {"power_factor_level5", "motor power per rider power, level 5", 0.0, 10.0, nullptr,
     &Params::power_factor, 5},
    {"torque_factor_level1", "motor torque per rider torque at the wheel, level 1", 0.0, 10.0,
     nullptr, &Params::torque_factor, 1},
    {"torque_factor_level2", "motor torque per rider torque at the wheel, level 2", 0.0, 10.0,
     nullptr, &Params::torque_factor, 2},
    {"torque_factor_level3", "motor torque per rider torque at the wheel, level 3", 0.0, 10.0,
     nullptr, &Params::torque_factor, 3},
    {"torque_factor_level4", "motor torque per rider torque at the wheel, level 4", 0.0, 10.0,
     nullptr, &Params::torque_factor, 4},
    {"torque_factor_level5", "motor torque per rider torque at the wheel, level 5", 0.0, 10.0,
     nullptr, &Params::torque_factor, 5},
    {"cadence_torque_fraction_level1", "fraction of the rated torque while pedalling, level 1", 0.0,
     1.0, nullptr, &Params::cadence_torque_fraction, 1},
    {"cadence_torque_fraction_level2", "fraction of the rated torque while pedalling, level 2", 0.0,
     1.0, nullptr, &Params::cadence_torque_fraction, 2},
    {"cadence_torque_fraction_level3", "fraction of the rated torque while pedalling, level 3", 0.0,
     1.0, nullptr, &Params::cadence_torque_fraction, 3},
    {"cadence_torque_fraction_level4", "fraction of the rated torque while pedalling, level 4", 0.0,
     1.0, nullptr, &Params::cadence_torque_fraction, 4},
    {"cadence_torque_fraction_level5", "fraction of the rated torque while pedalling, level 5", 0.0,
     1.0, nullptr, &Params::cadence_torque_fraction, 5},
    {"emtb_sensitivity_per_nm_level1", "eMTB gain per N·m of pedal torque, level 1", 0.0, 1.0,
     nullptr, &Params::emtb_sensitivity_per_nm, 1},
    {"emtb_sensitivity_per_nm_level2", "eMTB gain per N·m of pedal torque, level 2", 0.0, 1.0,
     nullptr, &Params::emtb_sensitivity_per_nm, 2},
    {"emtb_sensitivity_per_nm_level3", "eMTB gain per N·m of pedal torque, level 3", 0.0, 1.0,
     nullptr, &Params::emtb_sensitivity_per_nm, 3},
    {"emtb_sensitivity_per_nm_level4", "eMTB gain per N·m of pedal torque, level 4", 0.0, 1.0,
     nullptr, &Params::emtb_sensitivity_per_nm, 4},
    {"emtb_sensitivity_per_nm_level5", "eMTB gain per N·m of pedal torque, level 5", 0.0, 1.0,
     nullptr, &Params::emtb_sensitivity_per_nm, 5},
    {"emtb_max_gain", "upper bound of the eMTB gain", 0.0, 10.0, &Params::emtb_max_gain},
    {"walk_torque_nm", "torque while the walk button is held (the limiter caps 6 km/h)", 0.0, 50.0,
     &Params::walk_torque_nm},
    {"handover_rate_per_s", "hand-over blend rate: a switch to this law completes in 1/rate s", 0.1,
     200.0, &Params::handover_rate_per_s},
    // Chen: the law keeps |v| <= 32 m/s and |v − v_d| <= 48 m/s, so |k1| <= 5 and c_w <= 0.2
    // keep every product within Q8_23 (±256 N·m); v_d is bounded to 15 m/s (Q4_27).
    {"chen_gain_speed_nm_s_per_m", "LMI law: k1, torque per m/s of v - v_d (Chen eq 31)", -5.0, 0.0,
     &Params::chen_gain_speed_nm_s_per_m},
    {"chen_gain_integral_nm_per_m", "LMI law: k2, torque per m of integral(v_d - v) (Chen eq 31)",
     0.0, 5.0, &Params::chen_gain_integral_nm_per_m},
    {"chen_wind_nm_s2_per_m2", "LMI law: eq 10 wind torque per (m/s)^2", 0.0, 0.2,
     &Params::chen_wind_nm_s2_per_m2},
    {"chen_rolling_torque_nm", "LMI law: eq 10 nominal tyre resistance torque", 0.0, 50.0,
     &Params::chen_rolling_torque_nm},
    {"chen_command_rate_per_s", "LMI law: v_d low-pass rate (step reached in 1/rate s)", 0.01,
     100.0, &Params::chen_command_rate_per_s},
    {"chen_target_speed_mps_level1", "LMI law: v_d at level 1", 0.0, 15.0, nullptr,
     &Params::chen_target_speed_mps, 1},
    {"chen_target_speed_mps_level2", "LMI law: v_d at level 2", 0.0, 15.0, nullptr,
     &Params::chen_target_speed_mps, 2},
    {"chen_target_speed_mps_level3", "LMI law: v_d at level 3", 0.0, 15.0, nullptr,
     &Params::chen_target_speed_mps, 3},
    {"chen_target_speed_mps_level4", "LMI law: v_d at level 4", 0.0, 15.0, nullptr,
     &Params::chen_target_speed_mps, 4},
    {"chen_target_speed_mps_level5", "LMI law: v_d at level 5", 0.0, 15.0, nullptr,
     &Params::chen_target_speed_mps, 5},
    // Fan: M ≥ 10 and B ≤ 10 keep α = B/M < 1 (Q1_30) and 1/b ≈ M/T ≤ 2.5e4 (Q16_15); N ≥ 5 keeps
    // 1/N in Q1_30 and N/(K K_t/R) ≤ 200 (Q8_23); K K_t/R ≤ 10 keeps r_F = (K K_t/R)/N < 2 (Q1_30).
    {"fan_equiv_mass_kg", "Fan laws: nominal M_eq = m + J/r_F^2 of eq 3.15 in m/s form", 10.0,
     250.0, &Params::fan_equiv_mass_kg},
    {"fan_damping_n_s_m", "Fan laws: nominal B_v = B/r_F^2 + K_b K_t/(R r_F^2) + D", 0.01, 10.0,
     &Params::fan_damping_n_s_m},
    {"fan_thrust_per_volt_n_v", "Fan laws: N_n = K K_t/(R r_F), thrust per driver volt", 5.0, 100.0,
     &Params::fan_thrust_per_volt_n_v},
    {"fan_motor_nm_per_v", "Fan laws: K K_t/R, hub torque per driver volt", 0.5, 10.0,
     &Params::fan_motor_nm_per_v},
    {"fan_input_max_v", "Fan laws: driver input saturation (Fig. 4.10)", 0.5, 10.0,
     &Params::fan_input_max_v},
    {"fan_rider_thrust_per_nm", "Fan laws: rider thrust per crank torque (chain ratio / r_R)", 0.1,
     20.0, &Params::fan_rider_thrust_per_nm},
    {"fan_dob_bandwidth_rad_s", "DOB: Q(s) = (w/(s+w))^2 (eq 4.23: w = 1)", 0.05, 10.0,
     &Params::fan_dob_bandwidth_rad_s},
    {"fan_rc_sample_s", "time-domain RC sample period T_s", 0.01, 0.5, &Params::fan_rc_sample_s},
    {"fan_rc_effort", "RC laws: share of the repetitive correction applied (Fan: 0.2)", 0.0, 2.0,
     &Params::fan_rc_effort},
    {"fan_rc_assist_ratio", "RC laws: k_assist, DC assist per rider force", 0.0, 5.0,
     &Params::fan_rc_assist_ratio},
}};

constexpr const ParamSpec& spec(Id id) noexcept { return kCatalog[static_cast<std::size_t>(id)]; }

inline constexpr std::size_t kMaxLawParams = 24;

struct FieldList {
  std::array<Id, kMaxLawParams> ids{};
  std::size_t count = 0;
  bool known = true;
  constexpr void add(std::initializer_list<Id> more) noexcept {
    for (Id id : more) ids[count++] = id;
  }
  constexpr void add_levels(Id first) noexcept {
    for (std::size_t l = 0; l < law::kMaxAssistLevel; ++l) {
      ids[count++] = static_cast<Id>(static_cast<std::size_t>(first) + l);
    }
  }
};

// The fields each law reads (core_float/src/law_*.cpp); every law's output stage reads the
// rated torque (clamp) and the hand-over rate.
constexpr FieldList fields_of(std::string_view law) noexcept {
  FieldList f;
  f.add({Id::kRatedTorque, Id::kHandoverRate});
  if (law == "nmt") {
  } else if (law == "ct") {
    f.add({Id::kCtTorque, Id::kCadenceThreshold});
  } else if (law == "sppt") {
    f.add({Id::kPeakFloor, Id::kBackpedal});
  } else if (law == "dppt") {
    f.add({Id::kPeakFloor, Id::kBackpedal, Id::kCadenceThreshold, Id::kStandstill});
  } else if (law == "cgpt") {
    f.add({Id::kPeakFloor, Id::kCgptRef, Id::kCadenceThreshold});
  } else if (law == "proportional") {
    f.add({Id::kBackpedal, Id::kProportional, Id::kDrivetrain});
  } else if (law == "power") {
    f.add({Id::kBackpedal, Id::kRatedPower, Id::kPowerMinSpeed, Id::kWheelRadius});
    f.add_levels(Id::kPowerFactor1);
  } else if (law == "torque") {
    f.add({Id::kBackpedal, Id::kDrivetrain});
    f.add_levels(Id::kTorqueFactor1);
  } else if (law == "cadence") {
    f.add({Id::kCadenceThreshold});
    f.add_levels(Id::kCadenceFraction1);
  } else if (law == "emtb") {
    f.add({Id::kBackpedal, Id::kDrivetrain, Id::kEmtbMaxGain});
    f.add_levels(Id::kEmtbSensitivity1);
  } else if (law == "hybrid") {
    f.add({Id::kBackpedal, Id::kRatedPower, Id::kPowerMinSpeed, Id::kWheelRadius, Id::kDrivetrain});
    f.add_levels(Id::kPowerFactor1);
    f.add_levels(Id::kTorqueFactor1);
  } else if (law == "walk") {
    f.add({Id::kWalkTorque});
  } else if (law == "dob") {
    f.add({Id::kCadenceThreshold, Id::kFanEquivMass, Id::kFanDamping, Id::kFanThrustPerVolt,
           Id::kFanMotorNmPerVolt, Id::kFanInputMax, Id::kFanRiderThrust, Id::kFanDobBandwidth});
  } else if (law == "rc_time") {
    f.add({Id::kCadenceThreshold, Id::kFanEquivMass, Id::kFanDamping, Id::kFanThrustPerVolt,
           Id::kFanMotorNmPerVolt, Id::kFanInputMax, Id::kFanRiderThrust, Id::kFanRcSample,
           Id::kFanRcEffort, Id::kFanRcAssist});
  } else if (law == "rc_angle") {
    f.add({Id::kCadenceThreshold, Id::kStandstill, Id::kFanEquivMass, Id::kFanDamping,
           Id::kFanThrustPerVolt, Id::kFanMotorNmPerVolt, Id::kFanInputMax, Id::kFanRiderThrust,
           Id::kFanRcEffort, Id::kFanRcAssist});
  } else if (law == "lmi") {
    f.add({Id::kChenGainSpeed, Id::kChenGainIntegral, Id::kChenWind, Id::kChenRolling,
           Id::kChenCommandRate});
    f.add_levels(Id::kChenTargetSpeed1);
  } else {
    f.known = false;
  }
  return f;
}

}  // namespace ebike::builtin
