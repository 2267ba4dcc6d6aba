// The fixed-point half of the generic law adapter (ebike/plugin/builtin/law_plugin.hpp): the
// instance that runs a law of fixed::AllLaws on raw Q words. Its fixed path, reset_q and
// step_q, is defined in plugins/builtin/law_plugin_fixed.cpp and explicitly instantiated there
// for the one law of the module; that translation unit contains no floating point and is
// cross-built for aarch64 with -mgeneral-regs-only by codegen_checks/ (docs/codegen.md).
//
// Conventions
// - No floating point in this header or in what it includes (the fixed core, the law
//   interface, the plugin SDK).
// - Split (why: docs/plugins.md, "The fixed path of a plugin"): the constructor (which takes
//   the parameters already converted to Q formats by the host-side create()) is inline here and
//   compiled with the f64 half, together with the vtable and the deleting destructor (which
//   calls operator delete); reset_q / step_q are only declared here, so the f64 half cannot
//   instantiate them and links the fixed translation unit's. The fixed object therefore
//   references the law's code of core_fixed and nothing of the heap.
// - reset_q / step_q never allocate or throw (the laws are noexcept, the conversions copies).
#pragma once

#include <cstddef>
#include <string_view>

#include "ebike/fixed/laws/all.hpp"
#include "ebike/law/params.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"

namespace ebike::builtin {

template <class FixedLaw>
class FixedInstance final : public plugin::Instance {
 public:
  explicit FixedInstance(const law::AssistParams<fixed::Numerics>& p) noexcept : law_(p) {}
  int reset_q(const ebike_seed_q& seed) noexcept override;
  int step_q(const ebike_input_q& in, ebike_output_q& out) noexcept override;

 private:
  FixedLaw law_;
};

// The index of a law in fixed::AllLaws (the same order as flt::AllLaws), AllLaws::size when
// unknown.
constexpr std::size_t fixed_law_index(std::string_view name) noexcept {
  for (std::size_t i = 0; i < fixed::AllLaws::size; ++i) {
    if (fixed::AllLaws::names[i] == name) return i;
  }
  return fixed::AllLaws::size;
}

}  // namespace ebike::builtin
