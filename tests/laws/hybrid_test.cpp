// Hybrid: the larger of power assist and torque assist.
#include <gtest/gtest.h>

#include <algorithm>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class HybridAssistTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN a sweep of speeds and torques WHEN compared with the two single modes THEN hybrid = max of them
TEST_F(HybridAssistTest, LargerOfPowerAndTorque) {
  flt::HybridAssist hybrid{params_};
  flt::PowerAssist power{params_};
  flt::TorqueAssist torque{params_};
  bool power_won = false;
  bool torque_won = false;
  for (double v : {0.5, 3.0, 8.0})
    for (double t : {5.0, 20.0, 40.0}) {
      const auto in = input(t, 1.0, 6.0, v, 2);
      const double p = power.step(in).motor_torque_nm;
      const double q = torque.step(in).motor_torque_nm;
      EXPECT_DOUBLE_EQ(hybrid.step(in).motor_torque_nm, std::max(p, q));
      power_won = power_won || p > q;
      torque_won = torque_won || q > p;
    }
  EXPECT_TRUE(power_won && torque_won);  // the sweep exercises both branches
}

// GIVEN the fixed twin on the read-back params WHEN run on the same ride THEN within 5e-5 N·m
TEST_F(HybridAssistTest, FixedTwinSpotCheck) {
  const auto rt = fixed::host::to_double(fixed::host::to_fixed(params_));
  EXPECT_LE((max_twin_difference<Pair<flt::HybridAssist, fixed::HybridAssist>>(rt, params_,
                                                                               make_mixed_ride())),
            5e-5);
}

}  // namespace
}  // namespace ebike::law_test
