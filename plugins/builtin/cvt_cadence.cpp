// The built-in CVT strategy plugin "cvt_cadence": the cadence / support law of the power-split
// CVT (seed 002 sec. 3.3), float and fixed, with the rider's assist level and brake applied to
// the MG2 support (conventions: ebike/plugin/builtin/cvt_cadence.hpp).
#include "ebike/plugin/builtin/cvt_cadence.hpp"

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "ebike/cvt/control.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"
#include "ebike/pluginhost/abi_convert.hpp"

namespace {

namespace cc = ebike::builtin::cvt_cadence;
namespace fc = ebike::fixed::cvt;
namespace abi = ebike::pluginhost::abi;

constexpr std::array<ebike_param_desc, cc::kParams.size()> kDescs = [] {
  constexpr cc::Params defaults{};
  std::array<ebike_param_desc, cc::kParams.size()> out{};
  for (std::size_t i = 0; i < cc::kParams.size(); ++i) {
    const cc::ParamSpec& s = cc::kParams[i];
    out[i] = ebike_param_desc{s.name, s.description, s.min_value, s.max_value, defaults.*s.field};
  }
  return out;
}();

std::uint8_t bounded_level(std::uint8_t level) noexcept {
  return level > cc::kMaxLevel ? cc::kMaxLevel : level;
}

class FloatInstance final : public ebike::plugin::Instance {
 public:
  FloatInstance(const cc::Params& law_params, double mg2_cap_nm) noexcept
      : law_(law_params), mg2_cap_nm_(mg2_cap_nm) {
    for (std::uint8_t k = 0; k <= cc::kMaxLevel; ++k) scale_[k] = cc::level_scale(k);
  }
  int reset_cvt_f64(const ebike_cvt_seed_f64& seed) noexcept override {
    law_.reset(abi::from_c(seed.last_input).estimate);
    return ebike::plugin::kOk;
  }
  int step_cvt_f64(const ebike_cvt_input_f64& in, ebike_cvt_output_f64& out) noexcept override {
    const ebike::pluginhost::CvtInputFloat x = abi::from_c(in);
    ebike::cvt::Command c = law_.step(x.estimate);
    // The law's output is finite and within 3 x the cap; the scale is at most 5/3.
    double mg2 = 0.0;
    if (!x.brake) mg2 = c.mg2_torque_target_nm * scale_[bounded_level(x.assist_level)];
    if (mg2 > mg2_cap_nm_) mg2 = mg2_cap_nm_;
    if (mg2 < -mg2_cap_nm_) mg2 = -mg2_cap_nm_;
    c.mg2_torque_target_nm = mg2;
    out = abi::to_c(c);
    return ebike::plugin::kOk;
  }

 private:
  ebike::cvt::CadenceController law_;
  double mg2_cap_nm_;
  std::array<double, cc::kMaxLevel + 1> scale_{};
};

class FixedInstance final : public ebike::plugin::Instance {
 public:
  FixedInstance(const fc::CadenceControlParams& law_params, fc::Torque mg2_cap,
                const std::array<ebike::fixed::Q1_30, cc::kMaxLevel + 1>& scale) noexcept
      : law_(law_params), mg2_cap_(mg2_cap), scale_(scale) {}
  int reset_cvt_q(const ebike_cvt_seed_q& seed) noexcept override {
    law_.reset(abi::from_c(seed.last_input).estimate);
    return ebike::plugin::kOk;
  }
  int step_cvt_q(const ebike_cvt_input_q& in, ebike_cvt_output_q& out) noexcept override {
    const ebike::pluginhost::CvtInputFixed x = abi::from_c(in);
    fc::Command c = law_.step(x.estimate);
    fc::Torque mg2{};
    if (!x.brake) {
      // Q8_23 x Q1_30 into Q8_23: exact at level 3 (scale 2^30), saturating at ±256 N·m
      // only where the cap below clamps anyway.
      mg2 = ebike::fixed::mul<fc::Torque>(c.mg2_torque_target_nm,
                                          scale_[bounded_level(x.assist_level)]);
    }
    c.mg2_torque_target_nm = ebike::fixed::clamp(mg2, -mg2_cap_, mg2_cap_);
    out = abi::to_c(c);
    return ebike::plugin::kOk;
  }

 private:
  fc::CadenceController law_;
  fc::Torque mg2_cap_;
  std::array<ebike::fixed::Q1_30, cc::kMaxLevel + 1> scale_;
};

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::unique_ptr<ebike::plugin::Instance> make(std::uint32_t numeric, const double* values,
                                              std::uint32_t count) {
  if (count != cc::kParams.size() || values == nullptr) {
    throw std::invalid_argument("expected " + std::to_string(cc::kParams.size()) +
                                " parameter values, got " + std::to_string(count));
  }
  cc::Params p{};
  for (std::size_t i = 0; i < cc::kParams.size(); ++i) p.*cc::kParams[i].field = values[i];
  if (!(p.torque_full_nm >= p.torque_threshold_nm + 0.1)) {
    throw std::invalid_argument(
        "torque_full_nm " + number(p.torque_full_nm) +
        " must be at least torque_threshold_nm + 0.1 = " + number(p.torque_threshold_nm + 0.1));
  }
  const double cap_nm = p.mg2_max_torque_nm;
  p.mg2_max_torque_nm = cc::kInternalMg2Headroom * cap_nm;
  if (numeric == EBIKE_NUMERIC_FLOAT) return std::make_unique<FloatInstance>(p, cap_nm);
  if (numeric == EBIKE_NUMERIC_FIXED) {
    // The cap as the fixed law's own clamp would hold it (Q12_19, fixed/cvt/control.hpp), so
    // that level 3 gives the fixed law's raw words.
    const fc::Torque cap = ebike::fixed::q_cast<fc::Torque>(
        ebike::fixed::q_cast<fc::MotorSpeed>(ebike::fixed::from_double<fc::Torque>(cap_nm)));
    std::array<ebike::fixed::Q1_30, cc::kMaxLevel + 1> scale{};
    for (std::uint8_t k = 0; k <= cc::kMaxLevel; ++k)
      scale[k] = ebike::fixed::from_double<ebike::fixed::Q1_30>(cc::level_scale(k));
    return std::make_unique<FixedInstance>(ebike::fixed::host::to_fixed(p), cap, scale);
  }
  throw std::invalid_argument("unknown numeric " + std::to_string(numeric));
}

constexpr ebike_plugin_descriptor kDescriptor = ebike::plugin::make_cvt_descriptor<&make>(
    "cvt_cadence", EBIKE_BUILTIN_VERSION,
    "Heidbuchel sec. 3.3: power-split CVT cadence law (MG1) and support f_s (MG2) x level/3",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED, kDescs.data(),
    static_cast<std::uint32_t>(kDescs.size()));

}  // namespace

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
