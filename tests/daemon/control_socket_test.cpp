// Control socket server, protocol and assistctl, against a fake ControlHandler and a fake
// telemetry producer (an SpscRing the test thread or a producer thread pushes into).
#include "ebike/assistd/control_socket.hpp"

#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "ebike/assistd/control_client.hpp"

namespace ebike::assistd {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

class FakeHandler final : public ControlHandler {
 public:
  struct Call {
    std::string cmd;
    std::string name;
    std::map<std::string, double, std::less<>> params;
    double value = 0.0;
    int level = 0;
  };

  ControlReply status() override {
    record("status");
    if (throw_on_status.load()) throw std::runtime_error("boom");
    return ControlReply::success(
        {{"state", "running"}, {"strategy", "torque"}, {"assist_level", 2}});
  }
  ControlReply list_plugins() override {
    record("list_plugins");
    return ControlReply::success(
        json::array({{{"name", "builtin"}, {"strategies", json::array({"torque", "cadence"})}}}));
  }
  ControlReply load_plugin(const std::string& file) override {
    record("load", file);
    if (file == "missing.so") return ControlReply::failure("no plugin file \"missing.so\"");
    return ControlReply::success({{"loaded", file}});
  }
  ControlReply switch_strategy(const std::string& strategy,
                               const std::map<std::string, double, std::less<>>& params) override {
    record("switch", strategy, params);
    if (strategy == "bogus") return ControlReply::failure("unknown strategy \"bogus\"");
    return ControlReply::success({{"strategy", strategy}, {"generation", 2}});
  }
  ControlReply set_param(const std::string& name, double value) override {
    record("set_param", name, {}, value);
    return ControlReply::success({{"name", name}, {"value", value}});
  }
  ControlReply set_assist_level(int level) override {
    record("set_assist_level", {}, {}, 0.0, level);
    if (level > 5) {
      return ControlReply::failure("assist level " + std::to_string(level) +
                                   " out of range [0, 5]");
    }
    return ControlReply::success({{"assist_level", level}});
  }
  ControlReply reset_fault() override {
    record("reset_fault");
    return ControlReply::success();
  }
  ControlReply shutdown() override {
    record("shutdown");
    if (on_shutdown) on_shutdown();
    return ControlReply::success({{"shutting_down", true}});
  }

  std::vector<Call> calls() const {
    std::lock_guard lock(mutex_);
    return calls_;
  }
  std::atomic<bool> throw_on_status{false};
  std::function<void()> on_shutdown;  // runs on the server thread, inside the call

 private:
  void record(std::string cmd, std::string name = {},
              std::map<std::string, double, std::less<>> params = {}, double value = 0.0,
              int level = 0) {
    std::lock_guard lock(mutex_);
    calls_.push_back(Call{std::move(cmd), std::move(name), std::move(params), value, level});
  }
  mutable std::mutex mutex_;
  std::vector<Call> calls_;
};

TelemetryRecord make_record(std::uint64_t cycle) {
  TelemetryRecord r;
  r.cycle = cycle;
  r.time_us = cycle * 1000;  // 1 kHz
  r.pedal_torque_nm = 30.0;
  r.motor_torque_nm = 21.5;
  r.assist_level = 2;
  return r;
}

struct ProgramResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

class ControlSocketTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/ebike-ctl-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    path_ = dir_ + "/assistd.sock";
  }
  void TearDown() override {
    server_.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  ControlSocketConfig config() const {
    ControlSocketConfig c;
    c.path = path_;
    return c;
  }
  void start(ControlSocketConfig c) {
    server_ = std::make_unique<ControlSocketServer>(handler_, std::move(c), &source_);
    server_->start();
  }
  void start() { start(config()); }

  ControlClient connect() const { return ControlClient(path_); }

  static json ask(ControlClient& client, json request) {
    return client.request(std::move(request), 3s);
  }
  // Sends one raw line and returns the next line parsed.
  static json raw(ControlClient& client, const std::string& line) {
    client.send_raw(line, true);
    const auto reply = client.read_line(3s);
    if (!reply) return json("timeout");
    return json::parse(*reply, nullptr, false);
  }
  // Reads until the connection closes; true when it did within the timeout.
  static bool closes_within(ControlClient& client, std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    try {
      while (Clock::now() < deadline) (void)client.read_line(50ms);
    } catch (const ControlClientError& e) {
      return e.kind() == ControlClientError::Kind::closed;
    }
    return false;
  }
  template <class Pred>
  static bool eventually(Pred pred, std::chrono::milliseconds timeout = 3s) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      if (pred()) return true;
      std::this_thread::sleep_for(5ms);
    }
    return pred();
  }
  // The next telemetry message, skipping anything else.
  static json next_telemetry(ControlClient& client, std::chrono::milliseconds timeout = 3s) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      const auto line = client.read_line(50ms);
      if (!line) continue;
      json m = json::parse(*line, nullptr, false);
      if (m.is_object() && m.contains("telemetry")) return m;
    }
    return nullptr;
  }

  ProgramResult assistctl(const std::string& args) const {
    if (!std::filesystem::exists(EBIKE_ASSISTCTL_PATH)) {
      ADD_FAILURE() << "assistctl is not built at " << EBIKE_ASSISTCTL_PATH
                    << " (build target assistctl)";
      return {};
    }
    const std::string out = dir_ + "/out.txt";
    const std::string err = dir_ + "/err.txt";
    const std::string command =
        std::string("'") + EBIKE_ASSISTCTL_PATH + "' " + args + " >'" + out + "' 2>'" + err + "'";
    const int status = std::system(command.c_str());
    ProgramResult r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    auto slurp = [](const std::string& p) {
      std::ifstream in(p);
      std::stringstream ss;
      ss << in.rdbuf();
      return ss.str();
    };
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
  }
  std::string socket_arg() const { return "--socket '" + path_ + "'"; }

  std::string dir_;
  std::string path_;
  FakeHandler handler_;
  SpscRing<TelemetryRecord> ring_{1024};
  RingTelemetrySource source_{ring_};
  std::unique_ptr<ControlSocketServer> server_;
};

// ---- every command round-trips ----------------------------------------------------------

TEST_F(ControlSocketTest, StatusRoundTrips) {
  // GIVEN a running server WHEN a client asks status THEN the reply carries its id, ok and the handler's result, and the handler ran once
  start();
  ControlClient c = connect();
  const json reply = raw(c, R"({"id": 41, "cmd": "status"})");
  EXPECT_EQ(reply["id"], 41);
  EXPECT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["result"]["state"], "running");
  ASSERT_EQ(handler_.calls().size(), 1u);
  EXPECT_EQ(handler_.calls()[0].cmd, "status");
}

TEST_F(ControlSocketTest, ListPluginsRoundTrips) {
  // GIVEN a running server WHEN list_plugins is asked THEN the handler's plugin list comes back
  start();
  ControlClient c = connect();
  const json reply = ask(c, {{"cmd", "list_plugins"}});
  ASSERT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["result"][0]["name"], "builtin");
  EXPECT_EQ(reply["result"][0]["strategies"][1], "cadence");
}

TEST_F(ControlSocketTest, LoadPassesTheFileAndReportsTheHandlersRefusal) {
  // GIVEN a running server WHEN load names a file the handler accepts, then one it refuses THEN the handler sees both names and the refusal is an error reply with its reason
  start();
  ControlClient c = connect();
  EXPECT_EQ(ask(c, {{"cmd", "load"}, {"file", "libextra.so"}})["result"]["loaded"], "libextra.so");
  const json refused = ask(c, {{"cmd", "load"}, {"file", "missing.so"}});
  EXPECT_EQ(refused["ok"], false);
  EXPECT_NE(refused["error"].get<std::string>().find("missing.so"), std::string::npos);
  const auto calls = handler_.calls();
  ASSERT_EQ(calls.size(), 2u);
  EXPECT_EQ(calls[0].name, "libextra.so");
  EXPECT_EQ(calls[1].name, "missing.so");
}

TEST_F(ControlSocketTest, LoadRefusesAPathWithoutCallingTheHandler) {
  // GIVEN a running server WHEN load names a path outside the plugin directory THEN the error says a file name is required and the handler is not called
  start();
  ControlClient c = connect();
  for (const char* file : {"../evil.so", "/tmp/evil.so", ".."}) {
    const json reply = ask(c, {{"cmd", "load"}, {"file", file}});
    EXPECT_EQ(reply["ok"], false) << file;
    EXPECT_NE(reply.value("error", "").find("file name"), std::string::npos) << file;
  }
  EXPECT_TRUE(handler_.calls().empty());
}

TEST_F(ControlSocketTest, SwitchPassesStrategyAndParameterOverrides) {
  // GIVEN a running server WHEN switch is sent with two params and then without params THEN the handler gets the strategy and exactly those params, and an unknown strategy is an error reply
  start();
  ControlClient c = connect();
  const json ok = ask(c, {{"cmd", "switch"},
                          {"strategy", "torque"},
                          {"params", {{"assist_ratio", 1.5}, {"max_torque_nm", 40}}}});
  EXPECT_EQ(ok["ok"], true);
  EXPECT_EQ(ok["result"]["generation"], 2);
  EXPECT_EQ(ask(c, {{"cmd", "switch"}, {"strategy", "cadence"}})["ok"], true);
  EXPECT_EQ(ask(c, {{"cmd", "switch"}, {"strategy", "bogus"}})["error"],
            "unknown strategy \"bogus\"");
  const auto calls = handler_.calls();
  ASSERT_EQ(calls.size(), 3u);
  EXPECT_EQ(calls[0].name, "torque");
  ASSERT_EQ(calls[0].params.size(), 2u);
  EXPECT_DOUBLE_EQ(calls[0].params.at("assist_ratio"), 1.5);
  EXPECT_DOUBLE_EQ(calls[0].params.at("max_torque_nm"), 40.0);
  EXPECT_EQ(calls[1].name, "cadence");
  EXPECT_TRUE(calls[1].params.empty());
}

TEST_F(ControlSocketTest, SetParamPassesNameAndValue) {
  // GIVEN a running server WHEN set_param assist_ratio 2.25 is sent THEN the handler gets that name and value
  start();
  ControlClient c = connect();
  EXPECT_EQ(ask(c, {{"cmd", "set_param"}, {"name", "assist_ratio"}, {"value", 2.25}})["ok"], true);
  const auto calls = handler_.calls();
  ASSERT_EQ(calls.size(), 1u);
  EXPECT_EQ(calls[0].cmd, "set_param");
  EXPECT_EQ(calls[0].name, "assist_ratio");
  EXPECT_DOUBLE_EQ(calls[0].value, 2.25);
}

TEST_F(ControlSocketTest, SetAssistLevelPassesTheLevelAndTheRefusal) {
  // GIVEN a running server WHEN level 3 then level 9 are set THEN 3 succeeds, 9 is the handler's error, both reached the handler
  start();
  ControlClient c = connect();
  EXPECT_EQ(ask(c, {{"cmd", "set_assist_level"}, {"level", 3}})["result"]["assist_level"], 3);
  const json refused = ask(c, {{"cmd", "set_assist_level"}, {"level", 9}});
  EXPECT_EQ(refused["ok"], false);
  EXPECT_EQ(refused["error"], "assist level 9 out of range [0, 5]");
  const auto calls = handler_.calls();
  ASSERT_EQ(calls.size(), 2u);
  EXPECT_EQ(calls[0].level, 3);
  EXPECT_EQ(calls[1].level, 9);
}

TEST_F(ControlSocketTest, ResetFaultAndShutdownRoundTrip) {
  // GIVEN a running server WHEN reset_fault and shutdown are sent THEN both succeed (reset_fault with a null result) and reach the handler in order
  start();
  ControlClient c = connect();
  const json reset = ask(c, {{"cmd", "reset_fault"}});
  EXPECT_EQ(reset["ok"], true);
  EXPECT_TRUE(reset.contains("result"));
  EXPECT_TRUE(reset["result"].is_null());
  EXPECT_EQ(ask(c, {{"cmd", "shutdown"}})["result"]["shutting_down"], true);
  const auto calls = handler_.calls();
  ASSERT_EQ(calls.size(), 2u);
  EXPECT_EQ(calls[0].cmd, "reset_fault");
  EXPECT_EQ(calls[1].cmd, "shutdown");
}

TEST_F(ControlSocketTest, IdIsEchoedWhateverItsType) {
  // GIVEN a running server WHEN requests carry a string id, an object id and no id THEN each reply echoes it (null when absent), errors included
  start();
  ControlClient c = connect();
  EXPECT_EQ(raw(c, R"({"id": "a-1", "cmd": "status"})")["id"], "a-1");
  EXPECT_EQ(raw(c, R"({"id": {"n": [1, 2]}, "cmd": "status"})")["id"], json({{"n", {1, 2}}}));
  const json no_id = raw(c, R"({"cmd": "status"})");
  ASSERT_TRUE(no_id.contains("id"));
  EXPECT_TRUE(no_id["id"].is_null());
  EXPECT_EQ(raw(c, R"({"id": 9, "cmd": "nope"})")["id"], 9);
}

TEST_F(ControlSocketTest, HandlerExceptionBecomesAnErrorReply) {
  // GIVEN a handler whose status throws WHEN status is asked THEN the reply is an internal error naming the exception and the next request is served
  start();
  ControlClient c = connect();
  handler_.throw_on_status = true;
  const json reply = ask(c, {{"cmd", "status"}});
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"], "internal error: boom");
  handler_.throw_on_status = false;
  EXPECT_EQ(ask(c, {{"cmd", "status"}})["ok"], true);
}

TEST_F(ControlSocketTest, PipelinedRequestsAreAnsweredInOrder) {
  // GIVEN one connection WHEN three requests arrive in a single write THEN three replies come back in request order
  start();
  ControlClient c = connect();
  c.send_raw(R"({"id": 1, "cmd": "status"})"
             "\n"
             R"({"id": 2, "cmd": "bad"})"
             "\n"
             R"({"id": 3, "cmd": "reset_fault"})"
             "\n");
  for (int id = 1; id <= 3; ++id) {
    const auto line = c.read_line(3s);
    ASSERT_TRUE(line.has_value());
    const json reply = json::parse(*line);
    EXPECT_EQ(reply["id"], id);
    EXPECT_EQ(reply["ok"], id != 2);
  }
}

TEST_F(ControlSocketTest, ShutdownHandlerMayStopTheServerFromInsideTheCall) {
  // GIVEN a handler whose shutdown() calls stop() on the server (on the server thread) WHEN shutdown is sent THEN the reply still arrives, the connection closes, the server stops and its file is removed
  start();
  handler_.on_shutdown = [this] { server_->stop(); };
  ControlClient c = connect();
  const json reply = ask(c, {{"cmd", "shutdown"}});
  EXPECT_EQ(reply["ok"], true);
  EXPECT_TRUE(closes_within(c, 3s));
  EXPECT_TRUE(eventually([&] { return !server_->running(); }));
  struct stat st {};
  EXPECT_NE(::lstat(path_.c_str(), &st), 0);
}

// ---- garbage -----------------------------------------------------------------------------

TEST_F(ControlSocketTest, MalformedRequestsGetErrorsNamingWhatIsWrong) {
  // GIVEN one connection WHEN each kind of bad request is sent THEN each gets ok:false with an error naming the problem, the handler is never called, and the connection still serves status
  start();
  ControlClient c = connect();
  const std::string deep =
      R"({"cmd": "status", "x": )" + std::string(40, '[') + std::string(40, ']') + "}";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"cmd": "status")", "malformed JSON"},
      {R"({"cmd": 'status'})", "malformed JSON"},
      {"[1, 2]", "must be a JSON object, got array"},
      {"42", "got number"},
      {R"("status")", "got string"},
      {"null", "got null"},
      {R"({"id": 1})", "missing field \"cmd\""},
      {R"({"cmd": 5})", "field \"cmd\" must be a string, got number"},
      {R"({"cmd": "fly"})", "unknown cmd \"fly\""},
      {R"({"cmd": "status", "verbose": true})", "status: unknown field \"verbose\""},
      {R"({"cmd": "load"})", "load: missing field \"file\""},
      {R"({"cmd": "load", "file": 3})", "load: field \"file\" must be a string, got number"},
      {R"({"cmd": "load", "file": ""})", "load: field \"file\" is empty"},
      {R"({"cmd": "switch"})", "switch: missing field \"strategy\""},
      {R"({"cmd": "switch", "strategy": "torque", "params": [1]})",
       "field \"params\" must be an object"},
      {R"({"cmd": "switch", "strategy": "torque", "params": {"k": "x"}})",
       "field \"params.k\" must be a number, got string"},
      {R"({"cmd": "switch", "strategy": "torque", "param": {}})",
       "switch: unknown field \"param\""},
      {R"({"cmd": "set_param", "name": "k"})", "set_param: missing field \"value\""},
      {R"({"cmd": "set_param", "name": "k", "value": true})",
       "field \"value\" must be a number, got boolean"},
      {R"({"cmd": "set_param", "name": 1, "value": 1})", "field \"name\" must be a string"},
      {R"({"cmd": "set_assist_level"})", "set_assist_level: missing field \"level\""},
      {R"({"cmd": "set_assist_level", "level": 2.5})",
       "field \"level\" must be an integer, got number"},
      {R"({"cmd": "set_assist_level", "level": "3"})",
       "field \"level\" must be an integer, got string"},
      {R"({"cmd": "set_assist_level", "level": 99999999999})", "field \"level\" must be"},
      {R"({"cmd": "subscribe", "decimate": 0})", "field \"decimate\" must be in [1, 1000000]"},
      {R"({"cmd": "subscribe", "max_rate_hz": -1})", "field \"max_rate_hz\" must be positive"},
      {deep, "nests deeper than 32"},
  };
  for (const auto& [line, expected] : cases) {
    const json reply = raw(c, line);
    ASSERT_TRUE(reply.is_object()) << line;
    EXPECT_EQ(reply["ok"], false) << line;
    const std::string error = reply.value("error", "");
    EXPECT_NE(error.find(expected), std::string::npos) << line << " -> " << error;
  }
  EXPECT_TRUE(handler_.calls().empty());
  EXPECT_EQ(ask(c, {{"cmd", "status"}})["ok"], true);
  EXPECT_EQ(server_->stats().error_replies, cases.size());
}

TEST_F(ControlSocketTest, RandomBytesGetErrorRepliesAndOtherClientsKeepBeingServed) {
  // GIVEN one client sending 64 KiB of random bytes and another client WHEN the second asks status meanwhile and the first then sends a valid request THEN every reply to garbage is an error, both status replies arrive and the server still runs
  start();
  ControlClient garbage = connect();
  ControlClient other = connect();
  std::mt19937 rng(1234);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<json> replies;
  auto drain = [&] {
    while (auto line = garbage.read_line(0ms))
      replies.push_back(json::parse(*line, nullptr, false));
  };
  for (int chunk = 0; chunk < 16; ++chunk) {
    std::string bytes(4096, '\0');
    for (char& b : bytes) b = static_cast<char>(byte(rng));
    garbage.send_raw(bytes);
    drain();
    if (chunk == 8) {
      EXPECT_EQ(ask(other, {{"cmd", "status"}})["ok"], true);
    }
  }
  garbage.send_raw("\n");  // end whatever half line the noise left
  const json after = ask(garbage, {{"cmd", "status"}});
  EXPECT_EQ(after["ok"], true);
  drain();
  EXPECT_GT(server_->stats().requests, 100u);  // ~256 newlines in 64 KiB of noise
  for (const json& r : replies) {
    if (r.is_object() && r.contains("ok") && r["id"].is_null()) {
      EXPECT_EQ(r["ok"], false) << r.dump();
    }
  }
  EXPECT_EQ(ask(other, {{"cmd", "status"}})["ok"], true);
  EXPECT_TRUE(server_->running());
}

TEST_F(ControlSocketTest, HalfLinesAreJoinedAndAnUnfinishedLineIsHarmless) {
  // GIVEN a request sent in two writes 50 ms apart, and another client that sends half a line and hangs up WHEN a third client asks status THEN the split request gets one reply and the server serves the third client
  start();
  ControlClient split = connect();
  split.send_raw(R"({"id": 7, "cm)");
  std::this_thread::sleep_for(50ms);
  EXPECT_FALSE(split.read_line(20ms).has_value());  // nothing until the line is complete
  split.send_raw(R"(d": "status"})", true);
  const auto line = split.read_line(3s);
  ASSERT_TRUE(line.has_value());
  EXPECT_EQ(json::parse(*line)["id"], 7);
  {
    ControlClient quitter = connect();
    quitter.send_raw(R"({"id": 8, "cmd": "sta)");
  }
  ControlClient third = connect();
  EXPECT_EQ(ask(third, {{"cmd", "status"}})["ok"], true);
  EXPECT_TRUE(eventually([&] { return server_->stats().clients == 2; }));
  EXPECT_EQ(handler_.calls().size(), 2u);  // the split request and the third client's
}

TEST_F(ControlSocketTest, OversizeLineGetsAnErrorAndTheConnectionIsClosedOthersUnaffected) {
  // GIVEN a 64 KiB line limit WHEN one client sends a 60 KiB request and another sends 100 KiB without a newline THEN the 60 KiB request is served, the 100 KiB one gets an error naming the limit and is disconnected, and a third client is served
  start();
  ControlClient big_ok = connect();
  const std::string pad(60 * 1024, 'p');
  EXPECT_EQ(raw(big_ok, R"({"id": ")" + pad + R"(", "cmd": "status"})")["ok"], true);

  ControlClient flood = connect();
  flood.send_raw(std::string(100 * 1024, 'x'));
  const auto line = flood.read_line(3s);
  ASSERT_TRUE(line.has_value());
  const json reply = json::parse(*line);
  EXPECT_EQ(reply["ok"], false);
  EXPECT_NE(reply["error"].get<std::string>().find("longer than 65536 bytes"), std::string::npos);
  EXPECT_TRUE(closes_within(flood, 3s));
  EXPECT_EQ(server_->stats().disconnected_oversize, 1u);

  ControlClient third = connect();
  EXPECT_EQ(ask(third, {{"cmd", "status"}})["ok"], true);
  EXPECT_EQ(ask(big_ok, {{"cmd", "status"}})["ok"], true);
}

TEST_F(ControlSocketTest, TooManyClientsAreRefusedWithAReason) {
  // GIVEN max_clients 2 and two connected clients WHEN a third connects THEN it gets an error naming the limit and is closed, and once one leaves a new client is served
  ControlSocketConfig cfg = config();
  cfg.max_clients = 2;
  start(cfg);
  auto first = std::make_unique<ControlClient>(connect());
  ControlClient second = connect();
  EXPECT_EQ(ask(*first, {{"cmd", "status"}})["ok"], true);
  EXPECT_EQ(ask(second, {{"cmd", "status"}})["ok"], true);
  ControlClient third = connect();  // the kernel accepts; the server refuses
  const auto line = third.read_line(3s);
  ASSERT_TRUE(line.has_value());
  EXPECT_NE(line->find("too many clients (at most 2)"), std::string::npos) << *line;
  EXPECT_TRUE(closes_within(third, 3s));
  EXPECT_EQ(server_->stats().refused_max_clients, 1u);
  first.reset();
  EXPECT_TRUE(eventually([&] { return server_->stats().clients == 1; }));
  ControlClient fourth = connect();
  EXPECT_EQ(ask(fourth, {{"cmd", "status"}})["ok"], true);
}

TEST_F(ControlSocketTest, ClientThatDoesNotReadItsRepliesIsDisconnected) {
  // GIVEN a 4 KiB reply queue limit WHEN a client sends 20000 requests and never reads THEN the server disconnects it (overflow counted) and another client is still served
  ControlSocketConfig cfg = config();
  cfg.max_output_bytes = 4096;
  start(cfg);
  ControlClient hog = connect();
  const std::string request = std::string(R"({"cmd": "status"})") + "\n";
  std::string batch;
  for (int i = 0; i < 100; ++i) batch += request;
  for (int i = 0; i < 200; ++i) {
    // Non-blocking: once the server stops reading us, our sends would block; stop then.
    if (::send(hog.fd(), batch.data(), batch.size(), MSG_NOSIGNAL | MSG_DONTWAIT) < 0) break;
  }
  EXPECT_TRUE(eventually([&] { return server_->stats().disconnected_overflow == 1; }));
  ControlClient other = connect();
  EXPECT_EQ(ask(other, {{"cmd", "status"}})["ok"], true);
}

// ---- telemetry ---------------------------------------------------------------------------

TEST_F(ControlSocketTest, SubscribeStreamsRecordsAndDecimates) {
  // GIVEN a client subscribed with decimate 10 WHEN 100 records (cycles 0..99) are produced THEN it receives exactly cycles 0, 10, ..., 90 with their fields and dropped 0
  start();
  ControlClient c = connect();
  const json reply = ask(c, {{"cmd", "subscribe"}, {"decimate", 10}});
  ASSERT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["result"]["decimate"], 10);
  for (std::uint64_t i = 0; i < 100; ++i) ASSERT_TRUE(ring_.push(make_record(i)));
  std::vector<std::uint64_t> cycles;
  for (int i = 0; i < 10; ++i) {
    const json m = next_telemetry(c);
    ASSERT_TRUE(m.is_object());
    cycles.push_back(m["telemetry"]["cycle"].get<std::uint64_t>());
    EXPECT_EQ(m["dropped"], 0);
    EXPECT_DOUBLE_EQ(m["telemetry"]["motor_torque_nm"].get<double>(), 21.5);
    EXPECT_EQ(m["telemetry"]["assist_level"], 2);
  }
  EXPECT_EQ(cycles, (std::vector<std::uint64_t>{0, 10, 20, 30, 40, 50, 60, 70, 80, 90}));
  EXPECT_FALSE(next_telemetry(c, 200ms).is_object());
}

TEST_F(ControlSocketTest, MaxRateLimitsByRecordTime) {
  // GIVEN a client subscribed with max_rate_hz 100 WHEN 1 kHz records (cycles 0..99, 1 ms apart) are produced THEN it receives every 10th: cycles 0, 10, ..., 90
  start();
  ControlClient c = connect();
  ASSERT_EQ(ask(c, {{"cmd", "subscribe"}, {"max_rate_hz", 100.0}})["ok"], true);
  for (std::uint64_t i = 0; i < 100; ++i) ASSERT_TRUE(ring_.push(make_record(i)));
  std::vector<std::uint64_t> cycles;
  for (int i = 0; i < 10; ++i) {
    const json m = next_telemetry(c);
    ASSERT_TRUE(m.is_object());
    cycles.push_back(m["telemetry"]["cycle"].get<std::uint64_t>());
  }
  EXPECT_EQ(cycles, (std::vector<std::uint64_t>{0, 10, 20, 30, 40, 50, 60, 70, 80, 90}));
  EXPECT_FALSE(next_telemetry(c, 200ms).is_object());
}

TEST_F(ControlSocketTest, UnsubscribeStopsTheStream) {
  // GIVEN a subscribed client that received 5 records WHEN it unsubscribes and 5 more are produced THEN the reply says subscribed false and no further record arrives
  start();
  ControlClient c = connect();
  ASSERT_EQ(ask(c, {{"cmd", "subscribe"}})["ok"], true);
  for (std::uint64_t i = 0; i < 5; ++i) ASSERT_TRUE(ring_.push(make_record(i)));
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(next_telemetry(c).is_object());
  const json reply = ask(c, {{"cmd", "unsubscribe"}});
  EXPECT_EQ(reply["result"]["subscribed"], false);
  for (std::uint64_t i = 5; i < 10; ++i) ASSERT_TRUE(ring_.push(make_record(i)));
  EXPECT_TRUE(eventually([&] { return server_->stats().telemetry_records == 10; }));
  EXPECT_FALSE(next_telemetry(c, 200ms).is_object());
}

TEST_F(ControlSocketTest, StalledSubscriberDelaysNeitherTheProducerNorOtherClients) {
  // GIVEN a subscriber that never reads and a producer pushing ~10k records/s for 1.5 s WHEN another client does status round-trips meanwhile THEN no push blocks, every round-trip stays fast, the stalled subscriber loses records (counted, reported as "dropped" once it reads) and is not disconnected
  ControlSocketConfig cfg = config();
  cfg.telemetry_output_bytes = 16 * 1024;
  start(cfg);
  ControlClient stalled = connect();
  ASSERT_EQ(ask(stalled, {{"cmd", "subscribe"}})["ok"], true);

  std::atomic<bool> stop_producer{false};
  std::atomic<std::uint64_t> pushed{0};
  std::atomic<std::int64_t> max_push_ns{0};
  std::thread producer([&] {
    std::uint64_t cycle = 0;
    while (!stop_producer.load()) {
      for (int burst = 0; burst < 10; ++burst) {
        const auto t0 = Clock::now();
        (void)ring_.push(make_record(cycle++));
        const auto ns =
            std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count();
        if (ns > max_push_ns.load()) max_push_ns.store(ns);
        pushed.fetch_add(1);
      }
      std::this_thread::sleep_for(1ms);
    }
  });

  ControlClient other = connect();
  std::chrono::nanoseconds worst{0};
  const auto phase_end = Clock::now() + 1500ms;
  int round_trips = 0;
  while (Clock::now() < phase_end) {
    const auto t0 = Clock::now();
    const json reply = ask(other, {{"cmd", "status"}});
    worst =
        std::max(worst, std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0));
    ASSERT_EQ(reply["ok"], true);
    ++round_trips;
    std::this_thread::sleep_for(10ms);
  }
  const ControlSocketStats mid = server_->stats();
  // The stalled reader has now been overrun (its socket buffer and 16 KiB queue are full):
  // start reading and look for the loss being reported while the producer keeps going.
  std::uint64_t reported_dropped = 0;
  const auto read_end = Clock::now() + 3s;
  while (Clock::now() < read_end && reported_dropped == 0) {
    const json m = next_telemetry(stalled, 500ms);
    if (m.is_object()) reported_dropped = m["dropped"].get<std::uint64_t>();
  }
  stop_producer = true;
  producer.join();

  std::printf(
      "[ stalled ] %d round-trips, worst %.3f ms; max push %.3f us; pushed %llu, "
      "server took %llu, sent %llu, dropped for the stalled client %llu\n",
      round_trips, static_cast<double>(worst.count()) * 1e-6,
      static_cast<double>(max_push_ns.load()) * 1e-3,
      static_cast<unsigned long long>(pushed.load()),
      static_cast<unsigned long long>(mid.telemetry_records),
      static_cast<unsigned long long>(mid.telemetry_sent),
      static_cast<unsigned long long>(mid.telemetry_dropped));
  EXPECT_GT(round_trips, 20);
  // Generous bounds for a loaded 2-core sanitizer build; a server that blocked on the stalled
  // client would never answer at all.
  EXPECT_LT(worst, 500ms);
  EXPECT_LT(max_push_ns.load(), std::chrono::nanoseconds(50ms).count());
  EXPECT_GT(mid.telemetry_dropped, 0u);
  EXPECT_GT(reported_dropped, 0u);
  EXPECT_EQ(server_->stats().disconnected_overflow, 0u);
  // The server kept draining the producer's ring while the subscriber stalled.
  EXPECT_GT(mid.telemetry_records, pushed.load() / 4);
}

TEST_F(ControlSocketTest, SubscribeWithoutTelemetrySourceIsAnError) {
  // GIVEN a server started without a telemetry source WHEN a client subscribes THEN the reply is an error saying so
  server_ = std::make_unique<ControlSocketServer>(handler_, config(), nullptr);
  server_->start();
  ControlClient c = connect();
  const json reply = ask(c, {{"cmd", "subscribe"}});
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"], "subscribe: no telemetry source");
}

// ---- the socket file ---------------------------------------------------------------------

TEST_F(ControlSocketTest, SocketFileIsASocketWithMode0660) {
  // GIVEN a started server WHEN its path is stat'ed THEN it is a socket with mode 0660
  start();
  struct stat st {};
  ASSERT_EQ(::lstat(path_.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u);
}

TEST_F(ControlSocketTest, StaleSocketFileIsReplaced) {
  // GIVEN a socket file left by a dead process (bound, closed, never unlinked) WHEN the server starts on that path THEN it starts and serves
  {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path_.c_str(), sizeof(addr.sun_path) - 1);
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    ::close(fd);
  }
  struct stat st {};
  ASSERT_EQ(::lstat(path_.c_str(), &st), 0);
  ASSERT_TRUE(S_ISSOCK(st.st_mode));
  ASSERT_NO_THROW(start());
  ControlClient c = connect();
  EXPECT_EQ(ask(c, {{"cmd", "status"}})["ok"], true);
}

TEST_F(ControlSocketTest, PathThatIsNotASocketIsRefusedAndLeftAlone) {
  // GIVEN a regular file at the socket path WHEN the server starts THEN start throws naming the problem and the file keeps its content
  { std::ofstream(path_) << "precious"; }
  ControlSocketServer server(handler_, config(), &source_);
  try {
    server.start();
    FAIL() << "start() accepted a regular file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is not a socket"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(server.running());
  std::ifstream in(path_);
  std::string content;
  in >> content;
  EXPECT_EQ(content, "precious");
}

TEST_F(ControlSocketTest, LiveSocketIsNotTakenOver) {
  // GIVEN a running server WHEN a second server starts on the same path THEN it throws "in use" and the first keeps serving
  start();
  ControlSocketServer second(handler_, config(), nullptr);
  try {
    second.start();
    FAIL() << "second server started on a live socket";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("in use"), std::string::npos) << e.what();
  }
  ControlClient c = connect();
  EXPECT_EQ(ask(c, {{"cmd", "status"}})["ok"], true);
}

TEST_F(ControlSocketTest, StopClosesClientsAndRemovesTheSocketFile) {
  // GIVEN a running server with a connected client WHEN it stops THEN the client sees end of stream, running() is false and the socket file is gone
  start();
  ControlClient c = connect();
  EXPECT_EQ(ask(c, {{"cmd", "status"}})["ok"], true);
  server_->stop();
  EXPECT_FALSE(server_->running());
  EXPECT_TRUE(closes_within(c, 2s));
  struct stat st {};
  EXPECT_NE(::lstat(path_.c_str(), &st), 0);
  EXPECT_THROW(ControlClient{path_}, ControlClientError);
}

// ---- assistctl ---------------------------------------------------------------------------

TEST_F(ControlSocketTest, AssistctlStatusPrintsTheResultForHumans) {
  // GIVEN a running server WHEN `assistctl status` runs THEN it exits 0 and prints the result as key: value lines
  start();
  const ProgramResult r = assistctl(socket_arg() + " status");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("state: running"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("assist_level: 2"), std::string::npos) << r.out;
}

TEST_F(ControlSocketTest, AssistctlJsonPrintsTheRawReply) {
  // GIVEN a running server WHEN `assistctl --json status` runs THEN stdout is the reply line, valid JSON with ok and the result
  start();
  const ProgramResult r = assistctl("--json " + socket_arg() + " status");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json reply = json::parse(r.out, nullptr, false);
  ASSERT_TRUE(reply.is_object()) << r.out;
  EXPECT_EQ(reply["ok"], true);
  EXPECT_EQ(reply["result"]["strategy"], "torque");
}

TEST_F(ControlSocketTest, AssistctlCommandsReachTheHandlerWithTheirArguments) {
  // GIVEN a running server WHEN plugins, load, switch with two --param, set, level, reset-fault and shutdown run THEN each exits 0 and the handler sees each command with its arguments
  start();
  for (const std::string args : {"plugins", "load libextra.so",
                                 "switch torque --param assist_ratio=1.5 --param max_torque_nm=40",
                                 "set assist_ratio 2.5", "level 4", "reset-fault", "shutdown"}) {
    const ProgramResult r = assistctl(socket_arg() + " " + args);
    EXPECT_EQ(r.exit_code, 0) << args << ": " << r.err;
  }
  const auto calls = handler_.calls();
  ASSERT_EQ(calls.size(), 7u);
  EXPECT_EQ(calls[0].cmd, "list_plugins");
  EXPECT_EQ(calls[1].name, "libextra.so");
  EXPECT_EQ(calls[2].name, "torque");
  ASSERT_EQ(calls[2].params.size(), 2u);
  EXPECT_DOUBLE_EQ(calls[2].params.at("assist_ratio"), 1.5);
  EXPECT_DOUBLE_EQ(calls[2].params.at("max_torque_nm"), 40.0);
  EXPECT_EQ(calls[3].name, "assist_ratio");
  EXPECT_DOUBLE_EQ(calls[3].value, 2.5);
  EXPECT_EQ(calls[4].level, 4);
  EXPECT_EQ(calls[5].cmd, "reset_fault");
  EXPECT_EQ(calls[6].cmd, "shutdown");
}

TEST_F(ControlSocketTest, AssistctlReportsADaemonErrorWithExitStatus1) {
  // GIVEN a handler that refuses level 9 WHEN `assistctl level 9` runs THEN it exits 1 and stderr carries the daemon's reason
  start();
  const ProgramResult r = assistctl(socket_arg() + " level 9");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("out of range [0, 5]"), std::string::npos) << r.err;
}

TEST_F(ControlSocketTest, AssistctlWithoutDaemonSaysSoWithExitStatus3) {
  // GIVEN no server at the path WHEN `assistctl status` runs THEN it exits 3 and says the daemon may not be running
  const ProgramResult r = assistctl(socket_arg() + " status");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("is assistd running?"), std::string::npos) << r.err;
}

TEST_F(ControlSocketTest, AssistctlUsageErrorsExitWith2) {
  // GIVEN a running server WHEN assistctl gets a malformed --param, a missing argument or no subcommand THEN it exits 2 without calling the handler
  start();
  for (const std::string args : {"switch torque --param assist_ratio",
                                 "switch torque --param k=abc", "level", "level two", ""}) {
    const ProgramResult r = assistctl(socket_arg() + " " + args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.out << r.err;
  }
  EXPECT_TRUE(handler_.calls().empty());
}

TEST_F(ControlSocketTest, AssistctlHelpExistsForEverySubcommand) {
  // GIVEN the assistctl program WHEN `<subcommand> --help` runs for each THEN it exits 0 and the usage names the subcommand
  for (const std::string sub : {"status", "plugins", "load", "switch", "set", "level",
                                "reset-fault", "watch", "shutdown"}) {
    const ProgramResult r = assistctl(sub + " --help");
    EXPECT_EQ(r.exit_code, 0) << sub;
    EXPECT_NE(r.out.find(sub), std::string::npos) << sub << ": " << r.out;
  }
}

TEST_F(ControlSocketTest, AssistctlWatchPrintsTheRequestedNumberOfRecords) {
  // GIVEN a producer pushing 1 kHz records WHEN `assistctl --json watch --count 3` runs THEN it exits 0 after printing exactly three telemetry lines
  start();
  std::atomic<bool> stop{false};
  std::thread producer([&] {
    for (std::uint64_t cycle = 0; !stop.load(); ++cycle) {
      (void)ring_.push(make_record(cycle));
      std::this_thread::sleep_for(1ms);
    }
  });
  const ProgramResult r = assistctl("--json " + socket_arg() + " watch --count 3");
  stop = true;
  producer.join();
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::istringstream lines(r.out);
  std::string line;
  int telemetry_lines = 0;
  while (std::getline(lines, line)) {
    const json m = json::parse(line, nullptr, false);
    EXPECT_TRUE(m.is_object() && m.contains("telemetry")) << line;
    ++telemetry_lines;
  }
  EXPECT_EQ(telemetry_lines, 3);
}

TEST(TelemetryJsonTest, CvtRecordsCarryTheirOwnFieldsAndTorqueRecordsDoNot) {
  // GIVEN a torque record and a CVT record with distinct values WHEN serialised for subscribe THEN both name their drivetrain, only the CVT one has a cvt object, and every CVT field carries its own value
  TelemetryRecord torque;
  torque.motor_torque_nm = 12.5;
  const nlohmann::json t = telemetry_to_json(torque);
  EXPECT_EQ(t.at("drivetrain"), "torque");
  EXPECT_FALSE(t.contains("cvt"));
  EXPECT_DOUBLE_EQ(t.at("motor_torque_nm").get<double>(), 12.5);

  TelemetryRecord r;
  r.cvt = true;
  r.cvt_mg1_speed_target_rad_s = 101.0;
  r.cvt_mg1_speed_requested_rad_s = 102.0;
  r.cvt_mg2_torque_nm = 3.0;
  r.cvt_mg2_torque_requested_nm = 4.0;
  r.est_cyclist_torque_nm = 5.0;
  r.est_bike_speed_mps = 6.0;
  r.est_gradient_rad = 0.07;
  r.est_mode = 2;
  r.est_valid = true;
  r.est_fault_bits = 9u;
  r.cvt_limiter_faults = 10u;
  const nlohmann::json j = telemetry_to_json(r);
  EXPECT_EQ(j.at("drivetrain"), "cvt");
  const nlohmann::json& c = j.at("cvt");
  EXPECT_DOUBLE_EQ(c.at("mg1_speed_target_rad_s").get<double>(), 101.0);
  EXPECT_DOUBLE_EQ(c.at("mg1_speed_requested_rad_s").get<double>(), 102.0);
  EXPECT_DOUBLE_EQ(c.at("mg2_torque_nm").get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(c.at("mg2_torque_requested_nm").get<double>(), 4.0);
  EXPECT_DOUBLE_EQ(c.at("est_cyclist_torque_nm").get<double>(), 5.0);
  EXPECT_DOUBLE_EQ(c.at("est_bike_speed_mps").get<double>(), 6.0);
  EXPECT_DOUBLE_EQ(c.at("est_gradient_rad").get<double>(), 0.07);
  EXPECT_EQ(c.at("est_mode").get<int>(), 2);
  EXPECT_TRUE(c.at("est_valid").get<bool>());
  EXPECT_EQ(c.at("est_fault_bits").get<std::uint32_t>(), 9u);
  EXPECT_EQ(c.at("limiter_faults").get<std::uint32_t>(), 10u);
}

}  // namespace
}  // namespace ebike::assistd
