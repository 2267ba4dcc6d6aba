// Every fixed-point assist law, as one ordered list: the same order and the same names as
// flt::AllLaws in ebike/float/laws/all.hpp (checked by tests/laws/registry_test.cpp), so that
// fixed::AllLaws::at<I> is the twin of flt::AllLaws::at<I>.
#pragma once

#include "ebike/fixed/laws/chen.hpp"
#include "ebike/fixed/laws/defaults.hpp"
#include "ebike/fixed/laws/fan.hpp"
#include "ebike/fixed/laws/ho.hpp"
#include "ebike/fixed/laws/standard.hpp"
#include "ebike/law/params.hpp"

namespace ebike::fixed {

using AllLaws = law::LawList<Nmt, Ct, Sppt, Dppt, Cgpt, Proportional, PowerAssist, TorqueAssist,
                             CadenceAssist, EmtbAssist, HybridAssist, WalkAssist, FanDob,
                             FanRepetitiveTime, FanRepetitiveAngle, ChenLmi>;

}  // namespace ebike::fixed
