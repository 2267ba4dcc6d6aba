// The fixed path of one built-in strategy plugin: reset_q / step_q of the law named by
// EBIKE_BUILTIN_LAW (set per module by plugins/builtin/CMakeLists.txt), explicitly
// instantiated for that law. No floating point: cross-built for aarch64 with
// -mgeneral-regs-only and its object checked for heap / soft-float / libm references
// (codegen_checks/, docs/codegen.md). The rest of the plugin is plugins/builtin/law_plugin.cpp.
#include "ebike/fixed/laws/all.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/builtin/fixed_instance.hpp"
#include "ebike/plugin/cxx.hpp"
#include "ebike/pluginhost/abi_convert_q.hpp"

namespace ebike::builtin {

template <class FixedLaw>
int FixedInstance<FixedLaw>::reset_q(const ebike_seed_q& seed) noexcept {
  law_.reset(pluginhost::abi::from_c(seed));
  return plugin::kOk;
}

template <class FixedLaw>
int FixedInstance<FixedLaw>::step_q(const ebike_input_q& in, ebike_output_q& out) noexcept {
  out = pluginhost::abi::to_c(law_.step(pluginhost::abi::from_c(in)));
  return plugin::kOk;
}

namespace {
constexpr std::size_t kLawIndex = fixed_law_index(EBIKE_BUILTIN_LAW);
static_assert(kLawIndex < fixed::AllLaws::size, "EBIKE_BUILTIN_LAW names no law of the cores");
}  // namespace

template int FixedInstance<fixed::AllLaws::at<kLawIndex>>::reset_q(const ebike_seed_q&) noexcept;
template int FixedInstance<fixed::AllLaws::at<kLawIndex>>::step_q(const ebike_input_q&,
                                                                  ebike_output_q&) noexcept;

}  // namespace ebike::builtin
