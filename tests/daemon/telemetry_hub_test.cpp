// Telemetry hub: fan-out to bounded subscriber queues, drops counted instead of blocking.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "daemon_test_support.hpp"
#include "ebike/assistd/telemetry_hub.hpp"

namespace ebike::assistd {
namespace {

class TelemetryHubTest : public ::testing::Test {
 protected:
  void push(std::uint64_t n) {
    for (std::uint64_t i = 0; i < n; ++i) {
      TelemetryRecord r;
      r.cycle = next_++;
      ring_.push(r);
    }
  }
  SpscRing<TelemetryRecord> ring_{1024};
  std::uint64_t next_ = 0;
};

TEST_F(TelemetryHubTest, EverySubscriberGetsEveryRecordInOrder) {
  // GIVEN two subscribers WHEN 500 records pass THEN both get cycles 0..499 in order
  TelemetryHub hub(ring_, {}, std::chrono::milliseconds(1));
  auto a = hub.subscribe(1000);
  auto b = hub.subscribe(1000);
  hub.start();
  push(500);
  ASSERT_TRUE(test::wait_for([&] { return b->delivered() == 500; }));
  hub.stop();
  std::vector<TelemetryRecord> ra;
  std::vector<TelemetryRecord> rb;
  a->poll(ra);
  b->poll(rb);
  ASSERT_EQ(ra.size(), 500u);
  ASSERT_EQ(rb.size(), 500u);
  for (std::size_t i = 0; i < ra.size(); ++i) EXPECT_EQ(ra[i].cycle, i);
  EXPECT_TRUE(a->closed());
}

TEST_F(TelemetryHubTest, FullSubscriberQueueDropsAndCounts) {
  // GIVEN a subscriber of capacity 100 that never reads WHEN 300 records pass THEN it holds the first 100, dropped() is 200, and the hub's dropped total says so
  TelemetryHub hub(ring_, {}, std::chrono::milliseconds(1));
  auto s = hub.subscribe(100);
  push(300);
  hub.stop();  // drains synchronously
  EXPECT_EQ(s->dropped(), 200u);
  EXPECT_EQ(hub.dropped(), 200u);
  TelemetryRecord r;
  ASSERT_TRUE(s->pop(r));
  EXPECT_EQ(r.cycle, 0u);
}

TEST_F(TelemetryHubTest, DecimatedSubscriberKeepsOneInN) {
  // GIVEN every_nth = 10 WHEN 100 records pass THEN cycles 0, 10, …, 90 arrive
  TelemetryHub hub(ring_);
  auto s = hub.subscribe(100, 10);
  push(100);
  hub.stop();
  std::vector<TelemetryRecord> got;
  s->poll(got);
  ASSERT_EQ(got.size(), 10u);
  EXPECT_EQ(got[3].cycle, 30u);
}

TEST_F(TelemetryHubTest, UnsubscribeStopsDeliveryAndClosesTheHandle) {
  // GIVEN a subscription WHEN unsubscribed THEN it is closed and gets nothing more
  TelemetryHub hub(ring_);
  auto s = hub.subscribe(100);
  hub.unsubscribe(s);
  push(10);
  hub.stop();
  EXPECT_TRUE(s->closed());
  EXPECT_EQ(s->delivered(), 0u);
  EXPECT_EQ(hub.stats().subscribers, 0u);
}

TEST_F(TelemetryHubTest, CsvLogHasTheHeaderAndOneRowPerRecord) {
  // GIVEN a CSV path WHEN 20 records pass THEN the file has the header and 20 rows
  const std::string path =
      std::filesystem::temp_directory_path() / ("ebike_hub_" + std::to_string(::getpid()) + ".csv");
  {
    TelemetryHub hub(ring_, path);
    push(20);
    hub.stop();
    EXPECT_EQ(hub.stats().csv_rows, 20u);
  }
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("cycle,time_us,wake_latency_ns,", 0), 0u);
  int rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 20);
  std::remove(path.c_str());
}

TEST_F(TelemetryHubTest, UnwritableCsvPathThrowsNamingTheKey) {
  // GIVEN a CSV path in a missing directory WHEN the hub is made THEN the error names telemetry.csv
  try {
    TelemetryHub hub(ring_, "/nonexistent/dir/t.csv");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("telemetry.csv"), std::string::npos);
  }
}

}  // namespace
}  // namespace ebike::assistd
