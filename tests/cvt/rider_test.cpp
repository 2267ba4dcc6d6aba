// ebike/cvt/rider.hpp: the three torque shapes of seed 002 and their estimator-form
// equivalents, cadence feedback, the programme (sudden stop, blend, backpedal, standing) and
// no NaN on extreme inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "ebike/cvt/rider.hpp"

namespace ebike::cvt {
namespace {

constexpr double kPi = std::numbers::pi;

class RiderTest : public ::testing::Test {
 protected:
  static double mean_over_turn(const ShapeParams& s) {
    constexpr int kN = 3600;
    double sum = 0.0;
    for (int i = 0; i < kN; ++i) {
      sum += shape_torque_nm(s, 2.0 * kPi * (i + 0.5) / kN);
    }
    return sum / kN;
  }
  static RiderSegment segment(double start_s, RiderAction a, double transition_s = 0.0) {
    RiderSegment s;
    s.start_s = start_s;
    s.action = a;
    s.transition_s = transition_s;
    return s;
  }
};

// GIVEN Wilberts' shape with a 20 N m mean WHEN evaluated over a turn THEN its mean is 20, its minimum 0.26 * 20 at the dead centres and its maximum 1.74 * 20 with the crank horizontal
TEST_F(RiderTest, WilbertsShape) {
  const ShapeParams s{TorqueShape::kWilberts, 20.0, 0.0, 0.0};
  EXPECT_NEAR(mean_over_turn(s), 20.0, 1e-9);
  EXPECT_NEAR(shape_torque_nm(s, 0.0), 0.26 * 20.0, 1e-12);
  EXPECT_NEAR(shape_torque_nm(s, kPi), 0.26 * 20.0, 1e-12);
  EXPECT_NEAR(shape_torque_nm(s, 0.5 * kPi), 1.74 * 20.0, 1e-12);
}

// GIVEN Deruyter's shape WHEN evaluated THEN it spans |T_off| .. T_max + |T_off|, its offset takes the sign of T_max, and its mean is T_max / 2 + |T_off|
TEST_F(RiderTest, DeruyterShape) {
  const ShapeParams s{TorqueShape::kDeruyter, 30.0, -5.0, -0.5 * kPi};
  EXPECT_NEAR(shape_torque_nm(s, 0.0), 5.0, 1e-12);         // 2*0 - pi/2: sine at -1
  EXPECT_NEAR(shape_torque_nm(s, 0.5 * kPi), 35.0, 1e-12);  // sine at +1
  EXPECT_NEAR(mean_over_turn(s), 20.0, 1e-9);
  const ShapeParams neg{TorqueShape::kDeruyter, -10.0, 4.0, 0.0};
  EXPECT_NEAR(shape_torque_nm(neg, 0.25 * kPi), -10.0 - 4.0, 1e-12);
}

// GIVEN the ch. 8 shape WHEN evaluated THEN it is T_ampl sin(2 (theta + phi)) + T_offset with mean T_offset
TEST_F(RiderTest, Ch8Shape) {
  const ShapeParams s{TorqueShape::kCh8, 12.0, 18.0, 0.3};
  EXPECT_NEAR(mean_over_turn(s), 18.0, 1e-9);
  EXPECT_NEAR(shape_torque_nm(s, 0.25 * kPi - 0.3), 30.0, 1e-12);
  EXPECT_NEAR(shape_torque_nm(s, 0.75 * kPi - 0.3), 6.0, 1e-12);
}

// GIVEN every shape WHEN converted to the estimator's (Deruyter's) parameters THEN the Deruyter waveform with those parameters is the same torque at every angle
TEST_F(RiderTest, DeruyterEquivalentIsTheSameWaveform) {
  const ShapeParams shapes[] = {{TorqueShape::kWilberts, 25.0, 0.0, 0.0},
                                {TorqueShape::kDeruyter, 30.0, 6.0, -0.7},
                                {TorqueShape::kCh8, 10.0, 15.0, 0.4},
                                {TorqueShape::kCh8, 10.0, 3.0, -1.1},
                                {TorqueShape::kConstant, 0.0, 7.0, 0.0}};
  for (const auto& s : shapes) {
    const DeruyterEquivalent e = deruyter_equivalent(s);
    for (double th = -7.0; th < 7.0; th += 0.137) {
      const double deruyter =
          e.max_nm * (0.5 * std::sin(2.0 * th + e.phase_rad) + 0.5) + e.offset_nm;
      EXPECT_NEAR(deruyter, shape_torque_nm(s, th), 1e-9);
    }
  }
}

// GIVEN a pedalling rider WHEN the crank speed rises THEN the push falls linearly to zero at the runaway cadence and is full at rest or backwards
TEST_F(RiderTest, CadenceFeedback) {
  RiderParams p;
  RiderProgram prog;
  RiderSegment s = segment(0.0, RiderAction::kPedal);
  s.shape = ShapeParams{TorqueShape::kConstant, 0.0, 30.0, 0.0};
  prog.then(s);
  const Rider rider(p, prog);
  const double w = p.runaway_cadence_rad_s;
  EXPECT_NEAR(rider.evaluate(1.0, 0.0, 0.0).torque_nm, 30.0, 1e-12);
  EXPECT_NEAR(rider.evaluate(1.0, 0.0, -3.0).torque_nm, 30.0, 1e-12);
  EXPECT_NEAR(rider.evaluate(1.0, 0.0, 0.5 * w).torque_nm, 15.0, 1e-9);
  EXPECT_NEAR(rider.evaluate(1.0, 0.0, 0.5 * w).equivalent.offset_nm, 15.0, 1e-9);
  EXPECT_EQ(rider.evaluate(1.0, 0.0, w).torque_nm, 0.0);
  EXPECT_EQ(rider.evaluate(1.0, 0.0, 3.0 * w).torque_nm, 0.0);
}

// GIVEN a rider pedalling then stopping suddenly (transition 0) WHEN the stop begins THEN the push is gone on that instant, and in a hold the legs resist the crank's motion, bounded
TEST_F(RiderTest, SuddenStopAndHold) {
  RiderParams p;
  RiderProgram prog;
  RiderSegment ride = segment(0.0, RiderAction::kPedal);
  ride.shape = ShapeParams{TorqueShape::kWilberts, 20.0, 0.0, 0.0};
  prog.then(ride).then(segment(2.0, RiderAction::kCoast)).then(segment(3.0, RiderAction::kHold));
  const Rider rider(p, prog);
  EXPECT_GT(rider.evaluate(1.999, 0.5 * kPi, 0.0).torque_nm, 30.0);
  EXPECT_EQ(rider.evaluate(2.0, 0.5 * kPi, 0.0).torque_nm, 0.0);
  EXPECT_NEAR(rider.evaluate(2.5, 0.0, 4.0).torque_nm, -p.leg_damping_nm_s * 4.0, 1e-12);
  EXPECT_NEAR(rider.evaluate(3.5, 0.0, 0.5).torque_nm, -p.hold_damping_nm_s * 0.5, 1e-12);
  EXPECT_NEAR(rider.evaluate(3.5, 0.0, 100.0).torque_nm, -p.hold_max_nm, 1e-12);
  EXPECT_NEAR(rider.evaluate(3.5, 0.0, -100.0).torque_nm, p.hold_max_nm, 1e-12);
  EXPECT_EQ(rider.evaluate(3.5, 0.0, 0.5).segment, 2u);
}

// GIVEN a segment with a 0.4 s transition WHEN halfway through THEN the torque and brake are the average of the two segments
TEST_F(RiderTest, TransitionBlends) {
  RiderProgram prog;
  RiderSegment a = segment(0.0, RiderAction::kPedal);
  a.shape = ShapeParams{TorqueShape::kConstant, 0.0, 10.0, 0.0};
  RiderSegment b = segment(1.0, RiderAction::kPedal, 0.4);
  b.shape = ShapeParams{TorqueShape::kConstant, 0.0, 30.0, 0.0};
  b.brake_force_n = 100.0;
  prog.then(a).then(b);
  const Rider rider(RiderParams{}, prog);
  const RiderOutput mid = rider.evaluate(1.2, 0.0, 0.0);
  EXPECT_NEAR(mid.torque_nm, 20.0, 1e-12);
  EXPECT_NEAR(mid.brake_force_n, 50.0, 1e-12);
  EXPECT_NEAR(rider.evaluate(1.4, 0.0, 0.0).torque_nm, 30.0, 1e-12);
  EXPECT_EQ(rider.evaluate(0.5, 0.0, 0.0).torque_nm, 10.0);
}

// GIVEN a backpedalling rider WHEN the crank is still or turns forward THEN the push is -T; WHEN it runs backwards THEN the push fades the same way as forward
TEST_F(RiderTest, BackpedalIsNegativeWithFeedback) {
  RiderParams p;
  RiderProgram prog;
  RiderSegment s = segment(0.0, RiderAction::kBackpedal);
  s.push_nm = 25.0;
  prog.then(s);
  const Rider rider(p, prog);
  EXPECT_EQ(rider.evaluate(0.1, 1.0, 0.0).torque_nm, -25.0);
  EXPECT_EQ(rider.evaluate(0.1, 1.0, 5.0).torque_nm, -25.0);
  EXPECT_NEAR(rider.evaluate(0.1, 1.0, -0.5 * p.runaway_cadence_rad_s).torque_nm, -12.5, 1e-9);
}

// GIVEN a rider standing on the forward pedal WHEN the crank is horizontal or at a dead centre THEN the torque is F * l or zero
TEST_F(RiderTest, StandingOnThePedal) {
  RiderParams p;
  RiderProgram prog;
  RiderSegment s = segment(0.0, RiderAction::kStand);
  s.stand_force_n = 800.0;
  prog.then(s);
  const Rider rider(p, prog);
  EXPECT_NEAR(rider.evaluate(0.1, 0.5 * kPi, 0.0).torque_nm, 800.0 * p.crank_length_m, 1e-9);
  EXPECT_NEAR(rider.evaluate(0.1, 1.5 * kPi, 0.0).torque_nm, 800.0 * p.crank_length_m, 1e-9);
  EXPECT_NEAR(rider.evaluate(0.1, 0.0, 0.0).torque_nm, 0.0, 1e-9);
}

// GIVEN NaN, infinite or huge inputs and parameters WHEN the rider is evaluated THEN the torque is finite and bounded
TEST_F(RiderTest, NoNanOnExtremeInputs) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  RiderParams p;
  p.runaway_cadence_rad_s = nan;
  RiderProgram prog;
  RiderSegment s = segment(0.0, RiderAction::kPedal);
  s.shape = ShapeParams{TorqueShape::kCh8, 1e300, inf, nan};
  prog.then(s);
  RiderSegment st = segment(1.0, RiderAction::kStand, inf);
  st.stand_force_n = inf;
  prog.then(st);
  const Rider rider(p, prog);
  for (double t : {nan, inf, -inf, 0.5, 1.5, 1e300}) {
    for (double x : {nan, inf, -inf, 0.0, 1e300}) {
      const RiderOutput o = rider.evaluate(t, x, x);
      EXPECT_TRUE(std::isfinite(o.torque_nm));
      EXPECT_LE(std::fabs(o.torque_nm), 500.0);
      EXPECT_TRUE(std::isfinite(o.brake_force_n));
    }
  }
}

}  // namespace
}  // namespace ebike::cvt
