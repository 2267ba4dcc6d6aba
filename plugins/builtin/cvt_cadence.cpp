// The built-in CVT strategy plugin "cvt_cadence": the cadence / support law of the power-split
// CVT (seed 002 sec. 3.3), float and fixed, with the rider's assist level and brake applied to
// the MG2 support (conventions: ebike/plugin/builtin/cvt_cadence.hpp). This is the host-side
// half (descriptor, create with the double -> Q conversion, the f64 path); the fixed path is
// cvt_cadence_fixed.cpp, linked into the same module.
#include "ebike/plugin/builtin/cvt_cadence.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "ebike/cvt/control.hpp"
#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/builtin/cvt_cadence_fixed.hpp"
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

// True when dt is a tick period the law may be derived for (cvt_cadence.hpp, "Tick period").
bool acceptable_tick(double dt_s, double torque_rate_tau_s) noexcept {
  return std::isfinite(dt_s) && dt_s >= cc::kMinTickS && dt_s <= cc::kMaxTickS &&
         dt_s <= torque_rate_tau_s;
}

class FloatInstance final : public ebike::plugin::Instance {
 public:
  FloatInstance(const cc::Params& law_params, double mg2_cap_nm) noexcept
      : params_(law_params), law_(law_params), mg2_cap_nm_(mg2_cap_nm) {
    for (std::uint8_t k = 0; k <= cc::kMaxLevel; ++k) scale_[k] = cc::level_scale(k);
  }
  int reset_cvt_f64(const ebike_cvt_seed_f64& seed) noexcept override {
    const ebike::pluginhost::CvtInputFloat last = abi::from_c(seed.last_input);
    if (!acceptable_tick(last.dt_s, params_.torque_rate_tau_s)) return cc::kUnsupportedTick;
    follow_tick(last.dt_s);
    law_.reset(last.estimate);
    return ebike::plugin::kOk;
  }
  int step_cvt_f64(const ebike_cvt_input_f64& in, ebike_cvt_output_f64& out) noexcept override {
    const ebike::pluginhost::CvtInputFloat x = abi::from_c(in);
    if (!acceptable_tick(x.dt_s, params_.torque_rate_tau_s)) {
      out = abi::to_c(ebike::cvt::Command{});
      return cc::kUnsupportedTick;
    }
    // A new tick period re-engages the law from this Estimate (bumpless, as a strategy swap).
    if (follow_tick(x.dt_s)) law_.reset(x.estimate);
    ebike::cvt::Command c = law_.step(x.estimate);
    // The law's output is finite and within 3 x the cap; the scale is at most 5/3.
    double mg2 = 0.0;
    if (!x.brake) mg2 = c.mg2_torque_target_nm * scale_[cc::bounded_level(x.assist_level)];
    if (mg2 > mg2_cap_nm_) mg2 = mg2_cap_nm_;
    if (mg2 < -mg2_cap_nm_) mg2 = -mg2_cap_nm_;
    c.mg2_torque_target_nm = mg2;
    out = abi::to_c(c);
    return ebike::plugin::kOk;
  }

 private:
  // Rebuilds the law for dt when it is acceptable and differs from the dt it was built for by
  // more than 1/1024 (the fixed twin's rule); no allocation (the law is a value).
  bool follow_tick(double dt_s) noexcept {
    if (!acceptable_tick(dt_s, params_.torque_rate_tau_s)) return false;
    const double derived = params_.dt_s;
    if (!(std::fabs(dt_s - derived) * static_cast<double>(cc::kTickToleranceInverse) > derived))
      return false;
    params_.dt_s = dt_s;
    law_ = ebike::cvt::CadenceController(params_);
    return true;
  }

  cc::Params params_;  // dt_s: the tick period law_ is derived for
  ebike::cvt::CadenceController law_;
  double mg2_cap_nm_;
  std::array<double, cc::kMaxLevel + 1> scale_{};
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
    cc::FixedInstance::Scale scale{};
    for (std::uint8_t k = 0; k <= cc::kMaxLevel; ++k)
      scale[k] = ebike::fixed::from_double<ebike::fixed::Q1_30>(cc::level_scale(k));
    // The per-second rates behind the per-tick constants (the float law's constructor,
    // core_float/src/cvt_control.cpp), for re-deriving them at another tick period.
    cc::FixedRates rates{};
    rates.rise_rad_s2 = ebike::fixed::from_double<fc::Q12_19>(
        p.omega_opt_rad_s * ebike::cvt::detail::velocity_scaling(p, p.v_fix_mps) /
        p.build_up_time_s);
    rates.fall_rad_s2 = ebike::fixed::from_double<fc::Q12_19>(p.omega_opt_rad_s / p.stop_time_s);
    rates.fallback_rad_s2 = ebike::fixed::from_double<fc::Q12_19>(p.step_through_fallback_rad_s2);
    rates.inv_stop_tau = ebike::fixed::from_double<ebike::fixed::Q8_23>(1.0 / p.stop_filter_tau_s);
    return std::make_unique<cc::FixedInstance>(ebike::fixed::host::to_fixed(p),
                                               ebike::fixed::from_double<fc::Duration>(p.dt_s),
                                               rates, cap, scale);
  }
  throw std::invalid_argument("unknown numeric " + std::to_string(numeric));
}

constexpr ebike_plugin_descriptor kDescriptor = ebike::plugin::make_cvt_descriptor<&make>(
    "cvt_cadence", EBIKE_BUILTIN_VERSION,
    "Heidbuchel sec. 3.3: power-split CVT cadence law (MG1) and support f_s (MG2) x level/3",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED, kDescs.data(),
    static_cast<std::uint32_t>(kDescs.size()));

}  // namespace

// The key function of the fixed instance (ebike/plugin/builtin/cvt_cadence_fixed.hpp): its
// vtable and deleting destructor live in this object, not in the fixed path's.
ebike::builtin::cvt_cadence::FixedInstance::~FixedInstance() = default;

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
