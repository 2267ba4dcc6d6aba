// End-to-end test of the CVT drivetrain in the real assistd program (issue 5: "the strategy must
// run in assistd"): the built binary with the cvt_sim backend and the cvt_cadence plugin from a
// configuration file, the real assistctl for status, set and switch, and the telemetry CSV read
// after a clean shutdown. Conventions as assistd_e2e_test.cpp: children owned by ChildProcess
// (SIGKILLed and reaped on any failure), SCHED_FIFO asked for as in production, the overrun
// latch raised to 1000 so that machine load cannot zero the support this test rides on.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "ebike/assistd/control_client.hpp"

namespace ebike::assistd {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using ebike::test::ChildProcess;
using namespace std::chrono_literals;

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

constexpr auto kExecPerms = fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                            fs::perms::others_read | fs::perms::others_exec;

// The telemetry CSV by column name (the CVT columns come after the torque ones).
struct Csv {
  std::map<std::string, std::size_t> column;
  std::vector<std::vector<std::string>> rows;
  [[nodiscard]] double num(std::size_t row, const std::string& name) const {
    return std::strtod(rows[row][column.at(name)].c_str(), nullptr);
  }
};

Csv read_csv(const fs::path& path) {
  Csv csv;
  std::istringstream in(read_text(path));
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string field;
    std::istringstream fields(l);
    while (std::getline(fields, field, ',')) out.push_back(field);
    return out;
  };
  if (!std::getline(in, line)) return csv;
  const auto header = split(line);
  for (std::size_t i = 0; i < header.size(); ++i) csv.column[header[i]] = i;
  while (std::getline(in, line)) {
    auto fields = split(line);
    if (fields.size() == header.size()) csv.rows.push_back(std::move(fields));
  }
  return csv;
}

class AssistdCvtE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(EBIKE_ASSISTD_PATH)) GTEST_SKIP() << "assistd not built";
    if (!fs::exists(fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / "libebike_strategy_cvt_cadence.so"))
      GTEST_SKIP() << "cvt_cadence plugin not built in " << EBIKE_BUILTIN_PLUGIN_DIR;
    std::string pattern = (fs::temp_directory_path() / "ebike_cvt_e2e_XXXXXX").string();
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr) << std::strerror(errno);
    dir_ = pattern;
    fs::permissions(dir_, kExecPerms);
    const fs::path plugins = dir_ / "plugins";
    fs::create_directory(plugins);
    fs::permissions(plugins, kExecPerms);
    for (const char* name : {"cvt_cadence", "torque"}) {
      const fs::path so = plugins / (std::string("libebike_strategy_") + name + ".so");
      fs::copy_file(fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / so.filename(), so);
      fs::permissions(so, kExecPerms);
    }
  }
  void TearDown() override {
    daemon_.reset();  // SIGKILL if still running, before the directory goes
    std::error_code ignored;
    if (!dir_.empty()) fs::remove_all(dir_, ignored);
  }

  // assistctl with these arguments: (exit code, stdout + stderr).
  std::pair<int, std::string> assistctl(std::vector<std::string> args) {
    const fs::path log = dir_ / ("assistctl_" + std::to_string(++ctl_runs_) + ".log");
    args.insert(args.begin(), {EBIKE_ASSISTCTL_PATH, "--socket", socket().string()});
    ChildProcess ctl(args, log);
    const auto code = ctl.wait_exit(10s);
    return {code ? *code : -1, read_text(log)};
  }
  [[nodiscard]] fs::path socket() const { return dir_ / "assistd.sock"; }

  fs::path dir_;
  std::unique_ptr<ChildProcess> daemon_;
  int ctl_runs_ = 0;
};

TEST_F(AssistdCvtE2eTest, AssistdRidesTheCvtSimAndSwapsCvtStrategiesThroughAssistctl) {
  // GIVEN assistd started from a config file with backend cvt_sim (uphill_constant, fixed numerics) and cvt_cadence WHEN assistctl asks for status, sets a parameter, switches to a new cvt_cadence instance and to the torque strategy THEN status shows the cvt drivetrain and the estimate, both CVT swaps succeed and land on their reported cycles with MG2 within the limiter's slew, the torque switch is refused naming both drivetrains, and the daemon exits 0
#if !defined(EBIKE_ASSISTCTL_PATH)
  GTEST_SKIP() << "assistctl not built";
#else
  const fs::path config = dir_ / "assistd.toml";
  const fs::path csv = dir_ / "telemetry.csv";
  std::ofstream(config) << "[daemon]\nplugin_dir = \"" << (dir_ / "plugins").string()
                        << "\"\nsocket = \"" << socket().string() << "\"\nduration_s = 40\n"
                        << "[strategy]\nname = \"cvt_cadence\"\nnumeric = \"fixed\"\n"
                        << "assist_level = 3\n"
                        << "[loop]\nperiod_us = 1000\noverrun_limit = 1000\n"
                        << "sched_fifo = true\nlock_memory = false\n"
                        << "[backend]\nkind = \"cvt_sim\"\n"
                        << "[backend.cvt_sim]\nscenario = \"uphill_constant\"\nloop = true\n"
                        << "[cvt.estimator]\nscheme = \"explicit_euler\"\n"
                        << "[telemetry]\nring_capacity = 65536\ncsv = \"" << csv.string() << "\"\n";
  daemon_ = std::make_unique<ChildProcess>(
      std::vector<std::string>{EBIKE_ASSISTD_PATH, "--config", config.string()},
      dir_ / "assistd.log");
  std::unique_ptr<ControlClient> client;
  const auto until = std::chrono::steady_clock::now() + 15s;
  while (!client && std::chrono::steady_clock::now() < until) {
    ASSERT_FALSE(daemon_->exited()) << read_text(dir_ / "assistd.log");
    try {
      client = std::make_unique<ControlClient>(socket().string());
    } catch (const ControlClientError&) {
      std::this_thread::sleep_for(20ms);
    }
  }
  ASSERT_TRUE(client) << read_text(dir_ / "assistd.log");
  auto status = [&] { return client->request({{"cmd", "status"}}, 5s).at("result"); };
  const auto ride_until = std::chrono::steady_clock::now() + 10s;
  while (status().at("cycles").get<std::uint64_t>() < 600) {
    ASSERT_LT(std::chrono::steady_clock::now(), ride_until);
    std::this_thread::sleep_for(20ms);
  }
  const Json s = status();
  EXPECT_EQ(s.at("drivetrain"), "cvt");
  EXPECT_EQ(s.at("backend").at("name"), "cvt_sim");
  EXPECT_EQ(s.at("estimator").at("enabled"), true);
  EXPECT_EQ(s.at("estimator").at("numeric"), "fixed");
  // uphill_constant starts at 12 km/h (3.33 m/s) pedalling on 5 %: after 0.6 s the bike is
  // still within [2.5, 4.5] m/s (the slope alone decelerates it by g sin(2.86°) = 0.49 m/s²).
  const double v = s.at("estimator").at("bike_speed_mps").get<double>();
  EXPECT_GT(v, 2.5);
  EXPECT_LT(v, 4.5);

  const auto [status_rc, status_text] = assistctl({"status"});
  EXPECT_EQ(status_rc, 0) << status_text;
  EXPECT_NE(status_text.find("drivetrain: cvt"), std::string::npos) << status_text;
  EXPECT_NE(status_text.find("estimator:"), std::string::npos) << status_text;
  EXPECT_NE(status_text.find("bike_speed_mps:"), std::string::npos) << status_text;

  const std::regex swap_cycle_re("swap_cycle: ([0-9]+)");
  std::vector<std::uint64_t> swaps;
  auto swap_of = [&](const std::string& text) -> std::optional<std::uint64_t> {
    std::smatch m;
    if (!std::regex_search(text, m, swap_cycle_re)) return std::nullopt;
    return std::stoull(m[1].str());
  };
  const auto [set_rc, set_text] = assistctl({"set", "mg2_max_torque_nm", "25"});
  ASSERT_EQ(set_rc, 0) << set_text;
  ASSERT_TRUE(swap_of(set_text)) << set_text;
  swaps.push_back(*swap_of(set_text));
  std::this_thread::sleep_for(200ms);
  const auto [switch_rc, switch_text] =
      assistctl({"switch", "cvt_cadence", "--param", "mg2_max_torque_nm=30"});
  ASSERT_EQ(switch_rc, 0) << switch_text;
  ASSERT_TRUE(swap_of(switch_text)) << switch_text;
  swaps.push_back(*swap_of(switch_text));
  EXPECT_NE(switch_text.find("mg2_max_torque_nm: 30"), std::string::npos) << switch_text;
  const auto [torque_rc, torque_text] = assistctl({"switch", "torque"});
  EXPECT_EQ(torque_rc, 1) << torque_text;  // refused by the daemon
  EXPECT_NE(torque_text.find("torque drivetrain"), std::string::npos) << torque_text;
  EXPECT_NE(torque_text.find("cvt drivetrain"), std::string::npos) << torque_text;
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(status().at("strategy").at("generation"), 2);

  client->request({{"cmd", "shutdown"}}, 5s);
  const auto code = daemon_->wait_exit(10s);
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << read_text(dir_ / "assistd.log");

  const Csv t = read_csv(csv);
  ASSERT_GT(t.rows.size(), 1000u);
  for (const char* name :
       {"cvt_mg1_speed_target_rad_s", "cvt_mg2_torque_nm", "cvt_mg2_torque_requested_nm",
        "est_cyclist_torque_nm", "est_bike_speed_mps", "est_gradient_rad", "est_mode", "est_valid",
        "est_faults", "cvt_limiter_faults"})
    ASSERT_EQ(t.column.count(name), 1u) << name;
  for (std::size_t i = 0; i < t.rows.size(); ++i)
    ASSERT_EQ(static_cast<std::uint64_t>(t.num(i, "cycle")), i) << "every cycle once, from 0";
  // MG2 slew step of the CVT limiter (2000 N·m/s × 1 ms) + the CSV's 6 decimals (±1e-6 on a
  // difference) and the fixed step's Q8_23 rounding (1.2e-7).
  const double step = 2000.0 * 1e-3 + 2e-6;
  for (const std::uint64_t swap : swaps) {
    ASSERT_LT(swap, t.rows.size());
    EXPECT_EQ(t.num(swap, "strategy_generation"), t.num(swap - 1, "strategy_generation") + 1)
        << "swap at " << swap;
    EXPECT_LE(std::fabs(t.num(swap, "cvt_mg2_torque_nm") - t.num(swap - 1, "cvt_mg2_torque_nm")),
              step)
        << "swap at " << swap;
  }
  std::printf("[e2e] cvt: %zu cycles, swaps at %llu and %llu, MG2 at the swaps %.3f / %.3f N·m\n",
              t.rows.size(), static_cast<unsigned long long>(swaps[0]),
              static_cast<unsigned long long>(swaps[1]), t.num(swaps[0], "cvt_mg2_torque_nm"),
              t.num(swaps[1], "cvt_mg2_torque_nm"));
#endif
}

}  // namespace
}  // namespace ebike::assistd
