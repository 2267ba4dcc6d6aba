#include "ebike/assistd/telemetry_hub.hpp"

#include <pthread.h>

#include <cerrno>
#include <cinttypes>
#include <cstring>
#include <stdexcept>

#include "ebike/law/conditioning.hpp"

namespace ebike::assistd {

TelemetrySubscription::TelemetrySubscription(std::size_t capacity, std::uint32_t every_nth)
    : buffer_(capacity == 0 ? 1 : capacity), every_nth_(every_nth == 0 ? 1 : every_nth) {}

void TelemetrySubscription::offer(const TelemetryRecord& record) {
  {
    std::lock_guard lock(mutex_);
    if (seen_++ % every_nth_ != 0) return;
    if (size_ == buffer_.size()) {
      ++dropped_;
      return;
    }
    buffer_[head_] = record;
    head_ = (head_ + 1) % buffer_.size();
    ++size_;
    ++delivered_;
  }
  ready_.notify_one();
}

void TelemetrySubscription::close() {
  closed_.store(true, std::memory_order_release);
  ready_.notify_all();
}

std::size_t TelemetrySubscription::poll(std::vector<TelemetryRecord>& out,
                                        std::size_t max_records) {
  std::lock_guard lock(mutex_);
  const std::size_t n = std::min(size_, max_records);
  std::size_t tail = (head_ + buffer_.size() - size_) % buffer_.size();
  for (std::size_t i = 0; i < n; ++i) {
    out.push_back(buffer_[tail]);
    tail = (tail + 1) % buffer_.size();
  }
  size_ -= n;
  return n;
}

bool TelemetrySubscription::pop(TelemetryRecord& out) {
  std::lock_guard lock(mutex_);
  if (size_ == 0) return false;
  out = buffer_[(head_ + buffer_.size() - size_) % buffer_.size()];
  --size_;
  return true;
}

bool TelemetrySubscription::wait(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  return ready_.wait_for(lock, timeout, [&] { return size_ > 0 || closed(); }) && size_ > 0;
}

std::uint64_t TelemetrySubscription::dropped() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

std::uint64_t TelemetrySubscription::delivered() const {
  std::lock_guard lock(mutex_);
  return delivered_;
}

TelemetryHub::TelemetryHub(SpscRing<TelemetryRecord>& ring, const std::filesystem::path& csv_path,
                           std::chrono::milliseconds drain_period)
    : ring_(ring), drain_period_(drain_period) {
  if (!csv_path.empty()) {
    csv_ = std::fopen(csv_path.c_str(), "w");
    if (csv_ == nullptr)
      throw std::runtime_error("telemetry.csv: cannot create " + csv_path.string() + ": " +
                               std::strerror(errno));
    std::fputs(
        "cycle,time_us,wake_latency_ns,pedal_torque_nm,cadence_rad_s,wheel_speed_mps,strategy_"
        "torque_nm,"
        "motor_torque_nm,fault_bits,strategy_generation,limiter_state,assist_level,conditioning_"
        "faults",
        csv_);
    // One occurrence counter per conditioning fault code, named after it.
    for (const law::FaultSpec& f : law::kFaultTable)
      std::fprintf(csv_, ",count_%.*s", static_cast<int>(f.name.size()), f.name.data());
    // The CVT drivetrain's columns (zero on the torque drivetrain), after every torque column
    // so that readers of the columns above by position are unaffected.
    std::fputs(
        ",cvt_mg1_speed_target_rad_s,cvt_mg1_speed_requested_rad_s,cvt_mg2_torque_nm,"
        "cvt_mg2_torque_requested_nm,est_cyclist_torque_nm,est_bike_speed_mps,est_gradient_rad,"
        "est_mode,est_valid,est_faults,cvt_limiter_faults,cvt_mg1_torque_cap_nm,"
        "cvt_mg1_torque_cap_state",
        csv_);
    std::fputc('\n', csv_);
  }
}

TelemetryHub::~TelemetryHub() {
  stop();
  if (csv_ != nullptr) std::fclose(csv_);
}

void TelemetryHub::start() {
  if (thread_.joinable()) return;
  stop_.store(false);
  thread_ = std::thread([this] { run(); });
}

void TelemetryHub::stop() {
  if (thread_.joinable()) {
    stop_.store(true);
    thread_.join();
  }
  drain_once();
  if (csv_ != nullptr) std::fflush(csv_);
  std::lock_guard lock(subscribers_mutex_);
  for (auto& s : subscribers_) s->close();
}

void TelemetryHub::run() {
  pthread_setname_np(pthread_self(), "assistd-telem");
  while (!stop_.load()) {
    drain_once();
    std::this_thread::sleep_for(drain_period_);
  }
}

void TelemetryHub::drain_once() {
  // Batches: take the subscriber list once per batch, not once per record.
  TelemetryRecord batch[256];
  while (true) {
    std::size_t n = 0;
    while (n < std::size(batch) && ring_.pop(batch[n])) ++n;
    if (n == 0) break;
    {
      std::lock_guard lock(subscribers_mutex_);
      for (auto& s : subscribers_)
        for (std::size_t i = 0; i < n; ++i) s->offer(batch[i]);
    }
    if (csv_ != nullptr)
      for (std::size_t i = 0; i < n; ++i) write_csv(batch[i]);
    records_.fetch_add(n);
    last_cycle_.store(batch[n - 1].cycle);
  }
}

void TelemetryHub::write_csv(const TelemetryRecord& r) {
  std::fprintf(csv_,
               "%" PRIu64 ",%" PRIu64 ",%" PRId64 ",%.6f,%.6f,%.6f,%.6f,%.6f,0x%08" PRIx32
               ",%" PRIu32 ",%u,%u,0x%08" PRIx32,
               r.cycle, r.time_us, r.wake_latency_ns, r.pedal_torque_nm, r.cadence_rad_s,
               r.wheel_speed_mps, r.strategy_torque_nm, r.motor_torque_nm, r.fault_bits,
               r.strategy_generation, static_cast<unsigned>(r.limiter_state),
               static_cast<unsigned>(r.assist_level), r.conditioning_faults);
  for (const std::uint16_t n : r.conditioning_fault_counts)
    std::fprintf(csv_, ",%u", static_cast<unsigned>(n));
  std::fprintf(csv_, ",%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%u,%u,0x%08" PRIx32 ",0x%08" PRIx32,
               r.cvt_mg1_speed_target_rad_s, r.cvt_mg1_speed_requested_rad_s, r.cvt_mg2_torque_nm,
               r.cvt_mg2_torque_requested_nm, r.est_cyclist_torque_nm, r.est_bike_speed_mps,
               r.est_gradient_rad, static_cast<unsigned>(r.est_mode), r.est_valid ? 1u : 0u,
               r.est_fault_bits, r.cvt_limiter_faults);
  // Appended after every older column (readers by position keep working); the state as its
  // Mg1CapState code (telemetry.hpp, docs/daemon.md).
  std::fprintf(csv_, ",%.6f,%u", r.cvt_mg1_torque_cap_nm,
               static_cast<unsigned>(r.cvt_mg1_torque_cap_state));
  std::fputc('\n', csv_);
  csv_rows_.fetch_add(1, std::memory_order_relaxed);
}

TelemetrySubscriptionHandle TelemetryHub::subscribe(std::size_t capacity, std::uint32_t every_nth) {
  auto s = std::make_shared<TelemetrySubscription>(capacity, every_nth);
  std::lock_guard lock(subscribers_mutex_);
  subscribers_.push_back(s);
  return s;
}

void TelemetryHub::unsubscribe(const TelemetrySubscriptionHandle& subscription) {
  if (!subscription) return;
  std::lock_guard lock(subscribers_mutex_);
  for (auto it = subscribers_.begin(); it != subscribers_.end(); ++it) {
    if (*it == subscription) {
      past_subscriber_dropped_ += subscription->dropped();
      subscription->close();
      subscribers_.erase(it);
      return;
    }
  }
}

TelemetryHubStats TelemetryHub::stats() const {
  TelemetryHubStats s;
  s.records = records_.load();
  s.ring_dropped = ring_.dropped();
  s.csv_rows = csv_rows_.load();
  s.last_cycle = last_cycle_.load();
  std::lock_guard lock(subscribers_mutex_);
  s.subscribers = subscribers_.size();
  s.subscriber_dropped = past_subscriber_dropped_;
  for (const auto& sub : subscribers_) s.subscriber_dropped += sub->dropped();
  return s;
}

std::uint64_t TelemetryHub::dropped() const {
  const TelemetryHubStats s = stats();
  return s.ring_dropped + s.subscriber_dropped;
}

}  // namespace ebike::assistd
