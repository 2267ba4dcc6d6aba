#include "ebike/link/frame.hpp"

#include <cmath>
#include <numbers>

namespace ebike::link {
namespace {

// Word positions (docs/link.md).
namespace mw {
inline constexpr std::size_t kStart = 0, kSequence = 1, kTorque = 2, kFlags = 3, kCrc = 11;
}
namespace sw {
inline constexpr std::size_t kStart = 0, kEcho = 1, kPedalTorque = 2, kPedalAdc = 3, kAngle = 4,
                             kCadence = 5, kWheelSpeed = 6, kAppliedTorque = 7, kFlags = 8,
                             kInterrupts = 9, kStatus = 10, kCrc = 11;
}
static_assert(mw::kCrc == kFrameWords - 1 && sw::kCrc == kFrameWords - 1);

constexpr std::array<std::uint16_t, 256> make_crc_table() noexcept {
  std::array<std::uint16_t, 256> table{};
  for (unsigned i = 0; i < 256; ++i) {
    unsigned crc = i << 8;
    for (int bit = 0; bit < 8; ++bit) {
      crc = ((crc & 0x8000u) != 0 ? (crc << 1) ^ 0x1021u : crc << 1) & 0xFFFFu;
    }
    table[i] = static_cast<std::uint16_t>(crc);
  }
  return table;
}
constexpr std::array<std::uint16_t, 256> kCrcTable = make_crc_table();

constexpr std::uint16_t crc_byte(std::uint16_t crc, std::uint8_t byte) noexcept {
  const unsigned c = crc;
  return static_cast<std::uint16_t>((c << 8) ^ kCrcTable[((c >> 8) ^ byte) & 0xFFu]);
}

std::uint16_t as_word(std::int16_t q) noexcept { return static_cast<std::uint16_t>(q); }
std::int16_t as_signed(std::uint16_t w) noexcept { return static_cast<std::int16_t>(w); }

LinkError check_envelope(std::span<const std::uint16_t> words, std::uint16_t start) noexcept {
  if (words.size() != kFrameWords) return LinkError::BadLength;
  if (words[0] != start) return LinkError::BadStartWord;
  if (crc16_words(words.first(kFrameWords - 1)) != words[kFrameWords - 1]) {
    return LinkError::BadCrc;
  }
  return LinkError::None;
}

}  // namespace

const char* to_string(LinkError error) noexcept {
  switch (error) {
    case LinkError::None:
      return "none";
    case LinkError::BadLength:
      return "length";
    case LinkError::BadStartWord:
      return "start";
    case LinkError::BadCrc:
      return "crc";
    case LinkError::RepeatedSequence:
      return "repeated";
    case LinkError::OutOfOrderSequence:
      return "out_of_order";
    case LinkError::Timeout:
      return "timeout";
    case LinkError::Io:
      return "io";
  }
  return "unknown";
}

std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes) noexcept {
  std::uint16_t crc = 0xFFFF;
  for (const std::uint8_t b : bytes) crc = crc_byte(crc, b);
  return crc;
}

std::uint16_t crc16_words(std::span<const std::uint16_t> words) noexcept {
  std::uint16_t crc = 0xFFFF;
  for (const std::uint16_t w : words) {
    crc = crc_byte(crc, static_cast<std::uint8_t>(w >> 8));
    crc = crc_byte(crc, static_cast<std::uint8_t>(w & 0xFFu));
  }
  return crc;
}

std::int16_t to_q(double value, double lsb) noexcept {
  if (std::isnan(value)) return 0;
  const double counts = std::round(value / lsb);
  if (counts >= 32767.0) return 32767;
  if (counts <= -32768.0) return -32768;
  return static_cast<std::int16_t>(counts);
}

double from_q(std::int16_t q, double lsb) noexcept { return static_cast<double>(q) * lsb; }

std::uint16_t to_binary_angle(double angle_rad) noexcept {
  if (!std::isfinite(angle_rad)) return 0;
  const double turns = angle_rad / (2.0 * std::numbers::pi);
  const double frac = turns - std::floor(turns);  // [0, 1)
  const auto counts = static_cast<std::uint32_t>(std::lround(frac * kAngleCountsPerTurn));
  return static_cast<std::uint16_t>(counts & 0xFFFFu);  // 1.0 turn wraps to 0
}

double from_binary_angle(std::uint16_t angle) noexcept {
  return static_cast<double>(angle) * (2.0 * std::numbers::pi / kAngleCountsPerTurn);
}

void encode(const MasterFrame& frame, std::span<std::uint16_t, kFrameWords> out) noexcept {
  for (auto& w : out) w = 0;  // reserved words 4..10 go as zero
  out[mw::kStart] = kMasterStartWord;
  out[mw::kSequence] = frame.sequence;
  out[mw::kTorque] = as_word(to_q(frame.motor_torque_nm, kMotorTorqueLsbNm));
  out[mw::kFlags] = static_cast<std::uint16_t>((frame.enable ? master_flag::kEnable : 0u) |
                                               (frame.brake ? master_flag::kBrake : 0u));
  out[mw::kCrc] = crc16_words(std::span<const std::uint16_t>(out).first(kFrameWords - 1));
}

void encode(const SlaveFrame& frame, std::span<std::uint16_t, kFrameWords> out) noexcept {
  out[sw::kStart] = kSlaveStartWord;
  out[sw::kEcho] = frame.echoed_sequence;
  out[sw::kPedalTorque] = as_word(to_q(frame.pedal_torque_nm, kPedalTorqueLsbNm));
  out[sw::kPedalAdc] = frame.pedal_torque_adc;
  out[sw::kAngle] = to_binary_angle(frame.crank_angle_rad);
  out[sw::kCadence] = as_word(to_q(frame.cadence_rad_s, kCadenceLsbRadS));
  out[sw::kWheelSpeed] = as_word(to_q(frame.wheel_speed_mps, kWheelSpeedLsbMps));
  out[sw::kAppliedTorque] = as_word(to_q(frame.applied_motor_torque_nm, kMotorTorqueLsbNm));
  out[sw::kFlags] = static_cast<std::uint16_t>((frame.brake ? slave_flag::kBrake : 0u) |
                                               (frame.walk ? slave_flag::kWalk : 0u) |
                                               (frame.fault ? slave_flag::kFault : 0u));
  out[sw::kInterrupts] = frame.interrupts_since_last_frame;
  out[sw::kStatus] = frame.status;
  out[sw::kCrc] = crc16_words(std::span<const std::uint16_t>(out).first(kFrameWords - 1));
}

LinkError decode(std::span<const std::uint16_t> words, MasterFrame& out) noexcept {
  const LinkError e = check_envelope(words, kMasterStartWord);
  if (e != LinkError::None) return e;
  out.sequence = words[mw::kSequence];
  out.motor_torque_nm = from_q(as_signed(words[mw::kTorque]), kMotorTorqueLsbNm);
  out.enable = (words[mw::kFlags] & master_flag::kEnable) != 0;
  out.brake = (words[mw::kFlags] & master_flag::kBrake) != 0;
  return LinkError::None;
}

LinkError decode(std::span<const std::uint16_t> words, SlaveFrame& out) noexcept {
  const LinkError e = check_envelope(words, kSlaveStartWord);
  if (e != LinkError::None) return e;
  out.echoed_sequence = words[sw::kEcho];
  out.pedal_torque_nm = from_q(as_signed(words[sw::kPedalTorque]), kPedalTorqueLsbNm);
  out.pedal_torque_adc = words[sw::kPedalAdc];
  out.crank_angle_rad = from_binary_angle(words[sw::kAngle]);
  out.cadence_rad_s = from_q(as_signed(words[sw::kCadence]), kCadenceLsbRadS);
  out.wheel_speed_mps = from_q(as_signed(words[sw::kWheelSpeed]), kWheelSpeedLsbMps);
  out.applied_motor_torque_nm = from_q(as_signed(words[sw::kAppliedTorque]), kMotorTorqueLsbNm);
  out.brake = (words[sw::kFlags] & slave_flag::kBrake) != 0;
  out.walk = (words[sw::kFlags] & slave_flag::kWalk) != 0;
  out.fault = (words[sw::kFlags] & slave_flag::kFault) != 0;
  out.interrupts_since_last_frame = words[sw::kInterrupts];
  out.status = words[sw::kStatus];
  return LinkError::None;
}

LinkError SequenceTracker::check(std::uint16_t sequence) const noexcept {
  if (!has_last_) return LinkError::None;
  const auto step = static_cast<std::uint16_t>(sequence - last_);
  if (step == 0) return LinkError::RepeatedSequence;
  if (step >= 0x8000u) return LinkError::OutOfOrderSequence;
  return LinkError::None;
}

LinkError EchoChecker::check(std::uint16_t echoed) const noexcept {
  if (!has_expect_) return LinkError::None;
  if (echoed == expect_) return LinkError::None;
  if (has_echo_ && echoed == last_echo_) return LinkError::RepeatedSequence;
  return LinkError::OutOfOrderSequence;
}

std::uint64_t LinkErrorCounters::total() const noexcept {
  std::uint64_t sum = 0;
  for (const auto& c : counts_) sum += c.load(std::memory_order_relaxed);
  return sum;
}

}  // namespace ebike::link
