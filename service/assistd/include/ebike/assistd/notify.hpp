// systemd notification (sd_notify): READY=1, WATCHDOG=1, STATUS=…, STOPPING=1.
//
// Conventions
// - Management thread only. A no-op when the daemon does not run under systemd (no
//   NOTIFY_SOCKET) or was built without libsystemd.
#pragma once

#include <chrono>
#include <string>

namespace ebike::assistd::notify {

void ready(const std::string& status);
void status(const std::string& status);
void watchdog();
void stopping();
// The watchdog period systemd expects pings within (WatchdogSec=); zero when disabled.
[[nodiscard]] std::chrono::microseconds watchdog_interval();
[[nodiscard]] bool available() noexcept;

}  // namespace ebike::assistd::notify
