// The generic adapter that turns a law of the cores (a float law and its fixed twin, a
// fixed::host::LawPair) into a strategy plugin providing both numerics.
//
// Conventions
// - Parameters: the AssistParams fields the law actually reads, as doubles in SI units (name
//   with the unit, per-level tables as <table>_level1..5), defaults from
//   flt::default_assist_params(); fields a law does not read keep their defaults. Ranges keep
//   every value inside its Q format (numerics.hpp) and away from divisions by zero.
// - The float instance runs the float law on the doubles exactly; the fixed instance
//   (ebike/plugin/builtin/fixed_instance.hpp) gets them converted once with
//   fixed::host::to_fixed in create() (management thread: doubles are fine there) and then runs
//   the fixed law on raw Q words only. Its reset_q / step_q live in law_plugin_fixed.cpp, a
//   translation unit without floating point (checked: docs/codegen.md); this header is the
//   host-side half (descriptor, parameters, create, the float instance).
// - reset/step never allocate or throw (the laws are noexcept; the conversions are copies).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/builtin/fixed_instance.hpp"
#include "ebike/plugin/builtin/law_params.hpp"
#include "ebike/plugin/cxx.hpp"
#include "ebike/pluginhost/abi_convert.hpp"

namespace ebike::builtin {

constexpr const char* description_of(std::string_view law) noexcept {
  if (law == "nmt") return "Ho et al. sec. 4.1: no motor torque (reference)";
  if (law == "ct") return "Ho et al. sec. 4.2: constant torque while pedalling forward";
  if (law == "sppt") return "Ho et al. eq 14: torque proportional to pedal torque over its peak";
  if (law == "dppt")
    return "Ho et al. eqs 15-16: SPPT on the pedal torque delayed by 90 degrees of crank";
  if (law == "cgpt") return "Ho et al. eq 17: torque filling the gap to a reference pedal torque";
  if (law == "proportional") return "Fan ch. 1: motor torque = ratio x rider torque at the wheel";
  if (law == "power") return "power assist: motor power = factor[level] x rider power";
  if (law == "torque") return "torque assist: motor torque = factor[level] x pedal torque";
  if (law == "cadence") return "cadence PAS: fraction[level] x rated torque while pedalling";
  if (law == "emtb") return "eMTB: progressive gain = sensitivity[level] x pedal torque";
  if (law == "hybrid") return "hybrid: the larger of power assist and torque assist";
  if (law == "walk") return "walk assist: a fixed torque while the walk button is held";
  if (law == "dob") return "Fan ch. 4: robust disturbance observer, Q = 1/(s+1)^2, anti-windup";
  if (law == "rc_time")
    return "Fan sec. 5.3: adaptive repetitive control at 2x pedalling frequency";
  if (law == "rc_angle") return "Fan sec. 5.4: robust repetitive control in the pedal-angle domain";
  if (law == "lmi")
    return "Chen et al.: eq 10 equilibrium torque + LMI state feedback to v_d[level]";
  return "";
}

// The index of a law in the cores' registry, AllLaws::size when unknown.
constexpr std::size_t law_index(std::string_view name) noexcept {
  for (std::size_t i = 0; i < flt::AllLaws::size; ++i) {
    if (flt::AllLaws::names[i] == name) return i;
  }
  return flt::AllLaws::size;
}

template <std::size_t I>
using PairAt = fixed::host::LawPair<flt::AllLaws::at<I>, fixed::AllLaws::at<I>>;

template <class FloatLaw>
class FloatInstance final : public plugin::Instance {
 public:
  explicit FloatInstance(const Params& p) noexcept : law_(p) {}
  int reset_f64(const ebike_seed_f64& seed) noexcept override {
    law_.reset(pluginhost::abi::from_c(seed));
    return plugin::kOk;
  }
  int step_f64(const ebike_input_f64& in, ebike_output_f64& out) noexcept override {
    out = pluginhost::abi::to_c(law_.step(pluginhost::abi::from_c(in)));
    return plugin::kOk;
  }

 private:
  FloatLaw law_;
};

template <class Pair>
struct LawPlugin {
  static constexpr FieldList fields = fields_of(Pair::name);
  static_assert(fields.known, "no parameter list for this law: add it to fields_of()");
  static_assert(fields.count <= EBIKE_PLUGIN_MAX_PARAMS);

  static constexpr std::array<ebike_param_desc, fields.count> params = [] {
    constexpr Params defaults = flt::default_assist_params();
    std::array<ebike_param_desc, fields.count> out{};
    for (std::size_t i = 0; i < fields.count; ++i) {
      const ParamSpec& s = spec(fields.ids[i]);
      out[i] = ebike_param_desc{s.name, s.description, s.min_value, s.max_value, s.get(defaults)};
    }
    return out;
  }();

  // The law's parameters: the defaults with the plugin's parameters set from `values`.
  static Params to_params(const double* values, std::uint32_t count) {
    if (count != fields.count || (count > 0 && values == nullptr)) {
      throw std::invalid_argument("expected " + std::to_string(fields.count) +
                                  " parameter values, got " + std::to_string(count));
    }
    Params p = flt::default_assist_params();
    for (std::size_t i = 0; i < fields.count; ++i) spec(fields.ids[i]).set(p, values[i]);
    return p;
  }

  static std::unique_ptr<plugin::Instance> make(std::uint32_t numeric, const double* values,
                                                std::uint32_t count) {
    const Params p = to_params(values, count);
    if (numeric == EBIKE_NUMERIC_FLOAT)
      return std::make_unique<FloatInstance<typename Pair::float_law>>(p);
    if (numeric == EBIKE_NUMERIC_FIXED) {
      return std::make_unique<FixedInstance<typename Pair::fixed_law>>(fixed::host::to_fixed(p));
    }
    throw std::invalid_argument("unknown numeric " + std::to_string(numeric));
  }

  static constexpr ebike_plugin_descriptor descriptor = plugin::make_descriptor<&make>(
      Pair::name.data(), EBIKE_BUILTIN_VERSION, description_of(Pair::name),
      EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED, params.data(),
      static_cast<std::uint32_t>(fields.count));
};

}  // namespace ebike::builtin
