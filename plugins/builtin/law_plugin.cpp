// One built-in strategy plugin: the law named by EBIKE_BUILTIN_LAW (set per module by
// plugins/builtin/CMakeLists.txt), float and fixed, through the generic adapter.
#include "ebike/plugin/builtin/law_plugin.hpp"

namespace {
constexpr std::size_t kLawIndex = ebike::builtin::law_index(EBIKE_BUILTIN_LAW);
static_assert(kLawIndex < ebike::flt::AllLaws::size, "EBIKE_BUILTIN_LAW names no law of the cores");
using Plugin = ebike::builtin::LawPlugin<ebike::builtin::PairAt<kLawIndex>>;
}  // namespace

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &Plugin::descriptor; }
