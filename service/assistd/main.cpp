// assistd: the e-bike assist daemon. Reads the configuration (TOML, then command-line flags on
// top), starts the control loop, the telemetry hub and the control socket, and runs until
// SIGTERM/SIGINT, a `shutdown` request or --duration-s.
//
// Exit codes: 0 clean stop; 2 bad command line or configuration; 1 start-up failure.
#include <pthread.h>

#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "ebike/assistd/config.hpp"
#include "ebike/assistd/daemon.hpp"
#include "ebike/assistd/notify.hpp"

#if defined(EBIKE_HAVE_CONTROL_SOCKET)
#include "ebike/assistd/control_socket.hpp"
#endif

namespace {

ebike::assistd::Daemon* g_daemon = nullptr;

extern "C" void on_signal(int) {
  if (g_daemon != nullptr) g_daemon->request_stop();
}

#if defined(EBIKE_HAVE_CONTROL_SOCKET)
// The socket server polls one record at a time; it reads a hub subscription so that the CSV
// log and other subscribers see the same stream.
class HubTelemetrySource final : public ebike::assistd::TelemetrySource {
 public:
  HubTelemetrySource(ebike::assistd::TelemetryHub& hub, std::size_t capacity)
      : hub_(hub), subscription_(hub.subscribe(capacity)) {}
  ~HubTelemetrySource() override { hub_.unsubscribe(subscription_); }
  std::optional<ebike::assistd::TelemetryRecord> poll() override {
    ebike::assistd::TelemetryRecord r;
    if (subscription_->pop(r)) return r;
    return std::nullopt;
  }
  [[nodiscard]] std::uint64_t upstream_dropped() const override {
    return hub_.stats().ring_dropped + subscription_->dropped();
  }

 private:
  ebike::assistd::TelemetryHub& hub_;
  ebike::assistd::TelemetrySubscriptionHandle subscription_;
};
#endif

}  // namespace

int main(int argc, char** argv) {
  using namespace ebike::assistd;
  CLI::App app{"assistd: e-bike assist daemon (control loop, strategy plugins, control socket)"};
  std::string config_path;
  std::string plugin_dir;
  std::string strategy;
  std::string numeric;
  std::string backend;
  std::uint32_t period_us = 0;
  std::string socket_path;
  double duration_s = -1.0;
  std::string telemetry_csv;
  bool no_realtime = false;
  app.add_option("--config,-c", config_path, "TOML configuration file (docs/daemon.md)")
      ->check(CLI::ExistingFile);
  app.add_option("--plugin-dir", plugin_dir, "directory the strategy plugins load from");
  app.add_option("--strategy", strategy, "start-up strategy (plugin name)");
  app.add_option("--numeric", numeric, "numerics: float | fixed")
      ->check(CLI::IsMember({"float", "fixed"}));
  app.add_option("--backend", backend, "backend: sim | replay | link | cvt_sim (the CVT bike)");
  app.add_option("--period-us", period_us, "control period in microseconds")
      ->check(CLI::Range(100u, 50000u));
  app.add_option("--socket", socket_path, "control socket path");
  app.add_option("--duration-s", duration_s, "run this long, then exit (0 = until stopped)")
      ->check(CLI::Range(0.0, 1e9));
  app.add_option("--telemetry-csv", telemetry_csv, "write every telemetry record to this CSV file");
  app.add_flag("--no-realtime", no_realtime, "do not try SCHED_FIFO or mlockall (development)");
  CLI11_PARSE(app, argc, argv);

  DaemonConfig config;
  if (!config_path.empty()) {
    ConfigResult loaded = load_config_file(config_path);
    if (auto* error = std::get_if<ConfigError>(&loaded)) {
      std::fprintf(stderr, "assistd: %s\n", error->to_string().c_str());
      return 2;
    }
    config = std::get<DaemonConfig>(std::move(loaded));
  }
  if (!plugin_dir.empty()) config.plugin_dir = plugin_dir;
  if (!strategy.empty()) config.strategy = strategy;
  if (!numeric.empty()) config.loop.numeric = *parse_numeric(numeric);
  if (!backend.empty()) config.backend.kind = backend;
  if (period_us != 0) config.loop.period_us = period_us;
  if (!socket_path.empty()) config.socket = socket_path;
  if (duration_s >= 0.0) config.duration_s = duration_s;
  if (!telemetry_csv.empty()) config.telemetry_csv = telemetry_csv;
  if (no_realtime) {
    config.loop.sched_fifo = false;
    config.loop.lock_memory = false;
  }
  if (const std::string error = validate(config); !error.empty()) {
    std::fprintf(stderr, "assistd: %s\n", error.c_str());
    return 2;
  }

  // Every thread of the daemon (loop, telemetry hub, socket server) gets a 512 KiB stack
  // instead of the 8 MiB default: under mlockall each default stack would be 8 MiB resident
  // (24 MiB of 38 MiB measured, docs/benchmarks.md). None of them recurses deeply.
  {
    pthread_attr_t attr;
    if (pthread_attr_init(&attr) == 0) {
      if (pthread_attr_setstacksize(&attr, 512 * 1024) == 0)
        static_cast<void>(pthread_setattr_default_np(&attr));
      pthread_attr_destroy(&attr);
    }
  }

  Daemon daemon(config);
  if (const std::string error = daemon.start(); !error.empty()) {
    std::fprintf(stderr, "assistd: cannot start: %s\n", error.c_str());
    return 1;
  }
  g_daemon = &daemon;
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);

#if defined(EBIKE_HAVE_CONTROL_SOCKET)
  HubTelemetrySource telemetry(daemon.telemetry(), config.subscriber_capacity);
  ControlSocketConfig socket_config;
  socket_config.path = config.socket.string();
  socket_config.log = [](std::string_view line) {
    std::fprintf(stderr, "assistd: socket: %.*s\n", static_cast<int>(line.size()), line.data());
  };
  std::unique_ptr<ControlSocketServer> server;
  try {
    server = std::make_unique<ControlSocketServer>(daemon, socket_config, &telemetry);
    server->start();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "assistd: cannot start the control socket %s: %s\n",
                 socket_config.path.c_str(), e.what());
    return 1;
  }
  std::fprintf(stderr, "assistd: control socket %s\n", socket_config.path.c_str());
#else
  std::fprintf(stderr,
               "assistd: built without the control socket (ebike_control_socket missing)\n");
#endif

  std::fprintf(stderr, "assistd: running %s (%s) on the %s backend at %u us\n",
               config.strategy.c_str(), std::string(to_string(config.loop.numeric)).c_str(),
               config.backend.kind.c_str(), config.loop.period_us);
  const int rc = daemon.run();
#if defined(EBIKE_HAVE_CONTROL_SOCKET)
  server->stop();
#endif
  g_daemon = nullptr;
  return rc;
}
