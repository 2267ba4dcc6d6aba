// The telemetry hub: one management thread that drains the control loop's SpscRing and fans
// the records out to subscribers (the control socket's `subscribe` streams) and an optional
// CSV log, never blocking the loop.
//
// Conventions
// - The loop's ring has one consumer: the hub thread. Subscribers get their own bounded queue;
//   a full queue drops the record and counts it (subscription dropped()), it never waits.
// - Subscriptions are thread-safe (a mutex per queue, taken by the hub and the one reader);
//   none of this runs on the control thread.
// - CSV columns (header line first): cycle,time_us,wake_latency_ns,pedal_torque_nm,
//   cadence_rad_s,wheel_speed_mps,strategy_torque_nm,motor_torque_nm,fault_bits,
//   strategy_generation,limiter_state,assist_level,conditioning_faults, then one
//   count_<fault name> column per law::FaultCode in code order (occurrences since start)
//   (units in the names; fault_bits and conditioning_faults in hex).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "ebike/assistd/telemetry.hpp"

namespace ebike::assistd {

class TelemetrySubscription {
 public:
  TelemetrySubscription(std::size_t capacity, std::uint32_t every_nth);

  // Reader side. Moves up to max_records queued records to the end of out; returns how many.
  std::size_t poll(std::vector<TelemetryRecord>& out, std::size_t max_records = SIZE_MAX);
  // Reader side: the oldest queued record, if any.
  bool pop(TelemetryRecord& out);
  // Waits until at least one record is queued (or the timeout passes, or the hub stopped).
  bool wait(std::chrono::milliseconds timeout);
  [[nodiscard]] std::uint64_t dropped() const;    // records this subscriber had no room for
  [[nodiscard]] std::uint64_t delivered() const;  // records queued for it so far
  [[nodiscard]] std::size_t capacity() const noexcept { return buffer_.size(); }
  [[nodiscard]] std::uint32_t every_nth() const noexcept { return every_nth_; }
  // True once the hub has dropped the subscription (unsubscribed or stopped).
  [[nodiscard]] bool closed() const noexcept { return closed_.load(std::memory_order_acquire); }

 private:
  friend class TelemetryHub;
  void offer(const TelemetryRecord& record);  // hub thread
  void close();

  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::vector<TelemetryRecord> buffer_;  // fixed-size ring
  std::size_t head_ = 0;                 // next write
  std::size_t size_ = 0;
  std::uint32_t every_nth_;
  std::uint64_t seen_ = 0;
  std::uint64_t dropped_ = 0;
  std::uint64_t delivered_ = 0;
  std::atomic<bool> closed_{false};
};

using TelemetrySubscriptionHandle = std::shared_ptr<TelemetrySubscription>;

struct TelemetryHubStats {
  std::uint64_t records = 0;             // drained from the ring
  std::uint64_t ring_dropped = 0;        // the loop found the ring full
  std::uint64_t subscriber_dropped = 0;  // summed over current and past subscribers
  std::uint64_t subscribers = 0;
  std::uint64_t csv_rows = 0;
  std::uint64_t last_cycle = 0;
};

class TelemetryHub {
 public:
  // The ring outlives the hub. csv_path empty: no CSV log. Throws std::runtime_error naming
  // the file when the CSV log cannot be created.
  explicit TelemetryHub(SpscRing<TelemetryRecord>& ring, const std::filesystem::path& csv_path = {},
                        std::chrono::milliseconds drain_period = std::chrono::milliseconds(5));
  ~TelemetryHub();
  TelemetryHub(const TelemetryHub&) = delete;
  TelemetryHub& operator=(const TelemetryHub&) = delete;

  void start();
  // Drains what is left, flushes the CSV log, closes every subscription. Idempotent.
  void stop();

  // Any thread. capacity: records queued before drops; every_nth: keep one record in N
  // (1 = every tick; 10 = 100 Hz at a 1 kHz loop).
  TelemetrySubscriptionHandle subscribe(std::size_t capacity = 8192, std::uint32_t every_nth = 1);
  void unsubscribe(const TelemetrySubscriptionHandle& subscription);

  [[nodiscard]] TelemetryHubStats stats() const;
  // Total records lost anywhere (ring + subscribers): status's "telemetry dropped".
  [[nodiscard]] std::uint64_t dropped() const;

 private:
  void run();
  void drain_once();
  void write_csv(const TelemetryRecord& r);

  SpscRing<TelemetryRecord>& ring_;
  std::chrono::milliseconds drain_period_;
  std::FILE* csv_ = nullptr;
  mutable std::mutex subscribers_mutex_;
  std::vector<TelemetrySubscriptionHandle> subscribers_;
  std::uint64_t past_subscriber_dropped_ = 0;  // under subscribers_mutex_
  std::atomic<std::uint64_t> records_{0};
  std::atomic<std::uint64_t> csv_rows_{0};
  std::atomic<std::uint64_t> last_cycle_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace ebike::assistd
