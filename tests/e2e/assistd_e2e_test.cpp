// End-to-end tests of the real assistd program (issue 3 acceptance): each test starts the built
// binary as a child process with a configuration file in a temporary directory, talks to it
// through its control socket with ControlClient, and reads its telemetry CSV after a clean
// shutdown. Nothing of the daemon is linked in: what is tested is what ships.
//
// Conventions
// - Every child process (assistd, ebike-link-peer) is owned by a ChildProcess
//   (tests/support/child_process.hpp): its destructor SIGKILLs and reaps it, so a failing
//   assertion never leaks a process; PR_SET_PDEATHSIG covers a crash of the test binary itself.
// - The daemon asks for SCHED_FIFO as in production (sched_fifo = true; lock_memory = false, ASan
//   cannot lock its shadow memory anyway). Where it is granted (root, LimitRTPRIO) the loop
//   meets a 500 µs period on a loaded 2-core machine; where it is refused (an ordinary user) the
//   loop runs as an ordinary thread and other processes can delay it for milliseconds, so three
//   consecutive overruns, and with them a latched deadline fault (zero torque), can happen at any
//   moment. Even with SCHED_FIFO this shared VM delays wake-ups by milliseconds now and then
//   (CI runs other tests beside these), so the tests other than the overrun test raise
//   loop.overrun_limit to 1000 (a latch from load would zero the torque they ride on) and print
//   the overrun counts they saw; the overrun test keeps the production limit of 3.
// - Assertions are on what must hold whatever the load (no missed or doubled cycle, the
//   generation changes exactly at the reported swap cycles, the slew bound, fault latching).
//   Timing figures are printed as "[e2e] ..." lines; where a timing is asserted the bound is
//   generous and justified next to it.
// - Times: CLOCK_MONOTONIC, the clock of the daemon's TelemetryRecord::time_us, so the test can
//   place its own requests on the daemon's timeline.
#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "ebike/assistd/control_client.hpp"
#include "ebike/link/simulated_motor_controller.hpp"

namespace ebike::assistd {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using ebike::test::ChildProcess;
using namespace std::chrono_literals;

// --- Constants the assertions depend on (also written into every test's config file) ---------

constexpr double kRiseRateNmPerS = 50.0;   // limiter.rise_rate_nm_s
constexpr double kFallRateNmPerS = 100.0;  // limiter.fall_rate_nm_s
constexpr double kMaxTorqueNm = 50.0;      // limiter.max_torque_nm
constexpr double kCutoffRampS = 0.020;     // limiter.cutoff_ramp_s
// The CSV prints torques with 6 decimals (±0.5e-6 each, so ±1e-6 on a difference) and the fixed
// core's slew step is rate × dt rounded to a Q8_23 LSB (1.2e-7): 2e-6 covers both.
constexpr double kCsvToleranceNm = 2e-6;
constexpr double kBackstopDurationS = 40.0;  // --duration-s: a hung test still ends the daemon

// law::SafetyFault bits (docs/safety.md) and DaemonFault bits (telemetry.hpp), as the CSV has them.
constexpr std::uint32_t kBrakeBit = 1u << 0;
constexpr std::uint32_t kNotPedallingBit = 1u << 1;
constexpr std::uint32_t kCutoffDistanceBit = 1u << 2;
constexpr std::uint32_t kAssistOffBit = 1u << 3;
constexpr std::uint32_t kSpeedFadeBit = 1u << 4;
constexpr std::uint32_t kOverSpeedBit = 1u << 5;
constexpr std::uint32_t kWalkBit = 1u << 6;
constexpr std::uint32_t kTorqueLimitedBit = 1u << 7;
constexpr std::uint32_t kPowerLimitedBit = 1u << 8;
constexpr std::uint32_t kHazardousMask = 0x01FF0000u;  // limiter kBad* bits 16..24
constexpr std::uint32_t kOverrunBit = 1u << 26;
constexpr std::uint32_t kStrategyFaultBit = 1u << 29;
constexpr std::uint32_t kDeadlineFaultBit = 1u << 30;
constexpr std::uint32_t kDaemonMask = 0xFC000000u;

std::int64_t monotonic_us() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000 + ts.tv_nsec / 1000;
}

template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout,
                std::chrono::milliseconds poll = 10ms) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() >= until) return pred();
    std::this_thread::sleep_for(poll);
  }
  return true;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// --- Temporary directory (0755: the plugin host refuses group/other-writable directories) ---

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "ebike_e2e_XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error(std::string("mkdtemp: ") + std::strerror(errno));
    path_ = pattern;
    fs::permissions(path_, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                               fs::perms::others_read | fs::perms::others_exec);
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

// Copies a plugin into dir with mode 0755 (the host refuses group/other-writable files).
void install_plugin(const fs::path& source, const fs::path& dir) {
  const fs::path target = dir / source.filename();
  fs::copy_file(source, target, fs::copy_options::overwrite_existing);
  fs::permissions(target, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                              fs::perms::others_read | fs::perms::others_exec);
}

fs::path make_plugin_dir(const fs::path& parent, const std::vector<std::string>& builtins,
                         const std::vector<fs::path>& others) {
  const fs::path dir = parent / "plugins";
  fs::create_directory(dir);
  fs::permissions(dir, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                           fs::perms::others_read | fs::perms::others_exec);
  for (const auto& b : builtins)
    install_plugin(fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / ("libebike_strategy_" + b + ".so"), dir);
  for (const auto& o : others) install_plugin(o, dir);
  return dir;
}

// --- The telemetry CSV -----------------------------------------------------------------------

struct CsvRow {
  std::uint64_t cycle = 0;
  std::uint64_t time_us = 0;
  std::int64_t wake_latency_ns = 0;
  double pedal_torque_nm = 0.0;
  double cadence_rad_s = 0.0;
  double wheel_speed_mps = 0.0;
  double strategy_torque_nm = 0.0;
  double motor_torque_nm = 0.0;
  std::uint32_t fault_bits = 0;
  std::uint32_t generation = 0;
  unsigned limiter_state = 0;
  unsigned assist_level = 0;
};

// Parses every complete line after the header (a running daemon's last line may be partial).
std::vector<CsvRow> read_csv(const fs::path& path) {
  std::vector<CsvRow> rows;
  const std::string text = read_text(path);
  std::size_t pos = text.find('\n');  // skip the header
  if (pos == std::string::npos) return rows;
  ++pos;
  while (true) {
    const std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) break;
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    CsvRow r;
    const int n = std::sscanf(
        line.c_str(),
        "%" SCNu64 ",%" SCNu64 ",%" SCNd64 ",%lf,%lf,%lf,%lf,%lf,%" SCNx32 ",%" SCNu32 ",%u,%u",
        &r.cycle, &r.time_us, &r.wake_latency_ns, &r.pedal_torque_nm, &r.cadence_rad_s,
        &r.wheel_speed_mps, &r.strategy_torque_nm, &r.motor_torque_nm, &r.fault_bits, &r.generation,
        &r.limiter_state, &r.assist_level);
    if (n != 12) throw std::runtime_error("bad telemetry CSV line: " + line);
    rows.push_back(r);
  }
  return rows;
}

// Missed and doubled cycles in a log that must hold every cycle once, in order, from 0.
struct CycleCheck {
  std::uint64_t missed = 0;
  std::uint64_t doubled_or_backwards = 0;
  std::string first_problem;
};
CycleCheck check_cycles(const std::vector<CsvRow>& rows) {
  CycleCheck c;
  std::uint64_t expected = 0;
  for (const CsvRow& r : rows) {
    if (r.cycle > expected) {
      c.missed += r.cycle - expected;
      if (c.first_problem.empty())
        c.first_problem =
            "cycle " + std::to_string(r.cycle) + " after " + std::to_string(expected - 1);
    } else if (r.cycle < expected) {
      ++c.doubled_or_backwards;
      if (c.first_problem.empty())
        c.first_problem =
            "cycle " + std::to_string(r.cycle) + " again after " + std::to_string(expected - 1);
    }
    expected = std::max(expected, r.cycle + 1);
  }
  return c;
}

// Index of the row of `cycle` in a gap-free log starting at cycle 0.
std::optional<std::size_t> row_of(const std::vector<CsvRow>& rows, std::uint64_t cycle) {
  if (cycle >= rows.size() || rows[cycle].cycle != cycle) return std::nullopt;
  return static_cast<std::size_t>(cycle);
}

// --- The daemon under test -------------------------------------------------------------------

struct DaemonSetup {
  std::string strategy = "torque";
  std::string numeric = "fixed";  // production numerics
  std::uint32_t period_us = 500;
  std::uint32_t overrun_limit = 1000;  // see the top of the file
  int assist_level = 2;
  fs::path plugin_dir = EBIKE_BUILTIN_PLUGIN_DIR;
  std::string backend_toml = "[backend]\nkind = \"sim\"\n";  // the built-in Ho 30 N·m / 30 cpm ride
};

class Assistd {
 public:
  Assistd(const fs::path& dir, const DaemonSetup& setup)
      : dir_(dir),
        socket_(dir / "assistd.sock"),
        csv_(dir / "telemetry.csv"),
        log_(dir / "assistd.log"),
        period_us_(setup.period_us) {
    const fs::path config = dir / "assistd.toml";
    std::ofstream(config) << "[daemon]\n"
                          << "plugin_dir = \"" << setup.plugin_dir.string() << "\"\n"
                          << "socket = \"" << socket_.string() << "\"\n"
                          << "duration_s = " << kBackstopDurationS << "\n"
                          << "[strategy]\n"
                          << "name = \"" << setup.strategy << "\"\n"
                          << "numeric = \"" << setup.numeric << "\"\n"
                          << "fallback = \"noassist\"\n"
                          << "assist_level = " << setup.assist_level << "\n"
                          << "[loop]\n"
                          << "period_us = " << setup.period_us << "\n"
                          << "overrun_limit = " << setup.overrun_limit << "\n"
                          << "sched_fifo = true\nrt_priority = 50\nlock_memory = false\n"
                          << setup.backend_toml << "[telemetry]\n"
                          << "ring_capacity = 65536\n"
                          << "csv = \"" << csv_.string() << "\"\n"
                          << "[limiter]\n"
                          << "max_torque_nm = " << kMaxTorqueNm << "\n"
                          << "rise_rate_nm_s = " << kRiseRateNmPerS << "\n"
                          << "fall_rate_nm_s = " << kFallRateNmPerS << "\n"
                          << "cutoff_ramp_s = " << kCutoffRampS << "\n";
    process_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{EBIKE_ASSISTD_PATH, "--config", config.string()}, log_);
  }

  // Waits until the socket accepts a connection (the daemon is up) or the child exits.
  ::testing::AssertionResult wait_ready(std::chrono::milliseconds timeout = 15s) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      if (process_->exited())
        return ::testing::AssertionFailure() << "assistd exited at start-up:\n" << log();
      try {
        client_ = std::make_unique<ControlClient>(socket_.string());
        // SCHED_FIFO granted? Refusals are listed in the status warnings.
        realtime_ = true;
        const Json first_status = status();
        for (const Json& w : first_status["warnings"])
          if (w.get<std::string>().find("SCHED_FIFO") != std::string::npos) realtime_ = false;
        return ::testing::AssertionSuccess();
      } catch (const ControlClientError&) {
        std::this_thread::sleep_for(20ms);
      }
    }
    return ::testing::AssertionFailure() << "assistd did not open " << socket_ << " in time:\n"
                                         << log();
  }

  // One request on the daemon's main client; the whole reply ({id, ok, result|error}).
  Json request(const Json& request, std::chrono::milliseconds timeout = 5s) {
    return client_->request(request, timeout);
  }
  // A request that must succeed: its result (a failed test and null otherwise).
  Json ok(const Json& req, std::chrono::milliseconds timeout = 5s) {
    const Json reply = request(req, timeout);
    if (!reply.value("ok", false)) {
      ADD_FAILURE() << req.dump() << " → " << reply.dump();
      return nullptr;
    }
    return reply["result"];
  }
  Json status() { return ok({{"cmd", "status"}}); }
  std::uint64_t cycles() { return status().value("cycles", std::uint64_t{0}); }

  // Waits until status satisfies pred; false on timeout.
  bool wait_status(const std::function<bool(const Json&)>& pred,
                   std::chrono::milliseconds timeout = 5s) {
    return wait_until([&] { return pred(status()); }, timeout, 5ms);
  }
  bool wait_torque(std::chrono::milliseconds timeout = 5s) {
    return wait_status([](const Json& s) { return s.value("motor_torque_nm", 0.0) > 0.5; },
                       timeout);
  }
  // Without SCHED_FIFO machine load may latch the deadline fault at any time (see the top):
  // clears it until torque flows. With SCHED_FIFO it is wait_torque().
  bool wait_torque_clearing_load_faults(std::chrono::milliseconds timeout = 5s) {
    if (realtime_) return wait_torque(timeout);
    return wait_status(
        [&](const Json& s) {
          if (s["faults"]["deadline_fault"].get<bool>()) ok({{"cmd", "reset_fault"}});
          return s.value("motor_torque_nm", 0.0) > 0.5;
        },
        timeout);
  }

  // `shutdown` over the socket; the exit code (128 + signal, or -1 if it did not exit in time).
  int shutdown() {
    try {
      ok({{"cmd", "shutdown"}});
    } catch (const ControlClientError& e) {
      ADD_FAILURE() << "shutdown: " << e.what();
    }
    const auto code = process_->wait_exit(10s);
    return code ? *code : -1;
  }

  [[nodiscard]] std::string log() const { return read_text(log_); }
  [[nodiscard]] pid_t pid() const { return process_->pid(); }
  [[nodiscard]] ChildProcess& process() { return *process_; }
  [[nodiscard]] const fs::path& socket() const { return socket_; }
  [[nodiscard]] const fs::path& csv() const { return csv_; }
  [[nodiscard]] double period_s() const { return static_cast<double>(period_us_) * 1e-6; }
  // The loop thread runs SCHED_FIFO (the deadline assertions hold only then, see the top).
  [[nodiscard]] bool realtime() const { return realtime_; }

 private:
  fs::path dir_;
  fs::path socket_;
  fs::path csv_;
  fs::path log_;
  std::uint32_t period_us_;
  bool realtime_ = false;
  std::unique_ptr<ChildProcess> process_;
  std::unique_ptr<ControlClient> client_;
};

// No deadline fault: asserted when the loop runs real-time, reported otherwise (see the top).
void expect_no_deadline_fault(bool realtime, bool deadline_fault, const char* where) {
  if (realtime) {
    EXPECT_FALSE(deadline_fault) << where;
  } else if (deadline_fault) {
    std::printf(
        "[e2e] note: %s: deadline fault while running without SCHED_FIFO (machine load), not "
        "asserted\n",
        where);
  }
}

// Fault bits a strategy or plugin load could cause: everything but the overrun condition, which
// only says the previous tick ended late (machine load).
constexpr std::uint32_t kFaultMask = (kDaemonMask & ~kOverrunBit) | kHazardousMask;

class AssistdE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(EBIKE_ASSISTD_PATH))
      GTEST_SKIP() << "assistd not built: " << EBIKE_ASSISTD_PATH;
    if (!fs::exists(fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / "libebike_strategy_noassist.so"))
      GTEST_SKIP() << "built-in plugins not built in " << EBIKE_BUILTIN_PLUGIN_DIR;
  }

  // Starts the daemon; a failed assertion (with the daemon's log) when it does not come up.
  ::testing::AssertionResult start(const DaemonSetup& setup) {
    daemon_ = std::make_unique<Assistd>(dir_.path(), setup);
    return daemon_->wait_ready();
  }

  // Members are destroyed in reverse order: the daemon is killed before the peer stops and
  // before the directory goes.
  TempDir dir_;
  std::unique_ptr<link::SimulatedMotorController> peer_;
  std::unique_ptr<ChildProcess> peer_process_;
  std::unique_ptr<Assistd> daemon_;
};

// ---------------------------------------------------------------------------------------------
// a. 1,000 hot swaps

struct SwapReply {
  std::uint64_t cycle = 0;
  std::uint32_t generation = 0;
  std::string strategy;
};

TEST_F(AssistdE2eTest, ThousandSwapsThroughTheSocketAreEachOnOneCycleBoundaryAndSlewLimited) {
  // GIVEN assistd riding the simulated bike (fixed numerics, 500 µs) WHEN 1,000 switches cycle through six laws over the socket THEN the CSV has every cycle once, the generation changes exactly at each reported swap cycle, and no torque step exceeds the limiter's slew bound except the documented safety cuts
  ASSERT_TRUE(start(DaemonSetup{}));
  ASSERT_TRUE(daemon_->wait_torque()) << "no assist before the swaps:\n" << daemon_->log();

  const std::vector<std::string> laws = {"sppt",  "dppt",    "proportional",
                                         "power", "cadence", "torque"};
  constexpr int kSwaps = 1000;
  std::vector<SwapReply> swaps;
  swaps.reserve(kSwaps);
  std::vector<double> reply_ms;
  std::int64_t max_cost_ns = 0;
  std::uint32_t last_generation = daemon_->status()["strategy"]["generation"].get<std::uint32_t>();
  const auto started = std::chrono::steady_clock::now();
  for (int i = 0; i < kSwaps; ++i) {
    const std::string& law = laws[static_cast<std::size_t>(i) % laws.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const Json r = daemon_->ok({{"cmd", "switch"}, {"strategy", law}});
    reply_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    ASSERT_TRUE(r.is_object()) << "swap " << i;
    ASSERT_EQ(r.value("active", ""), law) << "swap " << i << ": " << r.dump();
    SwapReply s{r.at("swap_cycle").get<std::uint64_t>(), r.at("generation").get<std::uint32_t>(),
                law};
    ASSERT_EQ(s.generation, last_generation + 1)
        << "swap " << i << ": one generation per swap, no fallback";
    if (!swaps.empty()) {
      ASSERT_GT(s.cycle, swaps.back().cycle) << "swap " << i << ": two swaps on one boundary";
    }
    last_generation = s.generation;
    max_cost_ns = std::max(max_cost_ns, r.value("swap_cost_ns", std::int64_t{0}));
    swaps.push_back(s);
  }
  const double swaps_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const Json status = daemon_->status();
  EXPECT_EQ(status["swaps"]["count"].get<std::uint64_t>(), static_cast<std::uint64_t>(kSwaps));
  EXPECT_EQ(status["strategy"]["name"], laws[(kSwaps - 1) % laws.size()]);
  EXPECT_EQ(status["faults"]["strategy_faults"].get<std::uint64_t>(), 0u);
  expect_no_deadline_fault(daemon_->realtime(), status["faults"]["deadline_fault"].get<bool>(),
                           "1000 swaps");
  EXPECT_EQ(status["telemetry"]["ring_dropped"].get<std::uint64_t>(), 0u)
      << "the CSV could not be complete";
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();

  const std::vector<CsvRow> rows = read_csv(daemon_->csv());
  ASSERT_GT(rows.size(), swaps.back().cycle);
  // Every cycle exactly once.
  const CycleCheck cycles = check_cycles(rows);
  EXPECT_EQ(rows.front().cycle, 0u);
  EXPECT_EQ(cycles.missed, 0u) << cycles.first_problem;
  EXPECT_EQ(cycles.doubled_or_backwards, 0u) << cycles.first_problem;

  // The generation changes exactly at the reported swap cycles, and to the reported generation.
  std::size_t next_swap = 0;
  std::uint32_t expected_generation = rows.front().generation;
  std::uint64_t generation_errors = 0;
  std::string first_generation_error;
  for (const CsvRow& r : rows) {
    if (next_swap < swaps.size() && swaps[next_swap].cycle == r.cycle)
      expected_generation = swaps[next_swap++].generation;
    if (r.generation != expected_generation) {
      if (generation_errors++ == 0)
        first_generation_error = "cycle " + std::to_string(r.cycle) + ": generation " +
                                 std::to_string(r.generation) + ", expected " +
                                 std::to_string(expected_generation);
    }
  }
  EXPECT_EQ(next_swap, swaps.size()) << "a reported swap cycle is not in the log";
  EXPECT_EQ(generation_errors, 0u) << first_generation_error;

  // Slew bound on every cycle. Rises are never exempt (envelopes and cuts only lower the
  // torque, and the limiter's output is its next slew state). Falls beyond the voluntary
  // rate are the documented safety cuts (docs/safety.md, "Slew-limited changes"): brake and
  // faults immediate, envelopes (speed fade, over-speed, rated torque, power) immediate, walk
  // by its own limits, a cut-off by its fast ramp (max_torque / cutoff_ramp_s), forced to zero
  // at the distance backstop.
  const double dt_s = daemon_->period_s();
  const double rise_nm = kRiseRateNmPerS * dt_s + kCsvToleranceNm;
  const double fall_nm = kFallRateNmPerS * dt_s + kCsvToleranceNm;
  const double cutoff_fall_nm = kMaxTorqueNm / kCutoffRampS * dt_s + kCsvToleranceNm;
  constexpr std::uint32_t kImmediate = kBrakeBit | kCutoffDistanceBit | kSpeedFadeBit |
                                       kOverSpeedBit | kWalkBit | kTorqueLimitedBit |
                                       kPowerLimitedBit | kHazardousMask | kDaemonMask;
  constexpr std::uint32_t kCutoff = kNotPedallingBit | kAssistOffBit;
  std::uint64_t slew_violations = 0;
  std::string first_violation;
  double max_rise_nm = 0.0;
  double max_voluntary_fall_nm = 0.0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const double step = rows[i].motor_torque_nm - rows[i - 1].motor_torque_nm;
    const std::uint32_t bits = rows[i].fault_bits;
    const bool ok = step >= 0.0 ? step <= rise_nm
                                : ((bits & kImmediate) != 0u ||
                                   -step <= ((bits & kCutoff) != 0u ? cutoff_fall_nm : fall_nm));
    if (step > 0.0) max_rise_nm = std::max(max_rise_nm, step);
    if (step < 0.0 && (bits & (kImmediate | kCutoff)) == 0u)
      max_voluntary_fall_nm = std::max(max_voluntary_fall_nm, -step);
    if (!ok && slew_violations++ == 0) {
      char text[200];
      std::snprintf(text, sizeof text, "cycle %" PRIu64 ": %.6f -> %.6f N·m, bits 0x%08" PRIx32,
                    rows[i].cycle, rows[i - 1].motor_torque_nm, rows[i].motor_torque_nm, bits);
      first_violation = text;
    }
  }
  EXPECT_EQ(slew_violations, 0u) << first_violation;

  // At the swaps themselves: the step, how many swaps happened with torque flowing, and at how
  // many the new law asked for more than one slew step (the limiter bounded the step there).
  std::uint64_t swaps_with_torque = 0;
  std::uint64_t swaps_bounded_by_limiter = 0;
  std::uint64_t swaps_exempt = 0;
  double max_swap_rise_nm = 0.0;
  double max_swap_fall_nm = 0.0;
  double max_motor_nm = 0.0;
  for (const CsvRow& r : rows) max_motor_nm = std::max(max_motor_nm, r.motor_torque_nm);
  for (const SwapReply& s : swaps) {
    const auto k = row_of(rows, s.cycle);
    ASSERT_TRUE(k && *k > 0) << "swap cycle " << s.cycle;
    const CsvRow& before = rows[*k - 1];
    const CsvRow& at = rows[*k];
    ASSERT_NE(before.generation, at.generation)
        << "swap at cycle " << s.cycle << " is not on a boundary";
    const double step = at.motor_torque_nm - before.motor_torque_nm;
    max_swap_rise_nm = std::max(max_swap_rise_nm, step);
    max_swap_fall_nm = std::max(max_swap_fall_nm, -step);
    if (before.motor_torque_nm > 0.5) ++swaps_with_torque;
    if (std::fabs(at.strategy_torque_nm - before.motor_torque_nm) >
        (at.strategy_torque_nm > before.motor_torque_nm ? rise_nm : fall_nm))
      ++swaps_bounded_by_limiter;
    if ((at.fault_bits & (kImmediate | kCutoff)) != 0u) ++swaps_exempt;
  }
  EXPECT_GT(max_motor_nm, 5.0)
      << "the ride gave (almost) no assist: the slew check would be vacuous";
  EXPECT_GT(swaps_with_torque, static_cast<std::uint64_t>(kSwaps / 2))
      << "most swaps must happen while torque flows";
  std::sort(reply_ms.begin(), reply_ms.end());
  std::printf(
      "[e2e] 1000 swaps in %.2f s (reply p50 %.2f ms, p99 %.2f ms, max %.2f ms), max loop swap "
      "cost %.1f us; "
      "%zu cycles, missed %" PRIu64 ", doubled %" PRIu64 ", generation errors %" PRIu64 "\n",
      swaps_s, reply_ms[reply_ms.size() / 2], reply_ms[reply_ms.size() * 99 / 100], reply_ms.back(),
      static_cast<double>(max_cost_ns) * 1e-3, rows.size(), cycles.missed,
      cycles.doubled_or_backwards, generation_errors);
  std::printf(
      "[e2e] slew: bound rise %.6f / fall %.6f N·m per tick; max rise %.6f, max voluntary fall "
      "%.6f over the "
      "ride; at the swaps max rise %.6f, max fall %.6f; %" PRIu64
      " swaps with torque > 0.5 N·m, %" PRIu64
      " where the new law asked for more than one slew step, %" PRIu64
      " during a safety cut/envelope; "
      "max motor %.3f N·m\n",
      rise_nm - kCsvToleranceNm, fall_nm - kCsvToleranceNm, max_rise_nm, max_voluntary_fall_nm,
      max_swap_rise_nm, max_swap_fall_nm, swaps_with_torque, swaps_bounded_by_limiter, swaps_exempt,
      max_motor_nm);
}

// ---------------------------------------------------------------------------------------------
// b. Bad plugins

TEST_F(AssistdE2eTest, BadPluginsAreRefusedByLoadNamingExpectedAndActualWhileTheStrategyRides) {
  // GIVEN assistd riding on torque and five broken plugin files dropped into its plugin directory WHEN each is loaded over the socket THEN each load fails naming expected vs actual, the cycle counter advances, torque stays active with generation 0 and no fault bit, and a good plugin then loads
  const fs::path bad_dir = EBIKE_BAD_PLUGIN_DIR;
  if (!fs::exists(bad_dir / "libabi_major2.so"))
    GTEST_SKIP() << "bad test plugins not built in " << bad_dir;
  const fs::path plugin_dir = make_plugin_dir(dir_.path(), {"torque", "noassist"}, {});
  DaemonSetup setup;
  setup.plugin_dir = plugin_dir;
  ASSERT_TRUE(start(setup));
  ASSERT_TRUE(daemon_->wait_torque());

  struct Case {
    const char* file;
    std::vector<std::string> expected_text;  // every piece must be in the error
  };
  const std::vector<Case> cases = {
      {"libabi_major2.so", {"ABI major 2, expected 1"}},
      {"liboversized.so",
       {"descriptor struct_size 8192 bytes, expected at least", "and at most 4096"}},
      {"libundersized.so", {"descriptor struct_size 40 bytes, expected at least"}},
      {"libmissing_symbol.so",
       {"missing entry symbol 'ebike_plugin_entry', expected an exported C function"}},
      {"libno_step_q.so", {"declares fixed numerics but step_q is NULL"}},
  };
  // Dropped in while the daemon runs: the `load` request is the first time the host sees them.
  for (const Case& c : cases) install_plugin(bad_dir / c.file, plugin_dir);
  install_plugin(bad_dir / "libgood_ratio.so", plugin_dir);

  for (const Case& c : cases) {
    const Json before = daemon_->status();
    const Json reply = daemon_->request({{"cmd", "load"}, {"file", c.file}});
    EXPECT_FALSE(reply.value("ok", true)) << c.file << ": " << reply.dump();
    const std::string error = reply.value("error", "");
    for (const auto& piece : c.expected_text)
      EXPECT_NE(error.find(piece), std::string::npos) << c.file << ": " << error;
    EXPECT_NE(error.find(c.file), std::string::npos) << "the error names the file: " << error;
    // The active strategy is undisturbed.
    std::this_thread::sleep_for(20ms);
    const Json after = daemon_->status();
    EXPECT_GT(after["cycles"].get<std::uint64_t>(), before["cycles"].get<std::uint64_t>())
        << c.file;
    EXPECT_EQ(after["strategy"]["name"], "torque") << c.file;
    EXPECT_EQ(after["strategy"]["generation"].get<std::uint32_t>(), 0u) << c.file;
    EXPECT_EQ(after["faults"]["daemon_bits"].get<std::uint32_t>() & kFaultMask, 0u)
        << c.file << ": " << after["faults"].dump();
    EXPECT_EQ(after["faults"]["strategy_faults"].get<std::uint64_t>(), 0u) << c.file;
    EXPECT_FALSE(after["limiter"]["latched"].get<bool>()) << c.file;
    std::printf("[e2e] load %s refused: %s\n", c.file, error.c_str());
  }
  const Json plugins = daemon_->ok({{"cmd", "list_plugins"}});
  for (const Json& p : plugins)
    EXPECT_NE(p.value("name", ""), "ratio_half") << "a refused plugin was registered";
  // Control: the same path accepts a good plugin and can ride it.
  const Json loaded = daemon_->ok({{"cmd", "load"}, {"file", "libgood_ratio.so"}});
  EXPECT_EQ(loaded.value("name", ""), "ratio_half");
  const Json swapped = daemon_->ok({{"cmd", "switch"}, {"strategy", "ratio_half"}});
  EXPECT_EQ(swapped.value("active", ""), "ratio_half");
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();

  const std::vector<CsvRow> rows = read_csv(daemon_->csv());
  const CycleCheck cycles = check_cycles(rows);
  EXPECT_EQ(cycles.missed + cycles.doubled_or_backwards, 0u) << cycles.first_problem;
  const std::uint64_t swap_cycle = swapped.value("swap_cycle", std::uint64_t{0});
  std::uint64_t faulty_rows = 0;
  for (const CsvRow& r : rows)
    if (r.cycle < swap_cycle && ((r.fault_bits & kFaultMask) != 0u || r.generation != 0u))
      ++faulty_rows;
  EXPECT_EQ(faulty_rows, 0u)
      << "rows before the good swap with a daemon/hazard bit or another generation";
}

// ---------------------------------------------------------------------------------------------
// c. Misbehaving plugins and a slow create()

TEST_F(AssistdE2eTest, MisbehavingPluginFaultsAreContainedByTheFallbackAndReported) {
  // GIVEN assistd riding on torque WHEN test_misbehave is switched in and after 200 good steps returns NaN / throws / asks 1e6 N·m / inf / a non-zero code THEN that tick's torque is zero, noassist runs from the next cycle, status reports the fault and its cycle, the daemon keeps running, and reset_fault + switch restores assist
  const fs::path test_dir = EBIKE_DAEMON_TEST_PLUGIN_DIR;
  if (!fs::exists(test_dir / "libebike_test_strategy_misbehave.so"))
    GTEST_SKIP() << "test plugins not built in " << test_dir;
  DaemonSetup setup;
  setup.plugin_dir = make_plugin_dir(dir_.path(), {"torque", "noassist"},
                                     {test_dir / "libebike_test_strategy_misbehave.so"});
  ASSERT_TRUE(start(setup));
  ASSERT_TRUE(daemon_->wait_torque());

  struct Mode {
    int mode;
    const char* what;
    bool latches_limiter;  // NaN, inf and out-of-range latch the limiter's bad_command
  };
  const std::vector<Mode> modes = {{1, "NaN", true},
                                   {2, "throw", false},
                                   {3, "out of range (1e6 N·m)", true},
                                   {6, "inf", true},
                                   {4, "non-zero return", false}};
  constexpr std::uint64_t kGoodSteps = 200;
  struct Observed {
    std::uint64_t swap_cycle = 0;
    std::uint64_t fault_cycle = 0;
    std::uint64_t reset_cycle = 0;
  };
  std::vector<Observed> observed;
  std::uint64_t faults_before = 0;
  for (const Mode& m : modes) {
    SCOPED_TRACE(m.what);
    const Json swapped =
        daemon_->ok({{"cmd", "switch"},
                     {"strategy", "test_misbehave"},
                     {"params", {{"mode", m.mode}, {"after_steps", kGoodSteps}, {"gain", 0.5}}}});
    ASSERT_TRUE(swapped.is_object());
    Observed o;
    o.swap_cycle = swapped.at("swap_cycle").get<std::uint64_t>();
    ASSERT_TRUE(daemon_->wait_status([](const Json& s) {
      return s["strategy"]["name"] == "noassist";
    })) << daemon_->status().dump();
    const Json s = daemon_->status();
    EXPECT_TRUE(s["running"].get<bool>());
    EXPECT_TRUE(s["strategy"]["fallback_active"].get<bool>());
    EXPECT_EQ(s["faults"]["strategy_faults"].get<std::uint64_t>(), faults_before + 1)
        << "one faulty tick, then the fallback";
    o.fault_cycle = s["faults"]["last_strategy_fault_cycle"].get<std::uint64_t>();
    EXPECT_EQ(o.fault_cycle, o.swap_cycle + kGoodSteps) << "the first bad step is the fault";
    const auto& daemon_faults = s["faults"]["daemon"];
    EXPECT_NE(std::find(daemon_faults.begin(), daemon_faults.end(), "strategy_fault"),
              daemon_faults.end())
        << daemon_faults.dump();
    EXPECT_NE(std::find(daemon_faults.begin(), daemon_faults.end(), "fallback_active"),
              daemon_faults.end())
        << daemon_faults.dump();
    EXPECT_EQ(s["limiter"]["latched"].get<bool>(), m.latches_limiter) << s["limiter"].dump();
    bool fallback_event = false;
    for (const Json& e : s["swaps"]["recent"])
      fallback_event = fallback_event || (e["reason"] == "fallback" &&
                                          e["cycle"].get<std::uint64_t>() == o.fault_cycle + 1);
    EXPECT_TRUE(fallback_event) << "fallback swap at the cycle after the fault: "
                                << s["swaps"].dump();
    const std::uint64_t c0 = s["cycles"].get<std::uint64_t>();
    std::this_thread::sleep_for(30ms);
    EXPECT_GT(daemon_->cycles(), c0) << "the loop keeps running on the fallback";
    // Recovery: clear the latches, back to torque, assist flows again.
    const Json reset = daemon_->ok({{"cmd", "reset_fault"}});
    o.reset_cycle = reset.value("cycle", std::uint64_t{0});
    daemon_->ok({{"cmd", "switch"}, {"strategy", "torque"}});
    EXPECT_TRUE(daemon_->wait_torque()) << "no assist after reset_fault + switch";
    const Json after = daemon_->status();
    EXPECT_FALSE(after["strategy"]["fallback_active"].get<bool>());
    EXPECT_FALSE(after["limiter"]["latched"].get<bool>());
    EXPECT_EQ(after["faults"]["daemon_bits"].get<std::uint32_t>() & kStrategyFaultBit, 0u);
    faults_before = after["faults"]["strategy_faults"].get<std::uint64_t>();
    observed.push_back(o);
  }
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();

  const std::vector<CsvRow> rows = read_csv(daemon_->csv());
  const CycleCheck cycles = check_cycles(rows);
  EXPECT_EQ(cycles.missed + cycles.doubled_or_backwards, 0u) << cycles.first_problem;
  for (std::size_t i = 0; i < observed.size(); ++i) {
    SCOPED_TRACE(modes[i].what);
    const Observed& o = observed[i];
    const auto f = row_of(rows, o.fault_cycle);
    ASSERT_TRUE(f.has_value());
    double good_max_nm = 0.0;
    for (std::uint64_t c = o.swap_cycle; c < o.fault_cycle; ++c)
      good_max_nm = std::max(good_max_nm, rows[c].motor_torque_nm);
    EXPECT_GT(good_max_nm, 0.1) << "torque flowed from the plugin before it misbehaved";
    EXPECT_EQ(rows[*f].motor_torque_nm, 0.0) << "zero torque on the faulty tick";
    EXPECT_NE(rows[*f].fault_bits & kStrategyFaultBit, 0u);
    // From the fault to the reset nothing reaches the motor (noassist, and latched for NaN/inf/range).
    double after_max_nm = 0.0;
    for (std::uint64_t c = o.fault_cycle; c < std::min<std::uint64_t>(o.reset_cycle, rows.size());
         ++c)
      after_max_nm = std::max(after_max_nm, rows[c].motor_torque_nm);
    EXPECT_EQ(after_max_nm, 0.0);
    std::printf("[e2e] %s: swap at %" PRIu64 ", fault at %" PRIu64 " (swap + %" PRIu64
                "), torque before %.3f N·m, "
                "zero until the reset at %" PRIu64 "\n",
                modes[i].what, o.swap_cycle, o.fault_cycle, o.fault_cycle - o.swap_cycle,
                good_max_nm, o.reset_cycle);
  }
}

TEST_F(AssistdE2eTest, SlowPluginCreateDoesNotStallTheLoop) {
  // GIVEN assistd riding on torque at 500 µs WHEN a switch to test_slow (create() sleeps 2 s) is requested THEN the cycle counter keeps advancing during the create (telemetry CSV grows, cycles contiguous), no deadline fault occurs, and the swap completes onto test_slow
  const fs::path test_dir = EBIKE_DAEMON_TEST_PLUGIN_DIR;
  if (!fs::exists(test_dir / "libebike_test_strategy_slow.so"))
    GTEST_SKIP() << "test plugins not built in " << test_dir;
  DaemonSetup setup;
  setup.plugin_dir = make_plugin_dir(dir_.path(), {"torque", "noassist"},
                                     {test_dir / "libebike_test_strategy_slow.so"});
  ASSERT_TRUE(start(setup));
  ASSERT_TRUE(daemon_->wait_torque());

  constexpr double kCreateS = 2.0;
  const Json before = daemon_->status();
  std::atomic<bool> done{false};
  Json swap_reply;
  std::string swap_error;
  std::int64_t sent_us = 0;
  std::int64_t replied_us = 0;
  std::thread switcher([&] {
    try {
      ControlClient client(daemon_->socket().string());
      sent_us = monotonic_us();
      swap_reply = client.request({{"cmd", "switch"},
                                   {"strategy", "test_slow"},
                                   {"params", {{"create_delay_s", kCreateS}, {"gain", 0.5}}}},
                                  10s);
      replied_us = monotonic_us();
    } catch (const std::exception& e) {
      swap_error = e.what();
    }
    done.store(true);
  });
  // During the create: the CSV (written by the telemetry thread, not the socket thread) grows.
  std::this_thread::sleep_for(300ms);
  const auto rows_early = read_csv(daemon_->csv());
  std::this_thread::sleep_for(1000ms);
  const auto rows_late = read_csv(daemon_->csv());
  const bool still_creating = !done.load();
  // A status request from a second client while the create runs: its latency is reported (the
  // socket server is one thread, so this measures whether a slow create blocks other clients).
  const auto status_t0 = std::chrono::steady_clock::now();
  double status_ms = -1.0;
  try {
    ControlClient second(daemon_->socket().string());
    const Json s = second.request({{"cmd", "status"}}, 10s);
    status_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - status_t0)
            .count();
    EXPECT_TRUE(s.value("ok", false)) << s.dump();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "status during a slow create: " << e.what();
  }
  switcher.join();
  ASSERT_TRUE(swap_error.empty()) << swap_error;
  ASSERT_TRUE(swap_reply.value("ok", false)) << swap_reply.dump();
  EXPECT_EQ(swap_reply["result"].value("active", ""), "test_slow");
  EXPECT_TRUE(still_creating)
      << "the create returned in under 1.3 s: the test did not observe the loop during it";
  EXPECT_GE(swap_reply["result"].value("swap_cycle", std::uint64_t{0}), rows_late.back().cycle)
      << "the swap happened before the create ended";
  ASSERT_FALSE(rows_early.empty());
  ASSERT_FALSE(rows_late.empty());
  EXPECT_GT(rows_late.back().cycle, rows_early.back().cycle + 100)
      << "the loop did not advance during create()";
  const Json after = daemon_->status();
  expect_no_deadline_fault(daemon_->realtime(), after["faults"]["deadline_fault"].get<bool>(),
                           "slow create (status)");
  EXPECT_EQ(after["strategy"]["name"], "test_slow");
  const std::uint64_t skipped_during = after["deadline"]["skipped_deadlines"].get<std::uint64_t>() -
                                       before["deadline"]["skipped_deadlines"].get<std::uint64_t>();
  const std::uint64_t overruns_during = after["deadline"]["overruns"].get<std::uint64_t>() -
                                        before["deadline"]["overruns"].get<std::uint64_t>();
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();

  const std::vector<CsvRow> rows = read_csv(daemon_->csv());
  const CycleCheck cycles = check_cycles(rows);
  EXPECT_EQ(cycles.missed + cycles.doubled_or_backwards, 0u) << cycles.first_problem;
  std::uint64_t window_rows = 0;
  std::uint64_t window_overrun_bits = 0;
  std::uint64_t deadline_rows = 0;
  for (const CsvRow& r : rows) {
    if ((r.fault_bits & kDeadlineFaultBit) != 0u) ++deadline_rows;
    if (static_cast<std::int64_t>(r.time_us) < sent_us ||
        static_cast<std::int64_t>(r.time_us) > replied_us)
      continue;
    ++window_rows;
    if ((r.fault_bits & kOverrunBit) != 0u) ++window_overrun_bits;
  }
  expect_no_deadline_fault(daemon_->realtime(), deadline_rows != 0, "slow create (CSV)");
  const double window_s = static_cast<double>(replied_us - sent_us) * 1e-6;
  // A loop blocked by the create would skip every grid point of it: one overrun, ~4000 skipped.
  EXPECT_LT(static_cast<double>(skipped_during), 0.5 * window_s / daemon_->period_s())
      << "the loop skipped the create's periods";
  EXPECT_GE(window_s, kCreateS * 0.95) << "the create took its 2 s";
  EXPECT_GT(window_rows, 100u) << "cycles during the create";
  std::printf("[e2e] slow create: switch reply after %.3f s; %" PRIu64
              " cycles ran meanwhile (%.0f expected at %.0f us), "
              "overruns during it %" PRIu64 " (status) / %" PRIu64 " ticks flagged (CSV), %" PRIu64
              " grid points skipped, "
              "deadline fault %s, SCHED_FIFO %s; status from a second client sent 1.3 s into the "
              "create answered after "
              "%.1f ms\n",
              window_s, window_rows, window_s / daemon_->period_s(), daemon_->period_s() * 1e6,
              overruns_during, window_overrun_bits, skipped_during,
              deadline_rows != 0 ? "yes" : "no", daemon_->realtime() ? "yes" : "no", status_ms);
}

// ---------------------------------------------------------------------------------------------
// d. Garbage on the socket

TEST_F(AssistdE2eTest, GarbageOnTheSocketGetsErrorRepliesAndLeavesTheLoopUndisturbed) {
  // GIVEN assistd riding on torque WHEN a client sends random bytes, a half line, a 70 kB line, an unknown command, wrong types, a path and deep nesting THEN each gets an error reply (the huge line also closes that connection), the loop keeps every cycle, and a second client's status shows the same strategy, generation and level with no fault
  ASSERT_TRUE(start(DaemonSetup{}));
  ASSERT_TRUE(daemon_->wait_torque());
  const Json before = daemon_->status();

  ControlClient garbage(daemon_->socket().string());
  // Reads one reply line; its JSON (null when no line came).
  auto reply = [&](std::chrono::milliseconds timeout = 3s) -> Json {
    const auto line = garbage.read_line(timeout);
    if (!line) return nullptr;
    return Json::parse(*line);
  };
  auto expect_error = [&](const std::string& what, const std::string& line,
                          const std::string& text) {
    garbage.send_raw(line, true);
    const Json r = reply();
    ASSERT_TRUE(r.is_object()) << what << ": no reply";
    EXPECT_FALSE(r.value("ok", true)) << what << ": " << r.dump();
    const std::string error = r.value("error", "");
    EXPECT_NE(error.find(text), std::string::npos) << what << ": " << error;
    std::printf("[e2e] %s → %s\n", what.c_str(), error.substr(0, 120).c_str());
  };

  // Random bytes (no newline inside: one request line), including invalid UTF-8.
  std::mt19937 rng(1234);
  std::string noise;
  for (int i = 0; i < 512; ++i) {
    char c = static_cast<char>(rng() & 0xFF);
    if (c == '\n' || c == '\r') c = '\x01';
    noise.push_back(c);
  }
  noise[0] = '\xC3';  // not '{', not whitespace: never valid JSON
  expect_error("random bytes", noise, "malformed JSON");
  expect_error("not an object", "[1, 2, 3]", "request must be a JSON object");
  expect_error("no cmd", R"({"id": 1})", "missing field \"cmd\"");
  expect_error("cmd not a string", R"({"cmd": 42})", "field \"cmd\" must be a string");
  expect_error("unknown command", R"({"cmd": "fly"})", "unknown cmd \"fly\"");
  expect_error("unknown argument", R"({"cmd": "status", "verbose": true})",
               "unknown field \"verbose\"");
  expect_error("level not an integer", R"({"cmd": "set_assist_level", "level": 2.5})",
               "must be an integer");
  expect_error("level as a string", R"({"cmd": "set_assist_level", "level": "5"})",
               "must be an integer");
  expect_error("strategy not a string", R"({"cmd": "switch", "strategy": 5})", "must be a string");
  expect_error("param not a number",
               R"({"cmd": "switch", "strategy": "torque", "params": {"assist_ratio": "high"}})",
               "must be a number");
  expect_error("unknown strategy", R"({"cmd": "switch", "strategy": "warp_drive"})", "warp_drive");
  expect_error("load a path", R"({"cmd": "load", "file": "../evil.so"})", "not a path");
  expect_error("level out of range", R"({"cmd": "set_assist_level", "level": 9})", "level");
  expect_error("deep nesting", std::string(40, '[') + std::string(40, ']'), "deeper than 32");
  // A half line gets no reply until its newline comes; completed, it is an ordinary request.
  garbage.send_raw(R"({"id": "half", "cmd": "sta)");
  EXPECT_FALSE(garbage.read_line(200ms).has_value()) << "a reply to half a line";
  garbage.send_raw(R"(tus"})", true);
  const Json completed = reply();
  EXPECT_TRUE(completed.value("ok", false)) << completed.dump();
  EXPECT_EQ(completed.value("id", ""), "half");
  // Half a line and then the client goes away: discarded.
  {
    ControlClient quitter(daemon_->socket().string());
    quitter.send_raw(R"({"cmd": "shutdown)");
  }
  // A line over 64 KiB: the one error reply that closes the connection.
  garbage.send_raw(std::string(70'000, 'x'));
  const Json huge = reply();
  ASSERT_TRUE(huge.is_object()) << "no reply to the huge line";
  EXPECT_NE(huge.value("error", "").find("longer than 65536 bytes"), std::string::npos)
      << huge.dump();
  bool closed = false;
  try {
    static_cast<void>(garbage.read_line(2s));
  } catch (const ControlClientError& e) {
    closed = e.kind() == ControlClientError::Kind::closed;
  }
  EXPECT_TRUE(closed) << "the connection stays open after a huge line";

  // The loop was never disturbed: a second client sees it running as before.
  std::this_thread::sleep_for(50ms);
  ControlClient second(daemon_->socket().string());
  const Json r = second.request({{"cmd", "status"}}, 5s);
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  const Json& after = r["result"];
  EXPECT_TRUE(after["running"].get<bool>());
  EXPECT_GT(after["cycles"].get<std::uint64_t>(), before["cycles"].get<std::uint64_t>());
  EXPECT_EQ(after["strategy"]["name"], "torque");
  EXPECT_EQ(after["strategy"]["generation"], before["strategy"]["generation"]);
  EXPECT_EQ(after["assist_level"], before["assist_level"]);
  EXPECT_EQ(after["faults"]["daemon_bits"].get<std::uint32_t>() & kFaultMask & ~kDeadlineFaultBit,
            0u)
      << after["faults"].dump();
  expect_no_deadline_fault(daemon_->realtime(), after["faults"]["deadline_fault"].get<bool>(),
                           "garbage");
  if (daemon_->realtime()) {
    EXPECT_GT(after["motor_torque_nm"].get<double>(), 0.0) << "assist still flows";
  }
  const std::uint64_t overruns = after["deadline"]["overruns"].get<std::uint64_t>() -
                                 before["deadline"]["overruns"].get<std::uint64_t>();
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();
  const std::vector<CsvRow> rows = read_csv(daemon_->csv());
  const CycleCheck cycles = check_cycles(rows);
  EXPECT_EQ(cycles.missed + cycles.doubled_or_backwards, 0u) << cycles.first_problem;
  std::uint64_t generations = 0;
  for (const CsvRow& row : rows) generations = std::max<std::uint64_t>(generations, row.generation);
  EXPECT_EQ(generations, 0u) << "garbage caused a swap";
  std::printf(
      "[e2e] garbage: %zu cycles logged, none missed; overruns while the garbage was handled: "
      "%" PRIu64 "\n",
      rows.size(), overruns);
}

// ---------------------------------------------------------------------------------------------
// e. Forced overruns

TEST_F(AssistdE2eTest, ConsecutiveOverrunsZeroTheMotorAndLatchTheDeadlineFaultUntilReset) {
  // GIVEN assistd at 1 ms with overrun_limit 3, riding on torque WHEN test_misbehave busy-waits 2.5 ms in every step THEN after 3 consecutive overruns the next record has zero torque and the latched deadline fault, zero stays through a switch back to torque, and reset_fault clears it and assist returns
  // ControlLoop::set_extra_tick_work_ns is not reachable from the program (no key, no
  // command), so a plugin that busy-waits makes the ticks slow.
  const fs::path test_dir = EBIKE_DAEMON_TEST_PLUGIN_DIR;
  if (!fs::exists(test_dir / "libebike_test_strategy_misbehave.so"))
    GTEST_SKIP() << "test plugins not built in " << test_dir;
  DaemonSetup setup;
  setup.period_us = 1000;
  setup.overrun_limit = 3;
  setup.plugin_dir = make_plugin_dir(dir_.path(), {"torque", "noassist"},
                                     {test_dir / "libebike_test_strategy_misbehave.so"});
  ASSERT_TRUE(start(setup));
  ASSERT_TRUE(daemon_->wait_torque_clearing_load_faults());

  constexpr double kBusyUs = 2500.0;
  const Json swapped =
      daemon_->ok({{"cmd", "switch"},
                   {"strategy", "test_misbehave"},
                   {"params", {{"mode", 5}, {"busy_us", kBusyUs}, {"gain", 0.5}}}});
  ASSERT_TRUE(swapped.is_object());
  const std::uint64_t slow_from = swapped.at("swap_cycle").get<std::uint64_t>();
  ASSERT_TRUE(daemon_->wait_status([](const Json& s) {
    return s["faults"]["deadline_fault"].get<bool>();
  })) << daemon_->status().dump();
  Json s = daemon_->status();
  EXPECT_EQ(s["motor_torque_nm"].get<double>(), 0.0);
  EXPECT_GE(s["deadline"]["overruns"].get<std::uint64_t>(), 3u);
  const std::uint64_t fault_cycle = s["faults"]["deadline_fault_cycle"].get<std::uint64_t>();
  const auto& daemon_faults = s["faults"]["daemon"];
  EXPECT_NE(std::find(daemon_faults.begin(), daemon_faults.end(), "deadline_fault"),
            daemon_faults.end())
      << daemon_faults.dump();
  // Latched: switching to a well-behaved strategy does not clear it.
  daemon_->ok({{"cmd", "switch"}, {"strategy", "torque"}});
  std::this_thread::sleep_for(100ms);
  s = daemon_->status();
  EXPECT_TRUE(s["faults"]["deadline_fault"].get<bool>()) << "the deadline fault is latched";
  EXPECT_EQ(s["motor_torque_nm"].get<double>(), 0.0);
  const std::uint64_t latched_seen_at = s["cycles"].get<std::uint64_t>();
  const std::uint64_t reset_cycle =
      daemon_->ok({{"cmd", "reset_fault"}}).value("cycle", std::uint64_t{0});
  s = daemon_->status();
  EXPECT_FALSE(s["faults"]["deadline_fault"].get<bool>());
  // Assist returns, unless (without SCHED_FIFO) machine load has latched the fault again.
  const bool torque_back = daemon_->wait_torque();
  s = daemon_->status();
  EXPECT_TRUE(torque_back || (!daemon_->realtime() && s["faults"]["deadline_fault"].get<bool>()))
      << "assist does not return after reset_fault: " << s.dump();
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();

  const std::vector<CsvRow> rows = read_csv(daemon_->csv());
  const CycleCheck cycles = check_cycles(rows);
  EXPECT_EQ(cycles.missed + cycles.doubled_or_backwards, 0u) << cycles.first_problem;
  // The first record carrying the latch after the slow plugin came in.
  std::size_t first = rows.size();
  for (std::size_t i = slow_from; i < rows.size(); ++i)
    if ((rows[i].fault_bits & kDeadlineFaultBit) != 0u) {
      first = i;
      break;
    }
  ASSERT_LT(first, rows.size()) << "no record with deadline_fault";
  ASSERT_GE(first, 3u);
  // Status names the third overrunning tick; the record after it is the first with the latch.
  EXPECT_EQ(rows[first].cycle, fault_cycle + 1);
  EXPECT_LE(rows[first].cycle, slow_from + 3) << "the latch comes by the third slow tick";
  // kOverrun in record k reports tick k−1: records first−2..first say ticks first−3..first−1 overran.
  for (std::size_t i = first - 2; i <= first; ++i)
    EXPECT_NE(rows[i].fault_bits & kOverrunBit, 0u) << "cycle " << rows[i].cycle;
  EXPECT_GT(rows[first - 1].motor_torque_nm, 0.0)
      << "torque was flowing up to the fault (else the zero proves nothing)";
  EXPECT_EQ(rows[first].motor_torque_nm, 0.0) << "zero on the first tick after the latch";
  std::uint64_t nonzero_while_latched = 0;
  std::size_t last_latched = first;
  for (std::size_t i = first; i < rows.size() && (rows[i].fault_bits & kDeadlineFaultBit) != 0u;
       ++i) {
    last_latched = i;
    if (rows[i].motor_torque_nm != 0.0) ++nonzero_while_latched;
  }
  EXPECT_EQ(nonzero_while_latched, 0u);
  // Latched through the switch back to torque (status saw it at latched_seen_at), cleared by the
  // reset (before its reply, which reports the cycle count when it was sent).
  EXPECT_GE(rows[last_latched].cycle + 1, latched_seen_at) << "the latch ended without a reset";
  EXPECT_LT(rows[last_latched].cycle, reset_cycle) << "the latch outlived the reset";
  // The zero is written at the end of the third overrunning tick (ControlLoop::run); the
  // record after it wakes at the next grid point after that: the gap is the tick's busy work
  // plus at most one period plus the wake-up latency (reported, not asserted: load-dependent).
  const double gap_ms = static_cast<double>(rows[first].time_us - rows[first - 1].time_us) * 1e-3;
  std::printf("[e2e] overruns: slow from cycle %" PRIu64 ", latch after cycle %" PRIu64 " (%" PRIu64
              " slow ticks), "
              "torque %.3f → 0 N·m; wake-to-wake gap across the latch %.3f ms (busy %.1f ms + ≤ 1 "
              "period + latency "
              "%.3f ms); zero for %zu records until the reset at cycle %" PRIu64 "\n",
              slow_from, fault_cycle, fault_cycle + 1 - slow_from, rows[first - 1].motor_torque_nm,
              gap_ms, kBusyUs * 1e-3, static_cast<double>(rows[first].wake_latency_ns) * 1e-6,
              last_latched - first + 1, reset_cycle);
}

// ---------------------------------------------------------------------------------------------
// f. SIGSTOP against the motor-controller link

std::string link_backend_toml(const fs::path& socket) {
  return "[backend]\nkind = \"link\"\n[backend.link]\ntransport = \"unix\"\nsocket = \"" +
         socket.string() + "\"\n";
}

TEST_F(AssistdE2eTest, SigstoppedDaemonIsCutByTheLinkPeerWithinItsDeadlineAndResumes) {
  // GIVEN assistd at 1 kHz on the link backend against an in-process simulated motor controller (deadline 30 interrupts = 2 ms) with torque flowing WHEN the daemon is SIGSTOPped THEN the peer zeroes the torque within its deadline plus scheduling slack, and after SIGCONT it applies commands and torque again
  const fs::path link_socket = dir_.path() / "link.sock";
  link::PeerConfig peer_config;  // 15 kHz interrupts, cut after 30 (2 ms), resume after 5 frames
  std::string error;
  peer_ = link::SimulatedMotorController::serve_unix(link_socket.string(), peer_config, error);
  ASSERT_TRUE(peer_) << error;
  DaemonSetup setup;
  setup.period_us = 1000;  // the link's rate: 15 interrupts per frame
  setup.backend_toml = link_backend_toml(link_socket);
  ASSERT_TRUE(start(setup));
  ASSERT_TRUE(peer_->wait_until(
      [](const link::PeerSnapshot& s) { return s.applied_torque_nm > 0.5; }, 10.0))
      << "no torque at the peer:\n"
      << daemon_->log();

  const link::StopProbeResult probe = link::probe_master_stop(*peer_, daemon_->pid(), 3.0);
  ASSERT_TRUE(probe.cut) << "the peer did not zero the torque while the daemon was stopped";
  EXPECT_TRUE(probe.resumed) << "the peer did not apply commands again after SIGCONT";
  const double deadline_s = peer_config.deadline_interrupts / peer_config.interrupt_rate_hz;
  // Slack: the peer's thread is an ordinary (SCHED_OTHER) thread in an ASan test process on a
  // shared 2-core machine; docs/link.md measured cuts at 2.09–2.14 ms and scheduler delays of
  // up to 6.4 ms under load. 50 ms tolerates a loaded machine and still fails a peer that only
  // notices a missing master by some coarse timeout (e.g. a 1 s status poll).
  constexpr double kSchedulingSlackS = 0.050;
  EXPECT_LE(probe.cut_after_last_frame_s, deadline_s + kSchedulingSlackS);
  EXPECT_GE(probe.cut_after_last_frame_s, deadline_s)
      << "cut before the deadline: the check is wrong";
  EXPECT_TRUE(peer_->wait_until(
      [](const link::PeerSnapshot& s) { return !s.torque_zeroed && s.applied_torque_nm > 0.5; },
      5.0))
      << "no torque at the peer after SIGCONT";
  const Json s = daemon_->status();
  EXPECT_TRUE(s["running"].get<bool>());
  EXPECT_EQ(s["backend"]["name"], "link");
  // Not asserted to be exactly 1: without real-time priority a loaded machine can delay the
  // daemon by more than 2 ms now and then, and the peer rightly cuts then too.
  const auto snap = peer_->snapshot();
  EXPECT_GE(snap.deadline_cuts, 1u);
  std::printf("[e2e] SIGSTOP: %" PRIu64
              " cut(s); cut %.3f ms after the last valid frame (deadline %.3f ms), %.3f ms after "
              "SIGSTOP; applying "
              "again %.3f ms after SIGCONT; daemon after: %" PRIu64
              " overruns, deadline fault %s, backend errors %" PRIu64 "; peer %" PRIu64
              " frames, %" PRIu64 " rejected, max %u interrupts between frames\n",
              snap.deadline_cuts, probe.cut_after_last_frame_s * 1e3, deadline_s * 1e3,
              probe.cut_after_stop_s * 1e3, probe.resume_after_cont_s * 1e3,
              s["deadline"]["overruns"].get<std::uint64_t>(),
              s["faults"]["deadline_fault"].get<bool>() ? "yes" : "no",
              s["backend"]["errors"].get<std::uint64_t>(), snap.frames_accepted,
              snap.frames_rejected, snap.max_interrupts_between_frames);
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();
}

#if defined(EBIKE_LINK_PEER_PATH)
TEST_F(AssistdE2eTest, LinkPeerProgramCutsAStoppedDaemonAndReportsTheResume) {
  // GIVEN the ebike-link-peer program serving a Unix socket and assistd on the link backend with torque flowing WHEN assistd is stopped for 100 ms and continued THEN the peer program's once-a-second report shows a cut within the 2 ms deadline plus slack, a resume, and applied torque again
  if (!fs::exists(EBIKE_LINK_PEER_PATH)) GTEST_SKIP() << "ebike-link-peer not built";
  const fs::path link_socket = dir_.path() / "link.sock";
  const fs::path peer_log = dir_.path() / "peer.log";
  peer_process_ = std::make_unique<ChildProcess>(
      std::vector<std::string>{EBIKE_LINK_PEER_PATH, link_socket.string()}, peer_log);
  ASSERT_TRUE(wait_until([&] { return fs::exists(link_socket); }, 10s)) << read_text(peer_log);
  DaemonSetup setup;
  setup.period_us = 1000;
  setup.backend_toml = link_backend_toml(link_socket);
  ASSERT_TRUE(start(setup));

  struct PeerLine {
    double applied_nm = 0.0;
    unsigned long long cuts = 0;
    unsigned long long resumes = 0;
    double last_cut_after_frame_ms = 0.0;
    bool zeroed = false;
  };
  auto last_line = [&]() -> std::optional<PeerLine> {
    const std::string text = read_text(peer_log);
    const std::size_t end = text.rfind('\n');
    if (end == std::string::npos) return std::nullopt;
    const std::size_t begin = text.rfind('\n', end - 1);
    const std::string line = text.substr(begin == std::string::npos ? 0 : begin + 1,
                                         end - (begin == std::string::npos ? 0 : begin + 1));
    PeerLine p;
    const char* applied = std::strstr(line.c_str(), "applied=");
    const char* cuts = std::strstr(line.c_str(), "cuts=");
    const char* resumes = std::strstr(line.c_str(), "resumes=");
    const char* after = std::strstr(line.c_str(), "last_cut_after_frame=");
    if (applied == nullptr || cuts == nullptr || resumes == nullptr || after == nullptr)
      return std::nullopt;
    p.applied_nm = std::strtod(applied + 8, nullptr);
    p.cuts = std::strtoull(cuts + 5, nullptr, 10);
    p.resumes = std::strtoull(resumes + 8, nullptr, 10);
    p.last_cut_after_frame_ms = std::strtod(after + 21, nullptr);
    p.zeroed = line.find("ZEROED") != std::string::npos;
    return p;
  };
  ASSERT_TRUE(wait_until(
      [&] {
        const auto p = last_line();
        return p && p->applied_nm > 0.5;
      },
      10s))
      << "no torque at the peer:\n"
      << read_text(peer_log) << daemon_->log();
  // Cuts before the stop (start-up, or the daemon delayed > 2 ms by a loaded machine) are legal.
  const unsigned long long cuts_before = last_line()->cuts;
  const unsigned long long resumes_before = last_line()->resumes;
  daemon_->process().signal(SIGSTOP);
  std::this_thread::sleep_for(100ms);
  daemon_->process().signal(SIGCONT);
  // The peer reports once a second: wait for a report showing the cut, the resume and torque.
  const bool reported = wait_until(
      [&] {
        const auto p = last_line();
        return p && p->cuts > cuts_before && p->resumes > resumes_before && !p->zeroed &&
               p->applied_nm > 0.5;
      },
      6s, 50ms);
  const auto p = last_line();
  ASSERT_TRUE(reported && p) << read_text(peer_log);
  // The reported latency is the last cut's (the SIGSTOP's, or a later one from machine load, see
  // above). Same deadline and slack as above (2 ms + 50 ms, justified there).
  EXPECT_GE(p->last_cut_after_frame_ms, 2.0);
  EXPECT_LE(p->last_cut_after_frame_ms, 52.0);
  std::printf(
      "[e2e] ebike-link-peer: %llu cut(s) before the stop, %llu after, the last %.3f ms after the "
      "master's last frame, %llu resume(s), "
      "applied %.3f N·m afterwards\n",
      cuts_before, p->cuts, p->last_cut_after_frame_ms, p->resumes, p->applied_nm);
  ASSERT_EQ(daemon_->shutdown(), 0) << daemon_->log();
}
#endif

}  // namespace
}  // namespace ebike::assistd
