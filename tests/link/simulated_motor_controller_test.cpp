#include "ebike/link/simulated_motor_controller.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include <sys/wait.h>
#include <unistd.h>

#include "ebike/link/link_backend.hpp"
#include "link_test_helpers.hpp"

namespace ebike::link {
namespace {

// Deadline of the tests: the default 30 interrupts at 15 kHz = 2 ms after the last frame.
constexpr double kDeadlineS = 30.0 / 15'000.0;
// What a shared 2-core machine under ASan may add to the peer thread's wake-up.
constexpr double kSchedulingSlackS = 0.010;

class SimulatedMotorControllerTest : public ::testing::Test {
 protected:
  static std::unique_ptr<assistd::Backend> backend_on(int fd) {
    LinkConfig config;
    config.transport = LinkTransportKind::Fd;
    config.fd = fd;
    config.reply_timeout_fraction = 0.9;
    std::string error;
    auto backend = make_link_backend(config, error);
    EXPECT_TRUE(backend) << error;
    return backend;
  }
  static bool applying(const PeerSnapshot& s, double nm) {
    return !s.torque_zeroed && std::abs(s.applied_torque_nm - nm) < kMotorTorqueLsbNm;
  }
};

TEST_F(SimulatedMotorControllerTest, NothingIsAppliedBeforeTheMasterEnables) {
  // GIVEN a fresh peer WHEN no frame or only frames without enable arrive THEN it reports awaiting master / applies 0, and after write() enables it applies the command
  auto [a, b] = test::make_socketpair();
  // The enable rule only: a deadline of 1 s (15,000 interrupts) keeps a loaded machine's gap
  // between two frames from cutting the torque (a cut needs 5 good frames to resume, and then
  // 0 N·m would be applied for a reason this test is not about; the deadline has its own tests).
  PeerConfig config;
  config.deadline_interrupts = 15'000;
  SimulatedMotorController peer(b, config);
  EXPECT_TRUE(peer.snapshot().awaiting_master);
  auto backend = backend_on(a);
  assistd::BackendFrame f;
  backend->read(f);  // enable not yet set: no write() so far
  ASSERT_TRUE(peer.wait_until([](const PeerSnapshot& s) { return s.frames_accepted >= 1; }, 1.0));
  EXPECT_FALSE(peer.snapshot().awaiting_master);
  EXPECT_EQ(peer.snapshot().applied_torque_nm, 0.0);
  backend->write(6.0);
  backend->read(f);
  ASSERT_TRUE(peer.wait_until([](const PeerSnapshot& s) { return s.frames_accepted >= 2; }, 1.0));
  EXPECT_NEAR(peer.snapshot().applied_torque_nm, 6.0, kMotorTorqueLsbNm);
}

TEST_F(SimulatedMotorControllerTest, PausedMasterThreadGetsTorqueCutThenResumes) {
  // GIVEN a master thread commanding 10 N·m at 1 kHz WHEN it pauses for 50 ms THEN the peer zeroes the torque within the 2 ms deadline (+ slack) and says so in its status word, and after the master resumes it applies 10 N·m again after 5 good frames (not latched)
  auto [a, b] = test::make_socketpair();
  SimulatedMotorController peer(b, PeerConfig{});
  auto backend = backend_on(a);
  auto* link = static_cast<LinkBackend*>(backend.get());
  // Run until the peer applies the command (a loaded machine may cause early cuts).
  for (int i = 0; i < 20 && !applying(peer.snapshot(), 10.0); ++i) {
    test::run_master(*backend, 100, [](int) { return 10.0; });
  }
  ASSERT_TRUE(applying(peer.snapshot(), 10.0));
  const std::uint64_t cuts_before = peer.snapshot().deadline_cuts;

  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the master "misses real time"
  const PeerSnapshot paused = peer.snapshot();
  EXPECT_TRUE(paused.torque_zeroed);
  EXPECT_EQ(paused.applied_torque_nm, 0.0);
  EXPECT_EQ(paused.deadline_cuts, cuts_before + 1);
  const double latency_s = static_cast<double>(paused.last_cut_after_frame_ns) * 1e-9;
  std::printf(
      "[ timing ] paused master: peer cut %.3f ms after the last frame (deadline %.3f ms)\n",
      latency_s * 1e3, kDeadlineS * 1e3);
  EXPECT_GE(latency_s, kDeadlineS * 0.95);
  EXPECT_LT(latency_s, kDeadlineS + kSchedulingSlackS);

  // The first reply after the pause carries the cut in its status word.
  assistd::BackendFrame f;
  backend->write(10.0);
  backend->read(f);
  backend->read(f);
  EXPECT_TRUE((link->stats().peer_status & slave_status::kTorqueZeroedDeadline) != 0);
  EXPECT_FALSE(backend->status().ok);
  for (int i = 0; i < 20 && !applying(peer.snapshot(), 10.0); ++i) {
    test::run_master(*backend, 100, [](int) { return 10.0; });
  }
  const PeerSnapshot resumed = peer.snapshot();
  EXPECT_TRUE(applying(resumed, 10.0));
  EXPECT_GE(resumed.resumes, 1u);
  EXPECT_TRUE(backend->status().ok) << backend->status().description;
  EXPECT_EQ(peer.errors().total(), 0u);
}

TEST_F(SimulatedMotorControllerTest, StoppedMasterProcessGetsTorqueCutThenResumes) {
  // GIVEN a forked child process running the master loop at 1 kHz with 8 N·m WHEN it is SIGSTOPped THEN the peer zeroes the torque within the deadline (+ slack); WHEN SIGCONTed THEN it applies 8 N·m again
  auto [a, b] = test::make_socketpair();
  // Fork before the peer thread exists: the child then has a sane single-threaded state.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(b);
    auto backend = backend_on(a);
    if (backend) test::run_master(*backend, 20'000, [](int) { return 8.0; });  // ≤ 20 s
    ::_exit(0);
  }
  ::close(a);
  SimulatedMotorController peer(b, PeerConfig{});
  const bool running = peer.wait_until(
      [](const PeerSnapshot& s) { return s.frames_accepted > 100 && applying(s, 8.0); }, 5.0);
  StopProbeResult probe;
  if (running) probe = probe_master_stop(peer, child, 2.0);
  const bool applying_again =
      peer.wait_until([](const PeerSnapshot& s) { return applying(s, 8.0); }, 2.0);
  const PeerSnapshot after = peer.snapshot();
  ::kill(child, SIGKILL);
  int wstatus = 0;
  ::waitpid(child, &wstatus, 0);
  ASSERT_TRUE(running) << "the child master never got going";
  std::printf(
      "[ timing ] SIGSTOP: peer cut %.3f ms after SIGSTOP, %.3f ms after the last frame "
      "(deadline %.3f ms); resumed %.3f ms after SIGCONT\n",
      probe.cut_after_stop_s * 1e3, probe.cut_after_last_frame_s * 1e3, kDeadlineS * 1e3,
      probe.resume_after_cont_s * 1e3);
  EXPECT_TRUE(probe.cut);
  EXPECT_GE(probe.cut_after_last_frame_s, kDeadlineS * 0.95);
  EXPECT_LT(probe.cut_after_last_frame_s, kDeadlineS + kSchedulingSlackS);
  EXPECT_LT(probe.cut_after_stop_s, kDeadlineS + kSchedulingSlackS);
  EXPECT_TRUE(probe.resumed);
  EXPECT_TRUE(applying_again);
  EXPECT_NEAR(after.applied_torque_nm, 8.0, kMotorTorqueLsbNm);
  // One cut from the SIGSTOP; more only if this shared machine made the child miss 2 ms.
  EXPECT_GE(after.deadline_cuts, 1u);
}

TEST_F(SimulatedMotorControllerTest, BadMasterFramesAreRejectedCountedAndReported) {
  // GIVEN a peer WHEN it receives a valid frame, a CRC-corrupted one, the valid one again (repeat) and then one with an older sequence THEN only the first is accepted, each kind is counted, and the reply after a bad frame has kLastFrameRejected set
  auto [a, b] = test::make_socketpair();
  SimulatedMotorController peer(b, PeerConfig{});
  auto exchange = [&](const FrameWords& words) {
    std::uint8_t out[kFrameBytes];
    to_wire_bytes(words, out);
    EXPECT_EQ(::write(a, out, kFrameBytes), static_cast<ssize_t>(kFrameBytes));
    std::uint8_t in[kFrameBytes];
    std::size_t got = 0;
    while (got < kFrameBytes) {
      const ssize_t n = ::read(a, in + got, kFrameBytes - got);
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    FrameWords reply{};
    from_wire_bytes(in, reply);
    SlaveFrame s;
    EXPECT_EQ(decode(reply, s), LinkError::None);
    return s;
  };
  FrameWords good{};
  encode(MasterFrame{100, 2.0, true, false}, good);
  FrameWords older{};
  encode(MasterFrame{99, 2.0, true, false}, older);
  FrameWords corrupt = good;
  corrupt[2] ^= 0x0004;
  exchange(good);
  exchange(corrupt);
  const SlaveFrame after_corrupt = exchange(good);  // reply prepared after the corrupt frame
  EXPECT_NE(after_corrupt.status & slave_status::kLastFrameRejected, 0);
  EXPECT_EQ(after_corrupt.echoed_sequence, 100);
  exchange(older);
  ::close(a);
  // A wait, not a measurement: returns as soon as the peer thread has seen the frames (5 s
  // covers a heavily loaded machine; a CI run under load missed 1 s).
  ASSERT_TRUE(peer.wait_until([](const PeerSnapshot& s) { return s.frames_rejected >= 3; }, 5.0));
  EXPECT_EQ(peer.snapshot().frames_accepted, 1u);
  EXPECT_EQ(peer.errors().of(LinkError::BadCrc), 1u);
  EXPECT_EQ(peer.errors().of(LinkError::RepeatedSequence), 1u);
  EXPECT_EQ(peer.errors().of(LinkError::OutOfOrderSequence), 1u);
}

TEST_F(SimulatedMotorControllerTest, FaultZeroesTorqueAndReachesTheMaster) {
  // GIVEN a running link at 5 N·m WHEN the peer's fault is set THEN it applies 0, the master's status is not ok and names the fault; WHEN cleared THEN 5 N·m again
  auto [a, b] = test::make_socketpair();
  SimulatedMotorController peer(b, PeerConfig{});
  auto backend = backend_on(a);
  for (int i = 0; i < 20 && !applying(peer.snapshot(), 5.0); ++i) {
    test::run_master(*backend, 50, [](int) { return 5.0; });
  }
  EXPECT_TRUE(applying(peer.snapshot(), 5.0));
  peer.set_fault(true);
  test::run_master(*backend, 10, [](int) { return 5.0; });
  EXPECT_EQ(peer.snapshot().applied_torque_nm, 0.0);
  EXPECT_FALSE(backend->status().ok);
  EXPECT_NE(backend->status().description.find("FAULT"), std::string::npos);
  peer.set_fault(false);
  for (int i = 0; i < 20 && !applying(peer.snapshot(), 5.0); ++i) {
    test::run_master(*backend, 10, [](int) { return 5.0; });
  }
  EXPECT_TRUE(applying(peer.snapshot(), 5.0));
}

}  // namespace
}  // namespace ebike::link
