// What the control socket (and anything else on the management side) can ask of the daemon.
// The socket server parses and validates the line-delimited JSON protocol
// (docs/control-protocol.md) and calls these; the daemon implements them. None of them runs
// on the control thread, and none may block on it: a request the loop must act on is handed
// over through the loop's lock-free mailboxes and answered once the loop has taken it (or
// with a timeout error).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ebike/assistd/telemetry.hpp"

namespace ebike::assistd {

struct ControlReply {
  bool ok = true;
  std::string error;      // when !ok: what was wrong, naming the field or value
  nlohmann::json result;  // when ok: the command's result (may be null)

  static ControlReply success(nlohmann::json r = nullptr) { return {true, {}, std::move(r)}; }
  static ControlReply failure(std::string e) { return {false, std::move(e), nullptr}; }
};

class ControlHandler {
 public:
  virtual ~ControlHandler() = default;
  ControlHandler() = default;
  ControlHandler(const ControlHandler&) = delete;
  ControlHandler& operator=(const ControlHandler&) = delete;

  virtual ControlReply status() = 0;
  virtual ControlReply list_plugins() = 0;
  // Load a plugin library from the plugin directory (file name).
  virtual ControlReply load_plugin(const std::string& file) = 0;
  // Create an instance of `strategy` (with parameter overrides) off the loop thread and hot-swap
  // to it at the next cycle boundary.
  virtual ControlReply switch_strategy(
      const std::string& strategy, const std::map<std::string, double, std::less<>>& params) = 0;
  // Change one parameter of the running strategy (a new instance, swapped in bumplessly).
  virtual ControlReply set_param(const std::string& name, double value) = 0;
  virtual ControlReply set_assist_level(int level) = 0;
  virtual ControlReply reset_fault() = 0;
  virtual ControlReply shutdown() = 0;
};

}  // namespace ebike::assistd
