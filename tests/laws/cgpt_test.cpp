// CGPT, Ho et al. eq (17): T_M = rated × (T_ref − T_pdl) / T_pdl_peak, clamped to [0, rated].
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class CgptTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::Cgpt law_{params_};
  void pedal_one_turn() {
    Scenario s;
    s.steps = 1048;
    for (const auto& in : make_scenario(s)) law_.step(in);
  }
};

// GIVEN pedal torque below T_ref = 25 N·m WHEN pedalling THEN the motor fills the gap: 45 × (25 − T) / peak
TEST_F(CgptTest, FillsGapToReference) {
  pedal_one_turn();
  const double peak = law_.peak_nm();
  EXPECT_NEAR(peak, 47.0, 0.01);
  for (double t : {0.0, 10.0, 24.0}) {
    EXPECT_NEAR(law_.step(input(t, 1.0, 6.0)).motor_torque_nm, 45.0 * (25.0 - t) / peak, 1e-12);
  }
}

// GIVEN pedal torque at or above T_ref WHEN pedalling THEN no assist
TEST_F(CgptTest, ZeroAboveReference) {
  pedal_one_turn();
  EXPECT_EQ(law_.step(input(25.0, 1.0, 6.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(40.0, 1.0, 6.0)).motor_torque_nm, 0.0);
}

// GIVEN a standing bike (cadence 0) with no pedal torque WHEN stepped THEN no assist (nobody pedals)
TEST_F(CgptTest, ZeroWhenNotPedalling) {
  EXPECT_EQ(law_.step(input(0.0, 1.0, 0.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(0.0, 1.0, -3.0)).motor_torque_nm, 0.0);
}

// GIVEN a low peak floor and T_ref WHEN the gap ratio exceeds one THEN the output is clamped to rated
TEST_F(CgptTest, ClampedToRated) {
  params_.pedal_peak_floor_nm = 5.0;
  flt::Cgpt law{params_};
  EXPECT_DOUBLE_EQ(law.step(input(0.0, 1.0, 6.0)).motor_torque_nm, 45.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees within 1e-5 N·m
TEST_F(CgptTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::Cgpt, fixed::Cgpt>>(round_trip(params_), params_,
                                                               make_mixed_ride())),
            1e-5);
}

}  // namespace
}  // namespace ebike::law_test
