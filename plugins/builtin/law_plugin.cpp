// One built-in strategy plugin: the law named by EBIKE_BUILTIN_LAW (set per module by
// plugins/builtin/CMakeLists.txt), float and fixed, through the generic adapter. This is the
// host-side half (descriptor, create with the double -> Q conversion, the f64 path); the fixed
// path is law_plugin_fixed.cpp, linked into the same module.
#include "ebike/plugin/builtin/law_plugin.hpp"

#include "ebike/plugin/builtin/fixed_instance.hpp"

namespace {
constexpr std::size_t kLawIndex = ebike::builtin::law_index(EBIKE_BUILTIN_LAW);
static_assert(kLawIndex < ebike::flt::AllLaws::size, "EBIKE_BUILTIN_LAW names no law of the cores");
static_assert(ebike::builtin::fixed_law_index(EBIKE_BUILTIN_LAW) == kLawIndex,
              "law_plugin_fixed.cpp instantiates the fixed path of the same law");
using Plugin = ebike::builtin::LawPlugin<ebike::builtin::PairAt<kLawIndex>>;
using FixedLaw = ebike::builtin::PairAt<kLawIndex>::fixed_law;
}  // namespace

// Defined and instantiated in law_plugin_fixed.cpp (no floating point there); never here.
extern template int ebike::builtin::FixedInstance<FixedLaw>::reset_q(const ebike_seed_q&) noexcept;
extern template int ebike::builtin::FixedInstance<FixedLaw>::step_q(const ebike_input_q&,
                                                                    ebike_output_q&) noexcept;

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &Plugin::descriptor; }
