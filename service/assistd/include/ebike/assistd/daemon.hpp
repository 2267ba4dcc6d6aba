// The daemon: plugin host + backend + control loop + telemetry hub, and the ControlHandler the
// control socket calls.
//
// Conventions
// - Threads: the loop thread (ControlLoop), the telemetry hub thread, the management thread
//   (run(): retired-strategy collection, systemd watchdog, STATUS= lines, the duration timer)
//   and the callers of the ControlHandler methods (the socket server's threads). Handler
//   methods may block their caller (a plugin's create() can take seconds) but never the loop:
//   they talk to it through its mailboxes and wait for its acknowledgement with a timeout.
// - One strategy change at a time (switch_mutex_); status and collection of retired instances
//   are serialised by state_mutex_ so that a strategy is never destroyed while status reads it.
// - Replies: JSON objects with units in the key names (docs/daemon.md lists them).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

#include "ebike/assistd/backend.hpp"
#include "ebike/assistd/config.hpp"
#include "ebike/assistd/control.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/telemetry_hub.hpp"
#include "ebike/pluginhost/plugin_host.hpp"

namespace ebike::assistd {

// Names of the set bits of a TelemetryRecord::fault_bits word ("brake", "deadline_fault" …).
[[nodiscard]] std::vector<std::string> fault_names(std::uint32_t fault_bits);

class Daemon final : public ControlHandler {
 public:
  explicit Daemon(DaemonConfig config);
  ~Daemon() override;

  // Loads the plugins, creates the strategy and the fallback, opens the backend, starts the
  // loop and the telemetry hub. Returns an error message (naming the key or file) or "".
  std::string start();
  // Management loop: returns when shutdown() is called, request_stop() is signalled or
  // daemon.duration_s has passed; then stops everything. Returns the process exit code.
  int run();
  // Async-signal-safe: asks run() to return.
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_relaxed); }

  // ControlHandler (any management thread).
  ControlReply status() override;
  ControlReply list_plugins() override;
  ControlReply load_plugin(const std::string& file) override;
  ControlReply switch_strategy(const std::string& strategy,
                               const std::map<std::string, double, std::less<>>& params) override;
  ControlReply set_param(const std::string& name, double value) override;
  ControlReply set_assist_level(int level) override;
  ControlReply reset_fault() override;
  ControlReply shutdown() override;

  // For the control socket's `subscribe` and for tests. Valid after start().
  [[nodiscard]] TelemetryHub& telemetry() { return *hub_; }
  [[nodiscard]] ControlLoop& loop() { return *loop_; }
  [[nodiscard]] pluginhost::PluginHost& plugins() { return *host_; }
  [[nodiscard]] Backend& backend() { return *backend_; }
  [[nodiscard]] const DaemonConfig& config() const noexcept { return config_; }
  [[nodiscard]] bool stop_requested() const noexcept {
    return stop_requested_.load(std::memory_order_relaxed);
  }

  // One management pass (what run() does every few ms): collect retired strategies, record
  // swap events. Public for tests that drive the daemon without run().
  void service();

 private:
  ControlReply do_switch(const std::string& strategy,
                         const std::map<std::string, double, std::less<>>& params);
  void drain_swap_events();  // caller holds state_mutex_
  [[nodiscard]] std::string status_line();

  DaemonConfig config_;
  std::unique_ptr<pluginhost::PluginHost> host_;
  std::unique_ptr<Backend> backend_;
  std::unique_ptr<ControlLoop> loop_;
  std::unique_ptr<TelemetryHub> hub_;
  std::mutex switch_mutex_;
  std::mutex state_mutex_;
  std::deque<SwapEvent> swap_history_;      // the last kSwapHistory swaps, under state_mutex_
  std::uint64_t requested_swaps_seen_ = 0;  // kRequest events drained, under state_mutex_
  std::atomic<bool> stop_requested_{false};
  std::chrono::steady_clock::time_point started_at_{};
  bool started_ = false;
};

}  // namespace ebike::assistd
