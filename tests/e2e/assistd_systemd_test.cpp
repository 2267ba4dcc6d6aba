// systemd integration of the real assistd program, without systemd: the test plays the service
// manager's side of the sd_notify protocol (a Unix datagram socket named by NOTIFY_SOCKET, the
// watchdog period in WATCHDOG_USEC, both in the child's environment, as systemd sets them) and
// checks what docs/daemon.md promises: READY=1 once the control socket listens, STATUS= lines,
// WATCHDOG=1 at half the watchdog period only while the loop's cycle counter advances (a stalled
// loop gets no pings, so systemd would kill and restart the daemon), STOPPING=1 at shutdown.
// It also checks the shipped unit file (service/systemd/assistd.service) for the keys the
// documentation names; `systemd-analyze verify` of the same file is a ctest of its own
// (tests/e2e/e2e_tests.cmake).
//
// Conventions
// - The daemon is a child process owned by a ChildProcess (tests/support/child_process.hpp:
//   SIGKILL + reap in its destructor, PR_SET_PDEATHSIG for a crash of the test binary); the
//   notify socket's reader thread is joined by its owner's destructor. The environment of the
//   child is built before the fork.
// - Times: steady_clock (CLOCK_MONOTONIC on Linux), the clock of the daemon's telemetry
//   time_us, so datagram arrival times can be placed against the loop's cycles in the CSV.
// - Timing figures are printed as "[systemd] ..." lines; the bounds asserted are the ones
//   systemd itself applies (a ping gap over WATCHDOG_USEC is a kill) with the slack noted.
#include <gtest/gtest.h>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "ebike/assistd/control_client.hpp"
#include "ebike/assistd/notify.hpp"

namespace ebike::assistd {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using ebike::test::ChildProcess;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

// WATCHDOG_USEC given to the daemon: it pings every WATCHDOG_USEC / 2 (docs/daemon.md).
constexpr auto kWatchdog = 200ms;
// The management thread checks every 10 ms (daemon.cpp) and ASan slows it: a ping may come
// this much later than WATCHDOG_USEC / 2 after the previous one, or this much earlier on the
// receiving side (scheduling of the reader thread).
constexpr auto kPingSlack = 40ms;
// A step of test_misbehave in mode 5 busy-waits this long (its maximum): one stalled cycle.
constexpr double kStallStepUs = 1e6;
constexpr double kBackstopDurationS = 40.0;

double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

std::int64_t to_us(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::microseconds>(t.time_since_epoch()).count();
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout,
                std::chrono::milliseconds poll = 5ms) {
  const auto until = Clock::now() + timeout;
  while (!pred()) {
    if (Clock::now() >= until) return pred();
    std::this_thread::sleep_for(poll);
  }
  return true;
}

void make_world_readable_dir(const fs::path& dir) {
  fs::permissions(dir, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                           fs::perms::others_read | fs::perms::others_exec);
}

// --- Temporary directory (0755: the plugin host refuses group/other-writable directories) ---

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "ebike_sd_XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error(std::string("mkdtemp: ") + std::strerror(errno));
    path_ = pattern;
    make_world_readable_dir(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

fs::path make_plugin_dir(const fs::path& parent, const std::vector<fs::path>& plugins) {
  const fs::path dir = parent / "plugins";
  fs::create_directory(dir);
  make_world_readable_dir(dir);
  for (const auto& p : plugins) {
    const fs::path target = dir / p.filename();
    fs::copy_file(p, target, fs::copy_options::overwrite_existing);
    fs::permissions(target, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                                fs::perms::others_read | fs::perms::others_exec);
  }
  return dir;
}

// --- The service manager's end of NOTIFY_SOCKET ------------------------------------------------

struct Datagram {
  Clock::time_point at;
  std::string text;
  // "KEY=value" assignments, one per line (sd_notify's format).
  [[nodiscard]] bool has(const std::string& assignment) const {
    std::istringstream lines(text);
    for (std::string line; std::getline(lines, line);)
      if (line == assignment) return true;
    return false;
  }
  [[nodiscard]] std::optional<std::string> value(const std::string& key) const {
    std::istringstream lines(text);
    for (std::string line; std::getline(lines, line);)
      if (line.rfind(key + "=", 0) == 0) return line.substr(key.size() + 1);
    return std::nullopt;
  }
};

// A bound AF_UNIX datagram socket with a reader thread that timestamps every datagram.
class NotifySocket {
 public:
  explicit NotifySocket(fs::path path) : path_(std::move(path)) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    const std::string p = path_.string();
    if (p.size() >= sizeof addr.sun_path)
      throw std::runtime_error("notify socket path too long: " + p);
    std::memcpy(addr.sun_path, p.c_str(), p.size() + 1);
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      const int e = errno;
      ::close(fd_);
      throw std::runtime_error("bind " + p + ": " + std::strerror(e));
    }
    reader_ = std::thread([this] { read_loop(); });
  }
  ~NotifySocket() {
    stop_.store(true);
    reader_.join();
    ::close(fd_);
  }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  [[nodiscard]] const fs::path& path() const { return path_; }
  [[nodiscard]] std::vector<Datagram> received() const {
    std::lock_guard lock(mutex_);
    return datagrams_;
  }
  // The first datagram with `assignment` (e.g. "READY=1") within timeout.
  std::optional<Datagram> wait_for(const std::string& assignment, std::chrono::milliseconds timeout,
                                   Clock::time_point after = Clock::time_point::min()) const {
    std::optional<Datagram> found;
    wait_until(
        [&] {
          for (const Datagram& d : received())
            if (d.at > after && d.has(assignment)) {
              found = d;
              return true;
            }
          return false;
        },
        timeout, 1ms);
    return found;
  }

 private:
  void read_loop() {
    char buffer[4096];
    while (!stop_.load()) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const ssize_t n = ::recv(fd_, buffer, sizeof buffer, MSG_DONTWAIT);
      if (n <= 0) continue;
      Datagram d{Clock::now(), std::string(buffer, static_cast<std::size_t>(n))};
      std::lock_guard lock(mutex_);
      datagrams_.push_back(std::move(d));
    }
  }

  fs::path path_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  std::vector<Datagram> datagrams_;
  std::thread reader_;
};

// Wake times (CLOCK_MONOTONIC µs) by cycle from the telemetry CSV (columns: docs/daemon.md).
std::vector<std::pair<std::uint64_t, std::int64_t>> read_cycle_times(const fs::path& csv) {
  std::vector<std::pair<std::uint64_t, std::int64_t>> rows;
  std::istringstream in(read_text(csv));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::uint64_t cycle = 0;
    std::int64_t time_us = 0;
    if (std::sscanf(line.c_str(), "%" SCNu64 ",%" SCNd64 ",", &cycle, &time_us) == 2)
      rows.emplace_back(cycle, time_us);
  }
  return rows;
}

// Gaps between consecutive WATCHDOG=1 datagrams whose arrival lies in [from, to].
struct PingGaps {
  std::size_t pings = 0;
  Clock::duration min = Clock::duration::max();
  Clock::duration max = Clock::duration::zero();
  double mean_ms = 0.0;
};
PingGaps ping_gaps(const std::vector<Datagram>& all, Clock::time_point from, Clock::time_point to) {
  PingGaps g;
  std::optional<Clock::time_point> previous;
  Clock::duration sum{};
  for (const Datagram& d : all) {
    if (!d.has("WATCHDOG=1") || d.at < from || d.at > to) continue;
    ++g.pings;
    if (previous) {
      const auto gap = d.at - *previous;
      g.min = std::min(g.min, gap);
      g.max = std::max(g.max, gap);
      sum += gap;
    }
    previous = d.at;
  }
  if (g.pings > 1) g.mean_ms = ms(sum) / static_cast<double>(g.pings - 1);
  return g;
}

class AssistdSystemdTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(EBIKE_ASSISTD_PATH))
      GTEST_SKIP() << "assistd not built: " << EBIKE_ASSISTD_PATH;
    // The program links the same ebike_assistd_core as this test: its notify layer is a no-op
    // when that was built without libsystemd.
    if (!notify::available())
      GTEST_SKIP() << "assistd built without libsystemd (EBIKE_HAVE_SYSTEMD unset): sd_notify is a "
                      "no-op, nothing to test";
    for (const fs::path& p :
         {fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / "libebike_strategy_torque.so",
          fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / "libebike_strategy_noassist.so",
          fs::path(EBIKE_DAEMON_TEST_PLUGIN_DIR) / "libebike_test_strategy_misbehave.so"}) {
      if (!fs::exists(p)) GTEST_SKIP() << "plugin not built: " << p;
    }
  }

  // Starts assistd with NOTIFY_SOCKET and WATCHDOG_USEC as systemd sets them.
  void start() {
    notify_ = std::make_unique<NotifySocket>(dir_.path() / "notify.sock");
    const fs::path plugins = make_plugin_dir(
        dir_.path(),
        {fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / "libebike_strategy_torque.so",
         fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / "libebike_strategy_noassist.so",
         fs::path(EBIKE_DAEMON_TEST_PLUGIN_DIR) / "libebike_test_strategy_misbehave.so"});
    const fs::path config = dir_.path() / "assistd.toml";
    // overrun_limit 1000: the stall below must not end in a deadline-fault latch (a latched loop
    // stops stepping the strategy and ticks on); the test ends it by switching back.
    std::ofstream(config)
        << "[daemon]\n"
        << "plugin_dir = \"" << plugins.string() << "\"\n"
        << "socket = \"" << socket_.string() << "\"\n"
        << "duration_s = " << kBackstopDurationS << "\n"
        << "[strategy]\nname = \"torque\"\nnumeric = \"fixed\"\nfallback = \"noassist\"\n"
        << "[loop]\nperiod_us = 1000\noverrun_limit = 1000\n"
        << "sched_fifo = true\nrt_priority = 50\nlock_memory = false\n"
        << "[backend]\nkind = \"sim\"\n"
        << "[telemetry]\nring_capacity = 65536\ncsv = \"" << csv_.string() << "\"\n";
    const auto usec = std::chrono::duration_cast<std::chrono::microseconds>(kWatchdog).count();
    started_at_ = Clock::now();
    process_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{EBIKE_ASSISTD_PATH, "--config", config.string()}, log_,
        std::map<std::string, std::string>{{"NOTIFY_SOCKET", notify_->path().string()},
                                           {"WATCHDOG_USEC", std::to_string(usec)}},
        std::vector<std::string>{"WATCHDOG_PID", "LISTEN_FDS", "LISTEN_PID", "LISTEN_FDNAMES"});
  }

  Json ok(ControlClient& client, const Json& req, std::chrono::milliseconds timeout = 5s) {
    const Json reply = client.request(req, timeout);
    if (!reply.value("ok", false)) {
      ADD_FAILURE() << req.dump() << " → " << reply.dump();
      return nullptr;
    }
    return reply["result"];
  }
  [[nodiscard]] std::string log() const { return read_text(log_); }

  // Destroyed in reverse order: the daemon is killed before the notify socket and the directory go.
  TempDir dir_;
  fs::path socket_ = dir_.path() / "assistd.sock";
  fs::path csv_ = dir_.path() / "telemetry.csv";
  fs::path log_ = dir_.path() / "assistd.log";
  Clock::time_point started_at_;
  std::unique_ptr<NotifySocket> notify_;
  std::unique_ptr<ChildProcess> process_;
};

TEST_F(AssistdSystemdTest, NotifyProtocolReadyStatusWatchdogOnlyWhileTheLoopAdvancesAndStopping) {
  // GIVEN assistd started with NOTIFY_SOCKET and WATCHDOG_USEC=200000 WHEN it starts, runs, has its control loop stalled for ~2.5 s by a strategy busy-waiting 1 s per step while the management thread runs, then resumes and is shut down THEN READY=1 (with STATUS=) comes once the control socket accepts, STATUS= lines follow, WATCHDOG=1 comes every ~100 ms while cycles advance, never while a cycle is stuck (a gap systemd would kill for), resumes after the stall, and STOPPING=1 precedes a clean exit
  start();

  // READY=1, and the control socket already listening when it arrives.
  const std::optional<Datagram> ready = notify_->wait_for("READY=1", 15s);
  ASSERT_TRUE(ready.has_value()) << "no READY=1 in 15 s:\n" << log();
  std::unique_ptr<ControlClient> client;
  try {
    client = std::make_unique<ControlClient>(socket_.string());
  } catch (const ControlClientError& e) {
    FAIL() << "READY=1 came before the control socket accepted: " << e.what() << "\n" << log();
  }
  EXPECT_TRUE(ready->value("STATUS").has_value())
      << "READY=1 carries the first STATUS=: " << ready->text;
  EXPECT_NE(ready->value("STATUS").value_or("").find("torque"), std::string::npos) << ready->text;
  std::printf("[systemd] READY=1 %.0f ms after exec: %s\n", ms(ready->at - started_at_),
              ready->text.c_str());
  for (const Datagram& d : notify_->received()) {
    if (d.at < ready->at) {
      EXPECT_FALSE(d.has("WATCHDOG=1")) << "a watchdog ping before READY=1";
    }
  }
  const Json first = ok(*client, {{"cmd", "status"}});
  ASSERT_TRUE(first.is_object());
  EXPECT_EQ(first["strategy"]["name"], "torque");

  // 1. Normal running: one ping per WATCHDOG_USEC / 2 (+ the management thread's 10 ms tick).
  std::this_thread::sleep_for(1500ms);
  const auto normal_to = Clock::now();
  const PingGaps normal = ping_gaps(notify_->received(), ready->at, normal_to);
  std::printf(
      "[systemd] running: %zu pings, gaps min %.1f / mean %.1f / max %.1f ms (WATCHDOG_USEC/2 = "
      "%.0f ms)\n",
      normal.pings, ms(normal.min), normal.mean_ms, ms(normal.max), ms(kWatchdog / 2));
  ASSERT_GE(normal.pings, 10u) << "1.5 s at one ping per ~100 ms:\n" << log();
  EXPECT_GE(normal.min, kWatchdog / 2 - kPingSlack) << "pings no faster than WATCHDOG_USEC / 2";
  EXPECT_LT(normal.max, kWatchdog)
      << "a gap over WATCHDOG_USEC: systemd would have killed a healthy daemon";
  EXPECT_LE(normal.mean_ms, ms(kWatchdog / 2 + kPingSlack));

  // 2. Stall the loop: every step of test_misbehave (mode 5) busy-waits 1 s.
  const Json stalled =
      ok(*client, {{"cmd", "switch"},
                   {"strategy", "test_misbehave"},
                   {"params", {{"mode", 5}, {"after_steps", 0}, {"busy_us", kStallStepUs}}}});
  ASSERT_TRUE(stalled.is_object());
  const auto stall_from = Clock::now();
  const std::uint64_t stall_cycle = stalled.at("swap_cycle").get<std::uint64_t>();
  std::this_thread::sleep_for(2500ms);
  // The management thread keeps running: status answers and the cycle count has barely moved.
  const Json during = ok(*client, {{"cmd", "status"}});
  ASSERT_TRUE(during.is_object());
  const std::uint64_t during_cycles = during["cycles"].get<std::uint64_t>();
  EXPECT_LE(during_cycles, stall_cycle + 4) << "the loop was meant to be stalled (1 s per cycle)";
  // 3. End the stall: the loop takes the switch at the end of the slow step in progress.
  const Json resumed = ok(*client, {{"cmd", "switch"}, {"strategy", "torque"}}, 5s);
  ASSERT_TRUE(resumed.is_object());
  const auto resumed_at = Clock::now();
  const std::uint64_t resume_cycle = resumed.at("swap_cycle").get<std::uint64_t>();
  std::this_thread::sleep_for(1000ms);
  const Json after = ok(*client, {{"cmd", "status"}});
  ASSERT_TRUE(after.is_object());
  EXPECT_GT(after["cycles"].get<std::uint64_t>(), resume_cycle + 500)
      << "the loop runs at 1 kHz again";

  // 4. STATUS= lines besides the one with READY=1 (every 5 s).
  const auto periodic_status = [&] {
    for (const Datagram& d : notify_->received())
      if (d.at > ready->at && !d.has("READY=1") && d.value("STATUS")) return true;
    return false;
  };
  EXPECT_TRUE(wait_until(periodic_status, 7s)) << "no STATUS= line within 7 s of READY=1";

  // 5. Shutdown: STOPPING=1, exit 0.
  const auto stop_requested = Clock::now();
  ok(*client, {{"cmd", "shutdown"}});
  const std::optional<int> code = process_->wait_exit(10s);
  ASSERT_TRUE(code.has_value()) << "assistd did not exit after shutdown";
  EXPECT_EQ(*code, 0) << log();
  const std::optional<Datagram> stopping = notify_->wait_for("STOPPING=1", 2s, stop_requested);
  EXPECT_TRUE(stopping.has_value()) << "no STOPPING=1 after shutdown";

  // --- The ping record against the loop's own timeline ---------------------------------------
  const std::vector<Datagram> all = notify_->received();
  for (const Datagram& d : all) {
    if (const auto status = d.value("STATUS"))
      std::printf("[systemd] %6.0f ms  STATUS=%s\n", ms(d.at - started_at_), status->c_str());
  }
  const auto cycles = read_cycle_times(csv_);
  ASSERT_FALSE(cycles.empty()) << "no telemetry CSV";
  // The stuck cycles: consecutive wake times more than 0.5 s apart (a normal one is 1 ms).
  struct Stuck {
    std::uint64_t cycle;
    std::int64_t wake_us;
    std::int64_t next_wake_us;
  };
  std::vector<Stuck> stuck;
  for (std::size_t i = 1; i < cycles.size(); ++i)
    if (cycles[i].second - cycles[i - 1].second > 500'000)
      stuck.push_back({cycles[i - 1].first, cycles[i - 1].second, cycles[i].second});
  ASSERT_GE(stuck.size(), 2u) << "the stall should have stuck at least two cycles for ~1 s each";
  for (const Stuck& s : stuck) {
    EXPECT_GE(s.cycle, stall_cycle);
    EXPECT_LE(s.cycle, resume_cycle);
    // A cycle's counter increment comes at the end of its tick, just before the next wake
    // (≤ one period + wake latency). Until then the count is where it was: after the one ping
    // the management thread may still owe for the cycles before the stuck one (≤ WATCHDOG_USEC/2
    // + slack after its wake), no ping.
    const std::int64_t quiet_from =
        s.wake_us +
        std::chrono::duration_cast<std::chrono::microseconds>(kWatchdog / 2 + kPingSlack).count();
    const std::int64_t quiet_to = s.next_wake_us - 5'000;
    std::size_t pings_in_quiet = 0;
    for (const Datagram& d : all)
      if (d.has("WATCHDOG=1") && to_us(d.at) > quiet_from && to_us(d.at) < quiet_to)
        ++pings_in_quiet;
    std::printf("[systemd] cycle %" PRIu64
                " stuck %.0f ms: %zu pings in its %.0f ms quiet window\n",
                s.cycle, static_cast<double>(s.next_wake_us - s.wake_us) * 1e-3, pings_in_quiet,
                static_cast<double>(quiet_to - quiet_from) * 1e-3);
    EXPECT_EQ(pings_in_quiet, 0u) << "WATCHDOG=1 while cycle " << s.cycle << " was stuck";
  }
  // The stall's gap ends at the first ping after the resume, however late it comes (the first
  // one needs an interval of progress first: ~WATCHDOG_USEC after the resume, and later on a
  // loaded machine; a fixed window end could fall before it and hide the gap).
  Clock::time_point stall_to = resumed_at + kWatchdog;
  for (const Datagram& d : all) {
    if (d.has("WATCHDOG=1") && d.at > resumed_at) {
      stall_to = std::max(stall_to, d.at);
      break;
    }
  }
  const PingGaps stall = ping_gaps(all, stall_from - kWatchdog, stall_to);
  std::printf(
      "[systemd] stall: %zu pings, longest gap %.0f ms (WATCHDOG_USEC %.0f ms: systemd would "
      "kill)\n",
      stall.pings, ms(stall.max), ms(kWatchdog));
  EXPECT_GT(stall.max, kWatchdog * 3) << "a 1 s cycle must leave a gap systemd kills for";

  // Pings resume once the loop runs again: from 200 ms after the resume to the shutdown.
  const PingGaps again = ping_gaps(all, resumed_at + kWatchdog, stop_requested);
  std::printf("[systemd] resumed: %zu pings, gaps min %.1f / mean %.1f / max %.1f ms\n",
              again.pings, ms(again.min), again.mean_ms, ms(again.max));
  EXPECT_GE(again.pings, 5u) << "pings did not resume after the stall";
  EXPECT_LT(again.max, kWatchdog);
  if (stopping) {
    for (const Datagram& d : all)
      if (d.at > stopping->at) {
        EXPECT_FALSE(d.has("WATCHDOG=1")) << "a watchdog ping after STOPPING=1";
      }
  }
}

// --- The unit file -----------------------------------------------------------------------------

// Assignments of one section of a unit file (repeated keys keep every value in order).
std::multimap<std::string, std::string> unit_section(const std::string& text,
                                                     const std::string& section) {
  std::multimap<std::string, std::string> out;
  std::istringstream lines(text);
  std::string current;
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#' || line[0] == ';') continue;
    if (line.front() == '[' && line.back() == ']') {
      current = line.substr(1, line.size() - 2);
      continue;
    }
    const std::size_t eq = line.find('=');
    if (current != section || eq == std::string::npos) continue;
    out.emplace(line.substr(0, eq), line.substr(eq + 1));
  }
  return out;
}

class AssistdUnitFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path unit = fs::path(EBIKE_SOURCE_DIR) / "service/systemd/assistd.service";
    ASSERT_TRUE(fs::exists(unit)) << unit;
    service_ = unit_section(read_text(unit), "Service");
    ASSERT_FALSE(service_.empty()) << "no [Service] section in " << unit;
  }
  [[nodiscard]] std::vector<std::string> values(const std::string& key) const {
    std::vector<std::string> v;
    for (auto [it, end] = service_.equal_range(key); it != end; ++it) v.push_back(it->second);
    return v;
  }
  [[nodiscard]] std::string value(const std::string& key) const {
    const auto v = values(key);
    return v.empty() ? std::string("<unset>") : v.back();
  }
  std::multimap<std::string, std::string> service_;
};

TEST_F(AssistdUnitFileTest, ServiceHasTheNotifyWatchdogRestartAndUserDocumentedInDaemonMd) {
  // GIVEN service/systemd/assistd.service WHEN its [Service] section is read THEN Type=notify, WatchdogSec=2s, Restart=on-failure, User/Group assistd, RuntimeDirectory=assistd and the real-time limits of docs/daemon.md are set
  EXPECT_EQ(value("Type"), "notify");
  EXPECT_EQ(value("NotifyAccess"), "main") << "only the main process may send READY/WATCHDOG";
  EXPECT_EQ(value("WatchdogSec"), "2s");
  EXPECT_EQ(value("Restart"), "on-failure");
  EXPECT_EQ(value("User"), "assistd");
  EXPECT_EQ(value("Group"), "assistd");
  EXPECT_EQ(value("RuntimeDirectory"), "assistd");
  EXPECT_NE(value("LimitRTPRIO"), "<unset>");
  EXPECT_EQ(value("LimitMEMLOCK"), "infinity");
  EXPECT_NE(value("ExecStart").find("assistd"), std::string::npos) << value("ExecStart");
}

TEST_F(AssistdUnitFileTest, ServiceHasTheDeviceAllowListAndHardeningDocumentedInDaemonMd) {
  // GIVEN service/systemd/assistd.service WHEN its [Service] section is read THEN devices are closed except spidev and gpiochip, and the filesystem, network and syscall hardening of docs/daemon.md is on
  EXPECT_EQ(value("DevicePolicy"), "closed");
  const auto allowed = values("DeviceAllow");
  EXPECT_NE(std::find(allowed.begin(), allowed.end(), "char-spidev rw"), allowed.end());
  EXPECT_NE(std::find(allowed.begin(), allowed.end(), "char-gpiochip rw"), allowed.end());
  EXPECT_EQ(allowed.size(), 2u) << "only the motor link's devices";
  EXPECT_EQ(value("ProtectSystem"), "strict");
  EXPECT_EQ(value("ProtectHome"), "yes");
  EXPECT_EQ(value("PrivateTmp"), "yes");
  EXPECT_EQ(value("NoNewPrivileges"), "yes");
  EXPECT_EQ(value("PrivateNetwork"), "yes");
  EXPECT_EQ(value("RestrictAddressFamilies"), "AF_UNIX");
  EXPECT_EQ(value("CapabilityBoundingSet"), "");
  EXPECT_FALSE(values("SystemCallFilter").empty());
  EXPECT_EQ(value("SystemCallArchitectures"), "native");
  // SCHED_FIFO and mlockall must stay possible (docs/daemon.md, Threads).
  EXPECT_NE(value("RestrictRealtime"), "yes");
  bool sched_allowed = false;
  for (const std::string& f : values("SystemCallFilter"))
    if (f.rfind('~', 0) != 0 && f.find("sched_setscheduler") != std::string::npos &&
        f.find("mlockall") != std::string::npos)
      sched_allowed = true;
  EXPECT_TRUE(sched_allowed) << "sched_setscheduler and mlockall re-allowed after the deny list";
}

}  // namespace
}  // namespace ebike::assistd
