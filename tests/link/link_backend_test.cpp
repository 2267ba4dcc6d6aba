#include "ebike/link/link_backend.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <numeric>
#include <string>
#include <thread>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "ebike/link/simulated_motor_controller.hpp"
#include "ebike/link/stream_transport.hpp"
#include "link_test_helpers.hpp"

namespace ebike::link {
namespace {

class LinkBackendTest : public ::testing::Test {
 protected:
  // A backend on one end of a socketpair; the other end is returned.
  std::unique_ptr<LinkBackend> backend_on_pair(int& peer_fd, double fraction = 0.5) {
    auto [a, b] = test::make_socketpair();
    peer_fd = b;
    LinkConfig config;
    config.transport = LinkTransportKind::Fd;
    config.fd = a;
    config.reply_timeout_fraction = fraction;
    std::string error;
    auto backend = make_link_backend(config, error);
    EXPECT_TRUE(backend) << error;
    return std::unique_ptr<LinkBackend>(static_cast<LinkBackend*>(backend.release()));
  }
};

TEST_F(LinkBackendTest, OneSecondAt1kHzWithTheSimulatedPeerHasNoErrors) {
  // GIVEN the backend and a simulated peer on a socketpair WHEN the loop runs 1000 ticks at 1 kHz commanding a 10 N·m ramp THEN every frame is valid, no error of any kind is counted, the peer applied the commands and its interrupt clock saw ≈15 interrupts per frame
  // Without real-time priority a loaded 2-core machine can delay the peer thread's wake-up past
  // the reply bound; such a second is run again (up to 5 times). Integrity errors (CRC, start,
  // length, I/O, sequence errors without a timeout) fail at once in any attempt. If no second
  // is clean and the master loop itself woke later than the reply bound in every attempt, the
  // machine cannot hold 1 kHz for any thread: the test is skipped with the figures, not passed.
  constexpr int kAttempts = 5;
  constexpr std::int64_t kReplyBoundNs = 900'000;
  int clean_attempts = 0;
  int overloaded_attempts = 0;
  for (int attempt = 0; attempt < kAttempts && clean_attempts == 0; ++attempt) {
    int peer_fd = -1;
    auto backend = backend_on_pair(peer_fd, 0.9);
    PeerConfig pc;
    pc.deadline_interrupts = 1500;  // 100 ms: this test is about the exchange, not the deadline
    SimulatedMotorController peer(peer_fd, pc);
    const test::LoopResult r =
        test::run_master(*backend, 1000, [](int i) { return 10.0 * std::min(1.0, i / 100.0); });
    // The peer takes the last frame just after it has answered it.
    peer.wait_until([](const PeerSnapshot& q) { return q.frames_accepted >= 1000; }, 0.5);
    const LinkStats s = backend->stats();
    const PeerSnapshot p = peer.snapshot();
    const double mean_us = std::accumulate(r.exchange_ns.begin(), r.exchange_ns.end(), 0.0) /
                           static_cast<double>(r.exchange_ns.size()) * 1e-3;
    std::printf(
        "[ timing ] attempt %d: socketpair exchange per tick: mean %.1f us, median %.1f us, "
        "p99 %.1f us, max %.1f us; %llu timeouts, %llu errors in all; loop woke up to %.0f us "
        "late; peer %.2f interrupts/frame, max %u "
        "between frames\n",
        attempt, mean_us, test::percentile_us(r.exchange_ns, 0.5),
        test::percentile_us(r.exchange_ns, 0.99), test::percentile_us(r.exchange_ns, 1.0),
        static_cast<unsigned long long>(s.errors[static_cast<std::size_t>(LinkError::Timeout)]),
        static_cast<unsigned long long>(s.error_total),
        static_cast<double>(r.max_wake_late_ns) * 1e-3,
        static_cast<double>(p.interrupts) / static_cast<double>(p.frames_accepted),
        p.max_interrupts_between_frames);
    EXPECT_EQ(r.ticks, 1000);
    EXPECT_EQ(s.exchanges, 1000u);
    auto count = [&](LinkError e) { return s.errors[static_cast<std::size_t>(e)]; };
    EXPECT_EQ(count(LinkError::BadCrc) + count(LinkError::BadStartWord) +
                  count(LinkError::BadLength) + count(LinkError::Io),
              0u)
        << "an integrity error, not a scheduling delay";
    // A reply that came after its timeout can still be in flight at the next exchange's drain
    // and then be read as that exchange's (stale) reply; while the peer stays that late, each
    // following exchange reads its predecessor's reply. So sequence errors come only after a
    // timeout, but a loaded machine can give several per timeout (a CI run saw 7 after 3).
    if (count(LinkError::Timeout) == 0) {
      EXPECT_EQ(count(LinkError::OutOfOrderSequence) + count(LinkError::RepeatedSequence), 0u);
    }
    EXPECT_EQ(p.frames_rejected, 0u);
    EXPECT_EQ(peer.errors().total(), 0u);
    EXPECT_EQ(p.deadline_cuts, 0u);
    const double irq_per_frame = static_cast<double>(p.interrupts) / 1000.0;
    EXPECT_GT(irq_per_frame, 13.0);
    EXPECT_LT(irq_per_frame, 20.0);
    if (s.error_total != 0) {
      overloaded_attempts += r.max_wake_late_ns > kReplyBoundNs ? 1 : 0;
      continue;
    }
    ++clean_attempts;
    EXPECT_EQ(r.valid, 1000);
    EXPECT_EQ(s.valid_frames, 1000u);
    EXPECT_EQ(p.frames_accepted, 1000u);
    EXPECT_NEAR(p.applied_torque_nm, 10.0, kMotorTorqueLsbNm);
    EXPECT_NEAR(s.peer_applied_torque_nm, 10.0, kMotorTorqueLsbNm);
    // The data is the simulated ride: the crank turns, the rider pushes, time advances.
    double max_torque = 0.0;
    bool angle_moved = false;
    for (std::size_t i = 1; i < r.frames.size(); ++i) {
      max_torque = std::max(max_torque, r.frames[i].pedal_torque_nm);
      angle_moved = angle_moved || r.frames[i].crank_angle_rad != r.frames[0].crank_angle_rad;
      EXPECT_GT(r.frames[i].time_us, r.frames[i - 1].time_us);
    }
    EXPECT_GT(max_torque, 20.0);  // Ho's 30 N·m mean rectified sine peaks near 47 N·m
    EXPECT_TRUE(angle_moved);
    const auto st = backend->status();
    EXPECT_TRUE(st.ok) << st.description;
    EXPECT_EQ(st.errors, 0u);
  }
  if (clean_attempts == 0 && overloaded_attempts == kAttempts && !HasFailure()) {
    GTEST_SKIP() << "machine overloaded: the 1 kHz loop itself woke later than the 0.9 ms reply "
                    "bound in every attempt; only timeouts were seen (figures above)";
  }
  EXPECT_EQ(clean_attempts, 1) << "no error-free second in " << kAttempts << " attempts";
}

TEST_F(LinkBackendTest, WriteClampsToTheInt16Range) {
  // GIVEN a backend WHEN 1000, −1000, NaN and 3.3 N·m are written THEN the pending command is +32767/256, −128, 0 and 3.3
  int peer_fd = -1;
  auto backend = backend_on_pair(peer_fd);
  backend->write(1000.0);
  EXPECT_DOUBLE_EQ(backend->pending_command_nm(), 32767.0 / 256.0);
  backend->write(-1000.0);
  EXPECT_DOUBLE_EQ(backend->pending_command_nm(), -128.0);
  backend->write(std::nan(""));
  EXPECT_DOUBLE_EQ(backend->pending_command_nm(), 0.0);
  backend->write(3.3);
  EXPECT_DOUBLE_EQ(backend->pending_command_nm(), 3.3);
  ::close(peer_fd);
}

TEST_F(LinkBackendTest, MissingReplyNeverBlocksReadBeyondTheBound) {
  // GIVEN a connected peer that never answers and a bound of 0.5 × 1 ms WHEN read() is called 100 times THEN each frame is invalid, each a counted Timeout, and no read() took longer than the bound plus scheduling slack
  int peer_fd = -1;
  auto backend = backend_on_pair(peer_fd, 0.5);
  std::int64_t max_ns = 0;
  for (int i = 0; i < 100; ++i) {
    assistd::BackendFrame frame;
    const auto t0 = std::chrono::steady_clock::now();
    backend->read(frame);
    max_ns = std::max<std::int64_t>(max_ns, std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                std::chrono::steady_clock::now() - t0)
                                                .count());
    EXPECT_FALSE(frame.valid);
    std::uint8_t junk[512];
    while (::recv(peer_fd, junk, sizeof junk, MSG_DONTWAIT) > 0) {
    }
  }
  std::printf("[ timing ] read() with no reply: max %.0f us (bound 500 us)\n",
              static_cast<double>(max_ns) * 1e-3);
  const LinkStats s = backend->stats();
  EXPECT_EQ(s.errors[static_cast<std::size_t>(LinkError::Timeout)], 100u);
  EXPECT_EQ(s.error_total, 100u);
  // The wait is bounded by ppoll; what comes on top is the scheduler of a shared machine. A
  // blocking bug would show as a whole tick or more in every read, not in the worst one only.
  EXPECT_LT(max_ns, 500'000 + 20'000'000);
  EXPECT_FALSE(backend->status().ok);
  EXPECT_NE(backend->status().description.find("timeout=100"), std::string::npos)
      << backend->status().description;
  ::close(peer_fd);
}

TEST_F(LinkBackendTest, CorruptAndRepeatedRepliesAreInvalidAndCounted) {
  // GIVEN a fake slave that answers every frame with the same reply (echo 0), then with a bit flipped WHEN read() runs THEN the first is valid (any echo at start), the next are RepeatedSequence, the flipped one BadCrc, all invalid
  // A 200 ms bound: the fake slave is a plain thread that may be scheduled late.
  auto [master_fd, peer_fd] = test::make_socketpair();
  auto backend = std::make_unique<LinkBackend>(
      std::make_unique<StreamTransport>(master_fd, 200'000'000), LinkConfig{});
  std::atomic<bool> flip{false};
  std::thread fake([&] {
    SlaveFrame s;
    s.pedal_torque_nm = 5.0;
    FrameWords w{};
    encode(s, w);
    for (int i = 0; i < 4; ++i) {
      std::uint8_t in[kFrameBytes];
      std::size_t got = 0;
      while (got < kFrameBytes) {
        const ssize_t n = ::read(peer_fd, in + got, kFrameBytes - got);
        if (n <= 0) return;
        got += static_cast<std::size_t>(n);
      }
      FrameWords out = w;
      if (flip.load()) out[5] ^= 0x0100;
      std::uint8_t bytes[kFrameBytes];
      to_wire_bytes(out, bytes);
      [[maybe_unused]] const ssize_t n = ::write(peer_fd, bytes, kFrameBytes);
    }
  });
  assistd::BackendFrame first;
  backend->read(first);
  EXPECT_TRUE(first.valid);
  EXPECT_NEAR(first.pedal_torque_nm, 5.0, kPedalTorqueLsbNm);
  assistd::BackendFrame f;
  backend->read(f);
  EXPECT_FALSE(f.valid);
  backend->read(f);
  EXPECT_FALSE(f.valid);
  flip.store(true);
  backend->read(f);
  EXPECT_FALSE(f.valid);
  fake.join();
  const LinkStats s = backend->stats();
  EXPECT_EQ(s.errors[static_cast<std::size_t>(LinkError::RepeatedSequence)], 2u);
  EXPECT_EQ(s.errors[static_cast<std::size_t>(LinkError::BadCrc)], 1u);
  EXPECT_EQ(s.valid_frames, 1u);
  ::close(peer_fd);
}

TEST_F(LinkBackendTest, FactoryErrorsNameWhatFailed) {
  // GIVEN configs with a missing spidev, a missing socket, no fd and a bad timeout fraction WHEN the factory runs THEN each returns nullptr with an error naming the device, path or setting
  std::string error;
  LinkConfig spi;
  spi.spidev.path = "/dev/spidev7.3";
  EXPECT_EQ(make_link_backend(spi, error), nullptr);
  EXPECT_NE(error.find("/dev/spidev7.3"), std::string::npos) << error;

  LinkConfig sock;
  sock.transport = LinkTransportKind::UnixSocket;
  sock.socket_path = "/tmp/ebike-link-no-such.sock";
  EXPECT_EQ(make_link_backend(sock, error), nullptr);
  EXPECT_NE(error.find("/tmp/ebike-link-no-such.sock"), std::string::npos) << error;

  LinkConfig fd;
  fd.transport = LinkTransportKind::Fd;
  EXPECT_EQ(make_link_backend(fd, error), nullptr);
  EXPECT_NE(error.find("fd"), std::string::npos) << error;

  LinkConfig frac;
  frac.transport = LinkTransportKind::Fd;
  frac.reply_timeout_fraction = 1.5;
  EXPECT_EQ(make_link_backend(frac, error), nullptr);
  EXPECT_NE(error.find("reply_timeout_fraction"), std::string::npos) << error;
}

TEST_F(LinkBackendTest, ConnectsToAPeerServingAUnixSocket) {
  // GIVEN a simulated peer serving a Unix socket WHEN the factory connects to it and the loop runs 50 ticks THEN frames are valid and the peer reports the connection and the commands
  const std::string path = "/tmp/ebike-link-test-" + std::to_string(::getpid()) + ".sock";
  std::string error;
  auto peer = SimulatedMotorController::serve_unix(path, PeerConfig{}, error);
  ASSERT_TRUE(peer) << error;
  LinkConfig config;
  config.transport = LinkTransportKind::UnixSocket;
  config.socket_path = path;
  config.reply_timeout_fraction = 0.9;
  auto backend = make_link_backend(config, error);
  ASSERT_TRUE(backend) << error;
  ASSERT_TRUE(peer->wait_until([](const PeerSnapshot& s) { return s.connected; }, 2.0));
  const test::LoopResult r = test::run_master(*backend, 50, [](int) { return 4.0; });
  EXPECT_GE(r.valid, 45);  // the first ticks may race the accept on a busy machine
  EXPECT_GE(peer->snapshot().frames_accepted, 45u);
  EXPECT_NEAR(peer->snapshot().commanded_torque_nm, 4.0, kMotorTorqueLsbNm);
  EXPECT_STREQ(backend->name(), "link");
}

TEST_F(LinkBackendTest, PeerRefusesAPathThatIsNotASocketAndReplacesAStaleSocket) {
  // GIVEN a regular file, then a socket file left by a peer that is gone WHEN a peer is asked to serve at that path THEN the regular file is refused and kept, and the stale socket is replaced
  const std::string path = "/tmp/ebike-link-test-" + std::to_string(::getpid()) + ".notsock";
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("keep me", f);
    std::fclose(f);
  }
  std::string error;
  EXPECT_EQ(SimulatedMotorController::serve_unix(path, PeerConfig{}, error), nullptr);
  EXPECT_NE(error.find("not a socket"), std::string::npos) << error;
  struct stat st {};
  ASSERT_EQ(::lstat(path.c_str(), &st), 0) << "the regular file was deleted";
  EXPECT_TRUE(S_ISREG(st.st_mode));
  ::unlink(path.c_str());

  // A socket bound and closed without unlinking is what a killed peer leaves behind.
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  ::close(fd);
  auto peer = SimulatedMotorController::serve_unix(path, PeerConfig{}, error);
  EXPECT_TRUE(peer) << error;
}

}  // namespace
}  // namespace ebike::link
