#include "ebike/assistd/notify.hpp"

#if defined(EBIKE_HAVE_SYSTEMD)
#include <systemd/sd-daemon.h>
#endif

namespace ebike::assistd::notify {

#if defined(EBIKE_HAVE_SYSTEMD)
void ready(const std::string& status) { sd_notify(0, ("READY=1\nSTATUS=" + status).c_str()); }
void status(const std::string& status) { sd_notify(0, ("STATUS=" + status).c_str()); }
void watchdog() { sd_notify(0, "WATCHDOG=1"); }
void stopping() { sd_notify(0, "STOPPING=1"); }
std::chrono::microseconds watchdog_interval() {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) return std::chrono::microseconds(usec);
  return std::chrono::microseconds(0);
}
bool available() noexcept { return true; }
#else
void ready(const std::string&) {}
void status(const std::string&) {}
void watchdog() {}
void stopping() {}
std::chrono::microseconds watchdog_interval() { return std::chrono::microseconds(0); }
bool available() noexcept { return false; }
#endif

}  // namespace ebike::assistd::notify
