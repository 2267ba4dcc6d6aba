// Replay backend: CSV parsing (errors naming line and column) and playback.
#include <gtest/gtest.h>

#include <string>

#include "ebike/assistd/backends.hpp"

namespace ebike::assistd {
namespace {

class ReplayBackendTest : public ::testing::Test {
 protected:
  static constexpr const char* kGood =
      "# a ride\n"
      "time_s,pedal_torque_nm,crank_angle_rad,cadence_rad_s,wheel_speed_mps,brake,walk\n"
      "0.000,10.0,0.0,6.0,3.0,0,0\n"
      "0.001,11.0,0.1,6.0,3.1,0,0\n"
      "0.002,12.0,0.2,6.0,3.2,1,0\n";
};

TEST_F(ReplayBackendTest, ParsesNamedColumnsInAnyOrder) {
  // GIVEN a header with the columns reordered WHEN parsed THEN each value lands in its field
  const ReplayParse p = parse_replay_csv(
      "walk,brake,time_s,wheel_speed_mps,cadence_rad_s,crank_angle_rad,pedal_torque_nm\n1,0,0.5,2.0,3.0,1.5,20\n", "r.csv");
  ASSERT_EQ(p.error, "");
  ASSERT_EQ(p.samples.size(), 1u);
  EXPECT_TRUE(p.samples[0].walk);
  EXPECT_FALSE(p.samples[0].brake);
  EXPECT_DOUBLE_EQ(p.samples[0].time_s, 0.5);
  EXPECT_DOUBLE_EQ(p.samples[0].wheel_speed_mps, 2.0);
  EXPECT_DOUBLE_EQ(p.samples[0].pedal_torque_nm, 20.0);
}

TEST_F(ReplayBackendTest, BadNumberNamesLineColumnAndName) {
  // GIVEN "abc" in the cadence column of line 3 WHEN parsed THEN the error says r.csv:3:4 (cadence_rad_s)
  const ReplayParse p = parse_replay_csv(
      "time_s,pedal_torque_nm,crank_angle_rad,cadence_rad_s,wheel_speed_mps,brake,walk\n"
      "0,1,0,1,1,0,0\n"
      "0.001,1,0,abc,1,0,0\n",
      "r.csv");
  EXPECT_NE(p.error.find("r.csv:3:4 (cadence_rad_s)"), std::string::npos) << p.error;
}

TEST_F(ReplayBackendTest, HeaderErrorsNameTheColumn) {
  // GIVEN an unknown column and a missing one WHEN parsed THEN the errors name them
  EXPECT_NE(parse_replay_csv("time_s,speed\n", "r.csv").error.find("r.csv:1:2 (speed): unknown column"), std::string::npos);
  EXPECT_NE(parse_replay_csv("time_s,pedal_torque_nm\n0,1\n", "r.csv").error.find("crank_angle_rad"), std::string::npos);
}

TEST_F(ReplayBackendTest, RowShapeBooleansAndTimeAreChecked) {
  // GIVEN a short row, brake = 2 and time going back WHEN parsed THEN each error names its line
  const std::string header = "time_s,pedal_torque_nm,crank_angle_rad,cadence_rad_s,wheel_speed_mps,brake,walk\n";
  EXPECT_NE(parse_replay_csv(header + "0,1,0,1\n", "r.csv").error.find("r.csv:2:"), std::string::npos);
  EXPECT_NE(parse_replay_csv(header + "0,1,0,1,1,2,0\n", "r.csv").error.find("r.csv:2:6 (brake)"), std::string::npos);
  EXPECT_NE(parse_replay_csv(header + "1,1,0,1,1,0,0\n0.5,1,0,1,1,0,0\n", "r.csv").error.find("r.csv:3:1 (time_s)"),
            std::string::npos);
}

TEST_F(ReplayBackendTest, OneRowPerTickThenFinished) {
  // GIVEN three rows played as fast as possible WHEN read four times THEN rows 1..3 come in order and the fourth read is invalid with finished set
  ReplayParse p = parse_replay_csv(kGood, "r.csv");
  ASSERT_EQ(p.error, "");
  ReplayBackend b(std::move(p.samples), false, false, "r.csv");
  BackendFrame f;
  for (double expected : {10.0, 11.0, 12.0}) {
    b.read(f);
    EXPECT_TRUE(f.valid);
    EXPECT_DOUBLE_EQ(f.pedal_torque_nm, expected);
  }
  EXPECT_TRUE(f.brake);
  b.read(f);
  EXPECT_FALSE(f.valid);
  EXPECT_TRUE(b.status().finished);
}

TEST_F(ReplayBackendTest, LoopingPlaybackStartsOverWithIncreasingTime) {
  // GIVEN loop = true WHEN read past the end THEN the first row comes again with a later time_us
  ReplayParse p = parse_replay_csv(kGood, "r.csv");
  ReplayBackend b(std::move(p.samples), false, true, "r.csv");
  BackendFrame f;
  for (int i = 0; i < 3; ++i) b.read(f);
  const std::uint64_t t_last = f.time_us;
  b.read(f);
  EXPECT_TRUE(f.valid);
  EXPECT_DOUBLE_EQ(f.pedal_torque_nm, 10.0);
  EXPECT_GT(f.time_us, t_last);
}

TEST_F(ReplayBackendTest, FactoryReportsAMissingFile) {
  // GIVEN the replay backend with a file that does not exist WHEN made THEN the error names backend.replay.file and the path
  BackendConfig c;
  c.kind = "replay";
  c.replay.file = "/nonexistent/ride.csv";
  const BackendMade m = make_backend(c);
  EXPECT_EQ(m.backend, nullptr);
  EXPECT_NE(m.error.find("backend.replay.file"), std::string::npos);
  EXPECT_NE(m.error.find("/nonexistent/ride.csv"), std::string::npos);
}

TEST(BackendFactoryTest, KnowsSimAndReplay) {
  // GIVEN the factory map WHEN listed THEN sim and replay are there and an unknown kind is an error naming backend.kind
  const auto names = backend_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "sim"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "replay"), names.end());
  BackendConfig c;
  c.kind = "carrier_pigeon";
  EXPECT_NE(make_backend(c).error.find("backend.kind"), std::string::npos);
}

TEST(SimBackendTest, LoopsTheScenario) {
  // GIVEN a 10 ms sim ride at 1 ms with loop = true WHEN stepped 25 times THEN two laps have passed and frames stay valid
  BackendConfig c;
  c.sim.duration_s = 0.010;
  BackendMade m = make_backend(c);
  ASSERT_NE(m.backend, nullptr) << m.error;
  auto& sim = static_cast<SimBackend&>(*m.backend);
  BackendFrame f;
  for (int i = 0; i < 25; ++i) {
    sim.read(f);
    ASSERT_TRUE(f.valid);
    sim.write(0.0);
  }
  EXPECT_EQ(sim.laps(), 2u);
}

}  // namespace
}  // namespace ebike::assistd
