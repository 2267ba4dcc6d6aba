// Replay backend: CSV parsing (errors naming line and column) and playback, one row per tick
// and in real time.
//
// Conventions
// - Real-time playback reads CLOCK_MONOTONIC itself (no clock seam): those tests sleep for real
//   and bracket every read by the test's own clock readings, so the row the backend may give is
//   a range computed from the bracket, never a guess about scheduling. Rows are 200 ms apart so
//   that the range is one row unless the machine stalls the test for that long.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "daemon_test_support.hpp"
#include "ebike/assistd/backends.hpp"
#include "ebike/assistd/control_loop.hpp"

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
      "walk,brake,time_s,wheel_speed_mps,cadence_rad_s,crank_angle_rad,pedal_torque_nm\n1,0,0.5,2."
      "0,3.0,1.5,20\n",
      "r.csv");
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
  EXPECT_NE(
      parse_replay_csv("time_s,speed\n", "r.csv").error.find("r.csv:1:2 (speed): unknown column"),
      std::string::npos);
  EXPECT_NE(
      parse_replay_csv("time_s,pedal_torque_nm\n0,1\n", "r.csv").error.find("crank_angle_rad"),
      std::string::npos);
}

TEST_F(ReplayBackendTest, RowShapeBooleansAndTimeAreChecked) {
  // GIVEN a short row, brake = 2 and time going back WHEN parsed THEN each error names its line
  const std::string header =
      "time_s,pedal_torque_nm,crank_angle_rad,cadence_rad_s,wheel_speed_mps,brake,walk\n";
  EXPECT_NE(parse_replay_csv(header + "0,1,0,1\n", "r.csv").error.find("r.csv:2:"),
            std::string::npos);
  EXPECT_NE(parse_replay_csv(header + "0,1,0,1,1,2,0\n", "r.csv").error.find("r.csv:2:6 (brake)"),
            std::string::npos);
  EXPECT_NE(parse_replay_csv(header + "1,1,0,1,1,0,0\n0.5,1,0,1,1,0,0\n", "r.csv")
                .error.find("r.csv:3:1 (time_s)"),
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

// Real-time playback, read at known offsets from the first read (see the top of the file).
class ReplayBackendRealtimeTest : public ::testing::Test {
 protected:
  using Clock = std::chrono::steady_clock;  // CLOCK_MONOTONIC, as the backend

  // Row i at time first_s + i × step_s, pedal torque i + 1 N·m (the row's tag).
  static std::vector<ReplaySample> ride(std::size_t rows, double first_s, double step_s) {
    std::vector<ReplaySample> samples;
    for (std::size_t i = 0; i < rows; ++i) {
      ReplaySample s;
      s.time_s = first_s + static_cast<double>(i) * step_s;
      s.pedal_torque_nm = static_cast<double>(i) + 1.0;
      s.cadence_rad_s = 6.0;
      s.wheel_speed_mps = 4.0;
      samples.push_back(s);
    }
    return samples;
  }
  // The row whose time has come after elapsed_s of playback (the backend's rule).
  static std::size_t row_due(const std::vector<ReplaySample>& samples, double elapsed_s) {
    std::size_t i = 0;
    while (i + 1 < samples.size() && samples[i + 1].time_s - samples.front().time_s <= elapsed_s)
      ++i;
    return i;
  }
  static double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

  struct Read {
    BackendFrame frame;
    double elapsed_lo_s = 0.0;  // the backend's elapsed time lies in [lo, hi]
    double elapsed_hi_s = 0.0;
  };
  // The first read: starts the backend's clock.
  Read read_first(ReplayBackend& b) {
    Read r;
    first_before_ = Clock::now();
    b.read(r.frame);
    first_after_ = Clock::now();
    return r;
  }
  // A read once at_s has passed since the first read.
  Read read_at(ReplayBackend& b, double at_s) {
    std::this_thread::sleep_until(first_before_ + std::chrono::duration_cast<Clock::duration>(
                                                      std::chrono::duration<double>(at_s)));
    Read r;
    const auto before = Clock::now();
    b.read(r.frame);
    const auto after = Clock::now();
    r.elapsed_lo_s = seconds(before - first_after_);
    r.elapsed_hi_s = seconds(after - first_before_);
    return r;
  }

  Clock::time_point first_before_;
  Clock::time_point first_after_;
};

TEST_F(ReplayBackendRealtimeTest, TheSampleIsTheLatestRowWhoseElapsedTimeHasCome) {
  // GIVEN four rows 200 ms apart starting at time_s = 10 WHEN read at 0, 100, 150, 500 and 550 ms after the first read THEN rows 1, 1, 1, 3, 3 come (by elapsed time, not one per read) with the row's time_us, all valid
  const std::vector<ReplaySample> samples = ride(4, 10.0, 0.2);
  ReplayBackend b(samples, /*realtime=*/true, /*loop=*/false, "ride");
  const Read first = read_first(b);
  EXPECT_TRUE(first.frame.valid);
  EXPECT_DOUBLE_EQ(first.frame.pedal_torque_nm, 1.0);
  EXPECT_EQ(first.frame.time_us, 10'000'000u);
  for (const double at_s : {0.100, 0.150, 0.500, 0.550}) {
    const Read r = read_at(b, at_s);
    const std::size_t lo = row_due(samples, r.elapsed_lo_s);
    const std::size_t hi = row_due(samples, r.elapsed_hi_s);
    const auto row = static_cast<std::size_t>(std::lround(r.frame.pedal_torque_nm - 1.0));
    std::printf("[replay] read at %.0f ms (elapsed %.1f..%.1f ms): row %zu, rows %zu..%zu due\n",
                at_s * 1e3, r.elapsed_lo_s * 1e3, r.elapsed_hi_s * 1e3, row, lo, hi);
    ASSERT_TRUE(r.frame.valid) << "at " << at_s << " s";
    EXPECT_GE(row, lo) << "at " << at_s << " s: an older row than elapsed time allows";
    EXPECT_LE(row, hi) << "at " << at_s << " s: a row whose time had not come";
    EXPECT_EQ(r.frame.time_us, static_cast<std::uint64_t>(samples[row].time_s * 1e6))
        << "time_us is the row's time";
  }
  EXPECT_FALSE(b.status().finished);
}

TEST_F(ReplayBackendRealtimeTest, EndOfANonLoopingReplayIsInvalidAndFinished) {
  // GIVEN three rows 200 ms apart, loop = false WHEN read at 0 and 300 ms and then after the last row's time (600 ms) THEN the reads before the end are valid, finished is set once the end has passed, and every read from then on is invalid (the loop writes zero torque for it)
  const std::vector<ReplaySample> samples = ride(3, 0.0, 0.2);
  ReplayBackend b(samples, /*realtime=*/true, /*loop=*/false, "ride");
  EXPECT_TRUE(read_first(b).frame.valid);
  const Read middle = read_at(b, 0.300);
  EXPECT_TRUE(middle.frame.valid);
  EXPECT_FALSE(b.status().finished)
      << "finished before the end (elapsed " << middle.elapsed_hi_s << " s)";
  // After the last row's time (0.4 s) the recording is over.
  const Read end = read_at(b, 0.600);
  EXPECT_TRUE(b.status().finished)
      << "not finished " << end.elapsed_lo_s << " s into a 0.4 s recording";
  for (int i = 0; i < 5; ++i) {
    BackendFrame f;
    b.read(f);
    EXPECT_FALSE(f.valid) << "read " << i << " after the end";
  }
  EXPECT_TRUE(b.status().finished);
  EXPECT_NE(b.status().description.find("real time"), std::string::npos) << b.status().description;
}

TEST_F(ReplayBackendRealtimeTest, ControlLoopWritesZeroTorqueOnceARealtimeReplayHasEnded) {
  // GIVEN a control loop at 500 µs on a 150 ms real-time replay (loop = false) with a strategy asking 10 N·m WHEN the replay ends THEN the records flip once from valid data to backend_invalid, every record from then on has zero torque, and the backend reports finished
  ReplayBackend backend(ride(16, 0.0, 0.010), /*realtime=*/true, /*loop=*/false, "ride");
  ControlLoop loop(test::test_loop_config(500), backend,
                   std::make_unique<test::ScriptedStrategy>("a", 10.0),
                   std::make_unique<test::ScriptedStrategy>("zero", 0.0));
  std::vector<TelemetryRecord> records;
  loop.start();
  std::uint64_t finished_at = 0;
  ASSERT_TRUE(test::wait_for(
      [&] {
        test::drain(loop.telemetry(), records);
        if (finished_at == 0 && backend.status().finished) finished_at = loop.cycles();
        return finished_at != 0 && loop.cycles() >= finished_at + 100;
      },
      std::chrono::milliseconds(5000)))
      << "the 150 ms replay did not finish within 5 s";
  loop.stop();
  test::drain(loop.telemetry(), records);
  ASSERT_GT(records.size(), 100u);

  const auto invalid = [](const TelemetryRecord& r) {
    return (r.fault_bits & to_bits(DaemonFault::kBackendInvalid)) != 0u;
  };
  const auto first_invalid = std::find_if(records.begin(), records.end(), invalid);
  ASSERT_NE(first_invalid, records.end())
      << "no backend_invalid record after the end of the replay";
  ASSERT_NE(first_invalid, records.begin()) << "the replay gave no valid frame at all";
  EXPECT_TRUE(std::all_of(first_invalid, records.end(), invalid))
      << "valid data again after the end";
  EXPECT_TRUE(std::all_of(first_invalid, records.end(), [](const TelemetryRecord& r) {
    return r.motor_torque_nm == 0.0;
  })) << "torque after the end of the replay";
  EXPECT_TRUE(std::none_of(records.begin(), first_invalid, invalid));
  // The valid part lasted about the recording (150 ms = 300 periods); generous for a loaded machine.
  const double valid_s =
      static_cast<double>(first_invalid->time_us - records.front().time_us) * 1e-6;
  std::printf("[replay] loop: %zu records, valid for %.1f ms, then %td invalid\n", records.size(),
              valid_s * 1e3, records.end() - first_invalid);
  EXPECT_GE(valid_s, 0.150 - 0.002);
  EXPECT_LT(valid_s, 1.0);
  double max_nm = 0.0;
  for (auto it = records.begin(); it != first_invalid; ++it)
    max_nm = std::max(max_nm, it->motor_torque_nm);
  EXPECT_GT(max_nm, 0.0) << "no assist while the replay ran";
  EXPECT_TRUE(backend.status().finished);
}

TEST_F(ReplayBackendTest, RawColumnsReachTheFrame) {
  // GIVEN a file with the optional raw columns (Hall sector, PAS counter, torque ADC) WHEN
  // played THEN each frame carries them with has_raw, the SI fields unchanged; a file without
  // them gives has_raw false
  ReplayParse p = parse_replay_csv(
      "time_s,pedal_torque_nm,crank_angle_rad,cadence_rad_s,wheel_speed_mps,brake,walk,"
      "torque_adc_counts,pas_edge_count,hall_sector\n"
      "0.000,10.0,0.0,6.0,3.0,0,0,839,-3,4\n"
      "0.001,11.0,0.1,6.0,3.1,1,0,866,-2,255\n",
      "r.csv");
  ASSERT_EQ(p.error, "");
  ReplayBackend b(std::move(p.samples), false, false, "r.csv");
  BackendFrame f;
  b.read(f);
  EXPECT_TRUE(f.has_raw);
  EXPECT_EQ(f.raw.torque_adc_counts, 839);
  EXPECT_EQ(f.raw.pas_edge_count, -3);
  EXPECT_EQ(f.raw.hall_sector, 4);
  EXPECT_DOUBLE_EQ(f.pedal_torque_nm, 10.0);
  b.read(f);
  EXPECT_EQ(f.raw.torque_adc_counts, 866);
  EXPECT_EQ(f.raw.hall_sector, law::kNoHallSector);
  EXPECT_TRUE(f.raw.brake);
  ReplayParse plain = parse_replay_csv(kGood, "r.csv");
  ASSERT_EQ(plain.error, "");
  ReplayBackend b2(std::move(plain.samples), false, false, "r.csv");
  b2.read(f);
  EXPECT_FALSE(f.has_raw);
}

TEST_F(ReplayBackendTest, RawColumnErrorsNameTheColumnAndRule) {
  // GIVEN raw columns that are incomplete or out of range WHEN parsed THEN the error names
  // the line, column and rule
  const std::string si =
      "time_s,pedal_torque_nm,crank_angle_rad,cadence_rad_s,wheel_speed_mps,brake,walk";
  EXPECT_NE(parse_replay_csv(si + ",torque_adc_counts,hall_sector\n0,1,0,1,1,0,0,800,1\n", "r.csv")
                .error.find("(pas_edge_count): missing column"),
            std::string::npos);
  EXPECT_NE(
      parse_replay_csv(si + ",torque_adc_counts,pas_edge_count\n0,1,0,1,1,0,0,800,1\n", "r.csv")
          .error.find("hall_sector or encoder_count"),
      std::string::npos);
  const std::string raw = si + ",torque_adc_counts,pas_edge_count,hall_sector\n";
  EXPECT_NE(parse_replay_csv(raw + "0,1,0,1,1,0,0,800,1,6\n", "r.csv")
                .error.find("r.csv:2:10 (hall_sector): must be a sector 0..5 or 255"),
            std::string::npos);
  EXPECT_NE(parse_replay_csv(raw + "0,1,0,1,1,0,0,70000,1,2\n", "r.csv")
                .error.find("(torque_adc_counts): must be an integer"),
            std::string::npos);
  EXPECT_NE(parse_replay_csv(raw + "0,1,0,1,1,0,0,800.5,1,2\n", "r.csv")
                .error.find("(torque_adc_counts): must be an integer"),
            std::string::npos);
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
