// `assistctl watch`'s table (service/assistctl/main.cpp, docs/control-protocol.md): its last
// column, mg1_cap, is a CVT record's MG1 torque cap with two decimals and its state name
// ("3.00/stop"), and "-" on a torque-drivetrain record (no MG1). The real assistctl program
// against a control socket server whose telemetry comes from a ring the test fills.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ebike/assistd/control_socket.hpp"

namespace ebike::assistd {
namespace {

using namespace std::chrono_literals;

// Only the telemetry stream is used; every command is refused.
class RefusingHandler final : public ControlHandler {
 public:
  ControlReply status() override { return ControlReply::failure("test"); }
  ControlReply list_plugins() override { return ControlReply::failure("test"); }
  ControlReply load_plugin(const std::string&) override { return ControlReply::failure("test"); }
  ControlReply switch_strategy(const std::string&,
                               const std::map<std::string, double, std::less<>>&) override {
    return ControlReply::failure("test");
  }
  ControlReply set_param(const std::string&, double) override {
    return ControlReply::failure("test");
  }
  ControlReply set_assist_level(int) override { return ControlReply::failure("test"); }
  ControlReply reset_fault() override { return ControlReply::failure("test"); }
  ControlReply shutdown() override { return ControlReply::failure("test"); }
};

class AssistctlWatchCapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/ebike-watchcap-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    ControlSocketConfig c;
    c.path = dir_ + "/assistd.sock";
    server_ = std::make_unique<ControlSocketServer>(handler_, c, &source_);
    server_->start();
  }
  void TearDown() override {
    server_.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  // The watch table's rows (header dropped) while `record` is pushed at 1 kHz.
  std::vector<std::string> watch_rows(TelemetryRecord record) {
    std::atomic<bool> stop{false};
    std::thread producer([&] {
      for (std::uint64_t cycle = 0; !stop.load(); ++cycle) {
        record.cycle = cycle;
        record.time_us = cycle * 1000;
        (void)ring_.push(record);
        std::this_thread::sleep_for(1ms);
      }
    });
    const std::string out = dir_ + "/out.txt";
    const std::string command = std::string("'") + EBIKE_ASSISTCTL_PATH + "' --socket '" + dir_ +
                                "/assistd.sock' watch --count 3 >'" + out + "' 2>/dev/null";
    const int status = std::system(command.c_str());
    stop = true;
    producer.join();
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
    std::ifstream in(out);
    std::vector<std::string> rows;
    std::string line;
    std::getline(in, line);
    EXPECT_NE(line.find("mg1_cap"), std::string::npos) << "the header: " << line;
    while (std::getline(in, line)) rows.push_back(line);
    return rows;
  }
  static std::string last_column(const std::string& row) {
    std::istringstream ss(row);
    std::string field, last;
    while (ss >> field) last = field;
    return last;
  }

  std::string dir_;
  RefusingHandler handler_;
  SpscRing<TelemetryRecord> ring_{1024};
  RingTelemetrySource source_{ring_};
  std::unique_ptr<ControlSocketServer> server_;
};

// GIVEN CVT records in the stop window (cap 3 N·m, state stop) WHEN `assistctl watch --count 3`
// prints its table THEN every row's last column is "3.00/stop"; GIVEN a cap still rising (7.126
// N·m) THEN "7.13/rising" (two decimals, as the other columns)
TEST_F(AssistctlWatchCapTest, CvtRowsShowTheCapAndItsState) {
  if (!std::filesystem::exists(EBIKE_ASSISTCTL_PATH)) GTEST_SKIP() << "assistctl not built";
  TelemetryRecord r;
  r.cvt = true;
  r.cvt_mg1_torque_cap_nm = 3.0;
  r.cvt_mg1_torque_cap_state = Mg1CapState::kStop;
  std::vector<std::string> rows = watch_rows(r);
  ASSERT_EQ(rows.size(), 3u);
  for (const std::string& row : rows) EXPECT_EQ(last_column(row), "3.00/stop") << row;

  r.cvt_mg1_torque_cap_nm = 7.126;
  r.cvt_mg1_torque_cap_state = Mg1CapState::kRising;
  rows = watch_rows(r);
  ASSERT_EQ(rows.size(), 3u);
  for (const std::string& row : rows) EXPECT_EQ(last_column(row), "7.13/rising") << row;
}

// GIVEN torque-drivetrain records WHEN watched THEN the mg1_cap column is "-" (no MG1)
TEST_F(AssistctlWatchCapTest, TorqueRowsShowADash) {
  if (!std::filesystem::exists(EBIKE_ASSISTCTL_PATH)) GTEST_SKIP() << "assistctl not built";
  TelemetryRecord r;
  r.pedal_torque_nm = 30.0;
  r.motor_torque_nm = 21.5;
  const std::vector<std::string> rows = watch_rows(r);
  ASSERT_EQ(rows.size(), 3u);
  for (const std::string& row : rows) EXPECT_EQ(last_column(row), "-") << row;
}

}  // namespace
}  // namespace ebike::assistd
