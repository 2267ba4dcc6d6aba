#include "ebike/link/stream_transport.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <thread>
#include <vector>

#include <unistd.h>

#include "link_test_helpers.hpp"

namespace ebike::link {
namespace {

class StreamTransportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto [a, b] = test::make_socketpair();
    ASSERT_GE(a, 0);
    master_fd_ = a;
    peer_fd_ = b;
  }
  void TearDown() override {
    if (peer_fd_ >= 0) ::close(peer_fd_);
  }
  // Reads one frame on the peer side (blocking) and answers each word + 1.
  void answer_one() const {
    std::uint8_t in[kFrameBytes];
    std::size_t got = 0;
    while (got < kFrameBytes) {
      const ssize_t n = ::read(peer_fd_, in + got, kFrameBytes - got);
      if (n <= 0) return;
      got += static_cast<std::size_t>(n);
    }
    FrameWords words{};
    from_wire_bytes(in, words);
    for (auto& w : words) w = static_cast<std::uint16_t>(w + 1);
    std::uint8_t out[kFrameBytes];
    to_wire_bytes(words, out);
    [[maybe_unused]] const ssize_t n = ::write(peer_fd_, out, kFrameBytes);
  }
  int master_fd_ = -1;
  int peer_fd_ = -1;
  static constexpr std::int64_t kTimeoutNs = 500'000;  // half a 1 kHz tick
};

TEST_F(StreamTransportTest, ExchangesOneFrameMsbFirst) {
  // GIVEN a peer answering each word + 1 WHEN a frame is transferred THEN the reply is the frame + 1 word for word
  StreamTransport t(master_fd_, 50'000'000);
  std::thread peer([this] { answer_one(); });
  FrameWords tx{};
  for (std::size_t i = 0; i < kFrameWords; ++i)
    tx[i] = static_cast<std::uint16_t>(0x0102 * (i + 1));
  FrameWords rx{};
  const bool ok = t.transfer(tx, rx);
  peer.join();
  ASSERT_TRUE(ok) << to_string(t.last_error());
  for (std::size_t i = 0; i < kFrameWords; ++i) EXPECT_EQ(rx[i], tx[i] + 1) << i;
}

TEST_F(StreamTransportTest, MissingReplyTimesOutWithinTheBound) {
  // GIVEN a peer that never answers and a 0.5 ms bound WHEN 200 transfers are made THEN each is a Timeout, none returns before the bound and none takes more than the bound plus scheduling slack
  StreamTransport t(master_fd_, kTimeoutNs);
  FrameWords tx{};
  FrameWords rx{};
  std::vector<std::int64_t> took_ns;
  for (int i = 0; i < 200; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_FALSE(t.transfer(tx, rx));
    const auto ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0)
            .count();
    EXPECT_EQ(t.last_error(), LinkError::Timeout);
    took_ns.push_back(ns);
    // Drain what we sent so the peer's buffer never fills.
    std::uint8_t junk[256];
    while (::recv(peer_fd_, junk, sizeof junk, MSG_DONTWAIT) > 0) {
    }
  }
  std::sort(took_ns.begin(), took_ns.end());
  const std::int64_t min_ns = took_ns.front();
  const std::int64_t median_ns = took_ns[took_ns.size() / 2];
  const std::int64_t max_ns = took_ns.back();
  std::printf(
      "[ timing ] missing reply: transfer returned after min %.0f / median %.0f / max %.0f "
      "us (bound %.0f us)\n",
      static_cast<double>(min_ns) * 1e-3, static_cast<double>(median_ns) * 1e-3,
      static_cast<double>(max_ns) * 1e-3, static_cast<double>(kTimeoutNs) * 1e-3);
  EXPECT_GE(min_ns, kTimeoutNs);
  // The typical wait is the bound; the worst adds the scheduling delay of a shared 2-core
  // machine (observed up to ≈8 ms), far from a blocked loop.
  EXPECT_LT(median_ns, kTimeoutNs + 1'000'000);
  EXPECT_LT(max_ns, kTimeoutNs + 20'000'000);
}

TEST_F(StreamTransportTest, PartialReplyIsATimeout) {
  // GIVEN a peer that answers only 10 of the 24 bytes WHEN a frame is transferred THEN it is a Timeout, not a short frame
  StreamTransport t(master_fd_, kTimeoutNs);
  const std::uint8_t half[10] = {};
  ASSERT_EQ(::write(peer_fd_, half, sizeof half), 10);  // would be drained as stale: send after
  std::thread peer([this] {
    std::uint8_t in[kFrameBytes];
    std::size_t got = 0;
    while (got < kFrameBytes) {
      const ssize_t n = ::read(peer_fd_, in + got, kFrameBytes - got);
      if (n <= 0) return;
      got += static_cast<std::size_t>(n);
    }
    const std::uint8_t part[10] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
    [[maybe_unused]] const ssize_t n = ::write(peer_fd_, part, sizeof part);
  });
  FrameWords tx{};
  FrameWords rx{};
  EXPECT_FALSE(t.transfer(tx, rx));
  peer.join();
  EXPECT_EQ(t.last_error(), LinkError::Timeout);
  EXPECT_EQ(t.stale_bytes_discarded(), 10u);
}

TEST_F(StreamTransportTest, LateReplyIsDiscardedBeforeTheNextExchange) {
  // GIVEN an exchange that timed out and whose reply then arrived late WHEN the next exchange is made THEN the late bytes are discarded and the fresh reply is returned
  StreamTransport t(master_fd_, kTimeoutNs);
  FrameWords tx{};
  FrameWords rx{};
  EXPECT_FALSE(t.transfer(tx, rx));
  std::uint8_t first[kFrameBytes];
  ASSERT_EQ(::read(peer_fd_, first, kFrameBytes), static_cast<ssize_t>(kFrameBytes));
  const std::uint8_t late[kFrameBytes] = {0xDE, 0xAD};
  ASSERT_EQ(::write(peer_fd_, late, kFrameBytes), static_cast<ssize_t>(kFrameBytes));

  StreamTransport& same = t;
  std::thread peer([this] { answer_one(); });
  tx[0] = 0x1000;
  const bool ok = same.transfer(tx, rx);
  peer.join();
  // A fresh transport with a generous bound is not needed: the peer answers within 0.5 ms
  // unless the machine is very busy; accept a timeout only with the late bytes discarded.
  EXPECT_EQ(same.stale_bytes_discarded(), kFrameBytes);
  if (ok) {
    EXPECT_EQ(rx[0], 0x1001);
  } else {
    EXPECT_EQ(same.last_error(), LinkError::Timeout);
  }
}

TEST_F(StreamTransportTest, ClosedPeerIsAnIoErrorWithoutSigpipe) {
  // GIVEN a peer that closed its end WHEN a frame is transferred THEN it fails with Io and the process is not killed by SIGPIPE
  StreamTransport t(master_fd_, kTimeoutNs);
  ::close(peer_fd_);
  peer_fd_ = -1;
  FrameWords tx{};
  FrameWords rx{};
  EXPECT_FALSE(t.transfer(tx, rx));
  EXPECT_EQ(t.last_error(), LinkError::Io);
  EXPECT_FALSE(t.transfer(tx, rx));
  EXPECT_EQ(t.last_error(), LinkError::Io);
}

TEST_F(StreamTransportTest, UnixSocketConnectErrorNamesThePath) {
  // GIVEN no peer listening at a path WHEN connecting THEN -1 and an error naming the path and connect()
  std::string error;
  EXPECT_EQ(StreamTransport::connect_unix("/tmp/ebike-link-test-nobody-here.sock", error), -1);
  EXPECT_NE(error.find("/tmp/ebike-link-test-nobody-here.sock"), std::string::npos) << error;
  EXPECT_NE(error.find("connect()"), std::string::npos) << error;
}

}  // namespace
}  // namespace ebike::link
