// SPPT, Ho et al. eq (14): T_M = rated × T_pdl / T_pdl_peak with the peak tracked by crank angle.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class SpptTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::Sppt law_{params_};
  // One full turn of Ho's rectified sine at 6 rad/s, 1 kHz.
  void pedal_one_turn(double peak_nm) {
    Scenario s;
    s.peak_nm = peak_nm;
    s.steps = 1048;  // 2π / (6 rad/s × 1 ms)
    for (const auto& in : make_scenario(s)) law_.step(in);
  }
};

// GIVEN a turn with a 47 N·m peak WHEN pedalling on THEN T_M = 45 × T_pdl / 47 at every sample
TEST_F(SpptTest, ProportionalToPedalTorqueOverTrackedPeak) {
  pedal_one_turn(47.0);
  EXPECT_NEAR(law_.peak_nm(), 47.0, 0.01);
  for (double t : {5.0, 20.0, 33.0, 47.0}) {
    const double out = law_.step(input(t, 1.0, 6.0)).motor_torque_nm;
    EXPECT_NEAR(out, 45.0 * t / law_.peak_nm(), 1e-12);
  }
  EXPECT_NEAR(law_.step(input(47.0, 1.0, 6.0)).motor_torque_nm, 45.0, 0.01);
}

// GIVEN a turn at 80 N·m then two turns at 40 N·m WHEN the tracker forgets THEN the peak follows to 40 within one turn
TEST_F(SpptTest, PeakForgetsAfterOneRevolution) {
  pedal_one_turn(80.0);
  EXPECT_NEAR(law_.peak_nm(), 80.0, 0.05);
  pedal_one_turn(40.0);
  pedal_one_turn(40.0);
  EXPECT_NEAR(law_.peak_nm(), 40.0, 0.05);
}

// GIVEN light pedalling below the 15 N·m floor WHEN stepped THEN the peak is the floor: T_M = 45 × T / 15
TEST_F(SpptTest, PeakNeverBelowFloor) {
  pedal_one_turn(6.0);
  EXPECT_DOUBLE_EQ(law_.peak_nm(), 15.0);
  EXPECT_NEAR(law_.step(input(6.0, 1.0, 6.0)).motor_torque_nm, 45.0 * 6.0 / 15.0, 1e-12);
}

// GIVEN backward pedalling or level 0 WHEN torque is applied THEN no assist
TEST_F(SpptTest, NoAssistBackwardsOrOff) {
  pedal_one_turn(47.0);
  EXPECT_EQ(law_.step(input(30.0, 1.0, -2.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(30.0, 1.0, 6.0, 5.0, 0)).motor_torque_nm, 0.0);
  EXPECT_GT(law_.step(input(30.0, 1.0, 6.0)).motor_torque_nm, 0.0);
}

// GIVEN a sensor spike far above the peak WHEN stepped THEN the output is the rated torque, never more
TEST_F(SpptTest, ClampedToRated) {
  pedal_one_turn(47.0);
  EXPECT_LE(law_.step(input(250.0, 1.0, 6.0)).motor_torque_nm, 45.0);
  EXPECT_DOUBLE_EQ(law_.step(input(250.0, 1.0, 6.0)).motor_torque_nm, 45.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees within 3 LSB-derived 1e-5 N·m
TEST_F(SpptTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::Sppt, fixed::Sppt>>(round_trip(params_), params_,
                                                               make_mixed_ride())),
            1e-5);
}

}  // namespace
}  // namespace ebike::law_test
