// The MG1 torque cap in what the daemon shows a user (docs/daemon.md "Status reply",
// "Telemetry"): status's cvt.mg1_torque_cap_nm / mg1_torque_cap_state, the subscribe stream's
// cvt object and the CSV log's last two columns, on cvt_sim with the built-in cvt_cadence plugin
// riding uphill_constant (12 km/h on 5 %). A 1 s ride that loops: at each lap the estimator
// restarts and the loop holds the limiter in safe mode for 100 ticks, all inside the 200-tick
// stop window, so the cap there is min(12, max(T_stop, P_safe / |w_fw|)) = T_stop = 3 N·m
// (P_safe / |w_fw| = 25 W / (14.6 x 9.5 rad/s) = 0.18 N·m, and T_stop itself while the restarted
// estimate is not yet valid); leaving safe mode the cap falls to the slewed base cap (the safe
// cap + one step: the stop brake is not carried out of safe mode, docs/cvt-control.md "The stop
// brake") and rises from there by 12 N·m x 1 ms / 200 ms per tick.
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "daemon_test_support.hpp"
#include "ebike/assistd/control_socket.hpp"
#include "ebike/assistd/daemon.hpp"
#include "ebike/cvt/limiter.hpp"

namespace ebike::assistd {
namespace {

constexpr std::uint32_t kPeriodUs = 1000;  // the cvt_cadence law's dt_s

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) fields.push_back(f);
  return fields;
}

class CvtMg1CapStatusTest : public ::testing::TestWithParam<Numeric> {
 protected:
  ~CvtMg1CapStatusTest() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  DaemonConfig config() {
    dir_ =
        test::make_plugin_dir("mg1cap_" + std::string(to_string(GetParam())), {"cvt_cadence"}, {});
    DaemonConfig c;
    c.plugin_dir = dir_;
    c.strategy = "cvt_cadence";
    c.loop = test::test_loop_config(kPeriodUs, GetParam());
    c.backend.kind = "cvt_sim";
    c.backend.cvt_sim.scenario = "uphill_constant";
    c.backend.cvt_sim.duration_s = 1.0;
    c.backend.cvt_sim.loop = true;
    c.telemetry_csv = dir_ / "ride.csv";
    return c;
  }
  std::filesystem::path dir_;
};

// GIVEN assistd's core on cvt_sim with cvt_cadence WHEN status is asked while riding, during the
// lap restart's safe mode and after shutdown THEN it reports 12 N·m "full", then 3 N·m "stop",
// then 0 N·m "free" (the drive-free write of the stop); and every record of the subscribe stream,
// its JSON and the CSV row of the same cycle carry the cap with its state: full before the lap,
// stop for the 100 safe ticks, then rising from below T_stop (the base cap + one step) by exactly
// the limiter's step per tick up to 12
TEST_P(CvtMg1CapStatusTest, StatusStreamAndCsvShowTheCapAndItsState) {
  const cvt::CvtLimiterParams lp{};
  const double q = 0x1p-23;  // one Q8_23 LSB: the fixed words
  const double step =
      lp.mg1_max_torque_nm * static_cast<double>(kPeriodUs) * 1e-6 / lp.safe_stop_time_s;
  std::vector<TelemetryRecord> records;
  {
    Daemon daemon(config());
    ASSERT_EQ(daemon.start(), "");
    auto sub = daemon.telemetry().subscribe(1 << 14);
    ASSERT_TRUE(
        test::wait_for([&] { return daemon.loop().cycles() > 300; }, std::chrono::seconds(10)));
    const ControlReply normal = daemon.status();
    ASSERT_TRUE(normal.ok);
    const auto& nc = normal.result.at("cvt");
    EXPECT_EQ(nc.at("mg1_torque_cap_nm").get<double>(), lp.mg1_max_torque_nm);
    EXPECT_EQ(nc.at("mg1_torque_cap_state"), "full");
    // Every status reply pairs the cap with the state of the SAME tick (one atomic word): full is
    // 12, stop is 3 (the restart's window is all T_stop, see the top), rising lies strictly
    // between 0 and 12, whatever tick the reply catches. Two separate atomics could pair a
    // "stop" with 12.
    ControlReply window{};
    std::size_t polls = 0;
    ASSERT_TRUE(test::wait_for(
        [&] {
          window = daemon.status();
          ++polls;
          const auto& wc = window.result.at("cvt");
          const double cap = wc.at("mg1_torque_cap_nm").get<double>();
          const std::string state = wc.at("mg1_torque_cap_state").get<std::string>();
          if (state == "full") {
            EXPECT_EQ(cap, lp.mg1_max_torque_nm) << "poll " << polls;
          } else if (state == "stop") {
            EXPECT_NEAR(cap, lp.mg1_safe_stop_torque_nm, q) << "poll " << polls;
          } else {
            EXPECT_EQ(state, "rising") << "poll " << polls;
            EXPECT_GT(cap, 0.0) << "poll " << polls;
            EXPECT_LT(cap, lp.mg1_max_torque_nm) << "poll " << polls;
          }
          return state == "stop";
        },
        std::chrono::seconds(10)))
        << "the lap restart's safe mode";
    EXPECT_NEAR(window.result.at("cvt").at("mg1_torque_cap_nm").get<double>(),
                lp.mg1_safe_stop_torque_nm, q);
    EXPECT_EQ(window.result.at("limiter").at("state"), "safe");
    ASSERT_TRUE(
        test::wait_for([&] { return daemon.loop().cycles() > 1600; }, std::chrono::seconds(10)));
    daemon.shutdown();
    ASSERT_EQ(daemon.run(), 0);
    const ControlReply stopped = daemon.status();
    EXPECT_EQ(stopped.result.at("cvt").at("mg1_torque_cap_nm").get<double>(), 0.0);
    EXPECT_EQ(stopped.result.at("cvt").at("mg1_torque_cap_state"), "free");
    sub->poll(records);
    ASSERT_EQ(sub->dropped(), 0u);
  }
  ASSERT_GT(records.size(), 1500u);

  // The stream: the lap's safe ticks, and each record's JSON.
  std::size_t stop_ticks = 0, rising_ticks = 0, first_stop = 0;
  double first_rising_nm = -1.0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const TelemetryRecord& r = records[i];
    ASSERT_TRUE(r.cvt);
    const nlohmann::json j = telemetry_to_json(r).at("cvt");
    ASSERT_EQ(j.at("mg1_torque_cap_nm").get<double>(), r.cvt_mg1_torque_cap_nm) << r.cycle;
    ASSERT_EQ(j.at("mg1_torque_cap_state"), mg1_cap_state_name(r.cvt_mg1_torque_cap_state));
    switch (r.cvt_mg1_torque_cap_state) {
      case Mg1CapState::kFull:
        ASSERT_EQ(r.cvt_mg1_torque_cap_nm, lp.mg1_max_torque_nm) << r.cycle;
        ASSERT_EQ(r.limiter_state, 0u) << r.cycle;
        break;
      case Mg1CapState::kStop:
        if (stop_ticks == 0) first_stop = i;
        ++stop_ticks;
        ASSERT_NEAR(r.cvt_mg1_torque_cap_nm, lp.mg1_safe_stop_torque_nm, q) << r.cycle;
        ASSERT_EQ(r.limiter_state, 1u) << r.cycle;
        break;
      case Mg1CapState::kRising:
        ++rising_ticks;
        ASSERT_GT(i, 0u);
        if (records[i - 1].cvt_mg1_torque_cap_state == Mg1CapState::kStop) {
          // The exit: the base cap (at most P_safe / |w_fw| = 0.18 N·m here, see the top) plus
          // one step, below the brake's T_stop.
          first_rising_nm = r.cvt_mg1_torque_cap_nm;
          ASSERT_GE(r.cvt_mg1_torque_cap_nm, step - 2.0 * q) << r.cycle;
          ASSERT_LT(r.cvt_mg1_torque_cap_nm, lp.mg1_safe_stop_torque_nm) << r.cycle;
        } else {
          // The exit's slew, from the record before (+ 2 LSB: the fixed step's word and the sum).
          ASSERT_NEAR(r.cvt_mg1_torque_cap_nm,
                      std::min(lp.mg1_max_torque_nm, records[i - 1].cvt_mg1_torque_cap_nm + step),
                      2.0 * q)
              << r.cycle;
        }
        ASSERT_EQ(r.limiter_state, 0u) << r.cycle;
        break;
      default:
        FAIL() << "cycle " << r.cycle << ": state "
               << mg1_cap_state_name(r.cvt_mg1_torque_cap_state);
    }
  }
  EXPECT_GT(first_stop, 0u);
  // One lap restart in the run: 100 settling ticks, then the rise from the first rising cap r0
  // to 12 in steps of 0.06: (12 - r0) / 0.06 ticks below 12, give or take the one a rounding
  // (the float sum of 0.06s, the fixed step's Q8_23 word) moves across 12.
  EXPECT_GE(stop_ticks, 100u);
  ASSERT_GE(first_rising_nm, 0.0) << "no exit from the lap's safe mode";
  const auto rise =
      static_cast<std::size_t>(std::llround((lp.mg1_max_torque_nm - first_rising_nm) / step));
  EXPECT_GE(rising_ticks, rise);
  EXPECT_LE(rising_ticks, rise + 1);

  // The CSV log: the two new columns after every older one, the same values (printed %.6f).
  std::ifstream csv(dir_ / "ride.csv");
  ASSERT_TRUE(csv.good());
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  const std::vector<std::string> header = split_csv(line);
  ASSERT_GE(header.size(), 3u);
  EXPECT_EQ(header[header.size() - 3], "cvt_limiter_faults") << "appended after the old columns";
  EXPECT_EQ(header[header.size() - 2], "cvt_mg1_torque_cap_nm");
  EXPECT_EQ(header.back(), "cvt_mg1_torque_cap_state");
  std::map<std::uint64_t, const TelemetryRecord*> by_cycle;
  for (const TelemetryRecord& r : records) by_cycle[r.cycle] = &r;
  std::size_t compared = 0;
  while (std::getline(csv, line)) {
    const std::vector<std::string> f = split_csv(line);
    ASSERT_EQ(f.size(), header.size());
    const auto it = by_cycle.find(std::stoull(f[0]));
    if (it == by_cycle.end()) continue;
    EXPECT_NEAR(std::stod(f[f.size() - 2]), it->second->cvt_mg1_torque_cap_nm, 5e-7) << line;
    EXPECT_EQ(std::stoul(f.back()),
              static_cast<unsigned long>(it->second->cvt_mg1_torque_cap_state))
        << line;
    ++compared;
  }
  EXPECT_GE(compared, records.size() - 1);
}

INSTANTIATE_TEST_SUITE_P(Numerics, CvtMg1CapStatusTest,
                         ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const auto& param_info) {
                           return std::string(to_string(param_info.param));
                         });

}  // namespace
}  // namespace ebike::assistd
