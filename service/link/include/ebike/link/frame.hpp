// The wire format of the motor-controller link of seed 002: a Raspberry Pi master exchanging
// one frame per 1 kHz tick with a motor MCU over SPI, in uint16 words (docs/link.md has every
// word).
//
// Conventions
// - A frame is kFrameWords uint16 words in both directions (SPI is full-duplex: the slave
//   shifts its frame out while the master shifts its own in, so both have the same length).
//   On a byte wire each word goes most significant byte first (SPI MSB-first).
// - Physical values are signed Q formats in int16 with the LSB in the constant's name
//   (kMotorTorqueLsbNm = 1/256 N·m); encoding rounds to nearest and saturates to the int16
//   range, NaN encodes as 0. Angles are 16-bit binary angles (65536 counts per turn).
// - CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor) over the bytes
//   of every word before the CRC word, MSB first.
// - Everything here is pure, allocation-free and noexcept; the only state is in
//   SequenceTracker / EchoChecker / LinkErrorCounters, which the caller owns.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <span>

namespace ebike::link {

inline constexpr std::size_t kFrameWords = 12;
inline constexpr std::size_t kFrameBytes = kFrameWords * 2;
inline constexpr std::uint16_t kMasterStartWord = 0xA55A;
inline constexpr std::uint16_t kSlaveStartWord = 0x5AA5;

inline constexpr double kMotorTorqueLsbNm = 1.0 / 256.0;   // ±128 N·m: any hub motor
inline constexpr double kPedalTorqueLsbNm = 1.0 / 128.0;   // ±256 N·m: a standing rider
inline constexpr double kCadenceLsbRadS = 1.0 / 256.0;     // ±128 rad/s (±1222 rpm)
inline constexpr double kWheelSpeedLsbMps = 1.0 / 1024.0;  // ±32 m/s (115 km/h)
inline constexpr double kAngleCountsPerTurn = 65536.0;

// Master → slave, word 3.
namespace master_flag {
inline constexpr std::uint16_t kEnable = 1u << 0;  // the motor may apply the command
inline constexpr std::uint16_t kBrake = 1u << 1;   // the master sees the brake: zero torque
}  // namespace master_flag

// Slave → master, word 8.
namespace slave_flag {
inline constexpr std::uint16_t kBrake = 1u << 0;
inline constexpr std::uint16_t kWalk = 1u << 1;
inline constexpr std::uint16_t kFault = 1u << 2;  // motor-controller fault (driver, over-current)
}  // namespace slave_flag

// Slave → master, word 10. Bits 8–15: deadline cut events since boot, modulo 256.
namespace slave_status {
inline constexpr std::uint16_t kTorqueZeroedDeadline = 1u << 0;  // master missed real time
inline constexpr std::uint16_t kAwaitingMaster = 1u << 1;        // no command accepted since boot
inline constexpr std::uint16_t kLastFrameRejected = 1u << 2;  // the previous master frame was bad
inline constexpr std::uint16_t kEnabled = 1u << 3;  // the accepted command had kEnable set
inline constexpr unsigned kCutCountShift = 8;
}  // namespace slave_status

struct MasterFrame {
  std::uint16_t sequence = 0;
  double motor_torque_nm = 0.0;  // requested, at the hub
  bool enable = false;
  bool brake = false;
};

struct SlaveFrame {
  std::uint16_t echoed_sequence = 0;  // of the last master frame the slave accepted
  double pedal_torque_nm = 0.0;
  std::uint16_t pedal_torque_adc = 0;  // raw counts, for calibration checks
  double crank_angle_rad = 0.0;        // [0, 2π)
  double cadence_rad_s = 0.0;
  double wheel_speed_mps = 0.0;
  double applied_motor_torque_nm = 0.0;  // what the slave applies now (0 when cut)
  bool brake = false;
  bool walk = false;
  bool fault = false;
  std::uint16_t interrupts_since_last_frame = 0;  // motor interrupts between the two frames
  std::uint16_t status = 0;                       // slave_status bits
  [[nodiscard]] bool torque_zeroed() const noexcept {
    return (status & slave_status::kTorqueZeroedDeadline) != 0;
  }
  [[nodiscard]] std::uint8_t cut_count_mod256() const noexcept {
    return static_cast<std::uint8_t>(status >> slave_status::kCutCountShift);
  }
};

using FrameWords = std::array<std::uint16_t, kFrameWords>;

// Every way an exchange can fail; the first ones are decode results.
enum class LinkError : std::uint8_t {
  None = 0,
  BadLength,
  BadStartWord,
  BadCrc,
  RepeatedSequence,
  OutOfOrderSequence,
  Timeout,  // no (complete) reply within the bound
  Io,       // the transport failed (closed peer, ioctl error)
};
inline constexpr std::size_t kLinkErrorKinds = 8;
[[nodiscard]] const char* to_string(LinkError error) noexcept;

// CRC-16/CCITT-FALSE. Known answer: "123456789" → 0x29B1.
[[nodiscard]] std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes) noexcept;
// The same CRC over words sent MSB first (what the frame's CRC word holds).
[[nodiscard]] std::uint16_t crc16_words(std::span<const std::uint16_t> words) noexcept;

// Q-format helpers (round to nearest, saturate, NaN → 0).
[[nodiscard]] std::int16_t to_q(double value, double lsb) noexcept;
[[nodiscard]] double from_q(std::int16_t q, double lsb) noexcept;
[[nodiscard]] std::uint16_t to_binary_angle(double angle_rad) noexcept;
[[nodiscard]] double from_binary_angle(std::uint16_t angle) noexcept;

void encode(const MasterFrame& frame, std::span<std::uint16_t, kFrameWords> out) noexcept;
void encode(const SlaveFrame& frame, std::span<std::uint16_t, kFrameWords> out) noexcept;
// Check length, start word and CRC (in that order), then fill `out`. Sequence numbers are
// checked by the trackers below, which need state.
[[nodiscard]] LinkError decode(std::span<const std::uint16_t> words, MasterFrame& out) noexcept;
[[nodiscard]] LinkError decode(std::span<const std::uint16_t> words, SlaveFrame& out) noexcept;

// Slave side: master sequence numbers must advance. A step of 1..32767 (mod 2^16) is accepted
// (gaps are lost frames); 0 is a repeat, 32768..65535 is out of order (an older frame).
class SequenceTracker {
 public:
  [[nodiscard]] LinkError check(std::uint16_t sequence) const noexcept;
  void accept(std::uint16_t sequence) noexcept {
    last_ = sequence;
    has_last_ = true;
  }
  // After a deadline cut the slave takes any sequence as a fresh start: a restarted master
  // counts from 1 again.
  void reset() noexcept { has_last_ = false; }
  [[nodiscard]] bool has_last() const noexcept { return has_last_; }

 private:
  std::uint16_t last_ = 0;
  bool has_last_ = false;
};

// Master side: the reply to exchange k must echo the sequence the master sent at exchange k-1
// (the slave prepares its reply before it has read frame k, as an SPI slave must). Echoing the
// same sequence as the previous reply means the slave did not take our last frame (repeat);
// any other value is a stale reply (out of order). The first exchange after open() accepts any
// echo.
class EchoChecker {
 public:
  [[nodiscard]] LinkError check(std::uint16_t echoed) const noexcept;
  void accept(std::uint16_t echoed) noexcept {
    last_echo_ = echoed;
    has_echo_ = true;
  }
  // Call with the sequence of each frame as it is sent: the reply to it must echo the one
  // sent before.
  void sending(std::uint16_t sequence) noexcept {
    expect_ = previous_sent_;
    has_expect_ = has_sent_;
    previous_sent_ = sequence;
    has_sent_ = true;
  }

 private:
  std::uint16_t previous_sent_ = 0;
  std::uint16_t expect_ = 0;
  std::uint16_t last_echo_ = 0;
  bool has_sent_ = false;
  bool has_expect_ = false;
  bool has_echo_ = false;
};

// One counter per error kind; written by one thread, readable from any (relaxed atomics: each
// counter is exact, a snapshot of several is not one instant).
class LinkErrorCounters {
 public:
  void count(LinkError error) noexcept {
    if (error != LinkError::None) {
      counts_[static_cast<std::size_t>(error)].fetch_add(1, std::memory_order_relaxed);
    }
  }
  [[nodiscard]] std::uint64_t of(LinkError error) const noexcept {
    return counts_[static_cast<std::size_t>(error)].load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t total() const noexcept;

 private:
  std::array<std::atomic<std::uint64_t>, kLinkErrorKinds> counts_{};
};

}  // namespace ebike::link
