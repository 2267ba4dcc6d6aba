// Every float assist law, as one ordered list. ebike/fixed/laws/all.hpp lists the fixed twins
// in the same order with the same names (checked by tests/laws/registry_test.cpp), so a
// harness can pair them by index: law::LawList<...>::at<I>.
#pragma once

#include "ebike/float/laws/chen.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/float/laws/fan.hpp"
#include "ebike/float/laws/ho.hpp"
#include "ebike/float/laws/standard.hpp"
#include "ebike/law/params.hpp"

namespace ebike::flt {

using AllLaws = law::LawList<Nmt, Ct, Sppt, Dppt, Cgpt, Proportional, PowerAssist, TorqueAssist,
                             CadenceAssist, EmtbAssist, HybridAssist, WalkAssist, FanDob,
                             FanRepetitiveTime, FanRepetitiveAngle, ChenLmi>;

}  // namespace ebike::flt
