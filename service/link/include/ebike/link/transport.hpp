// How a link frame gets to the motor controller and its reply back: one full-duplex exchange
// of equal-length word buffers, as SPI does it.
//
// Conventions
// - transfer() runs on the control thread once per tick: no allocation, no unbounded wait.
//   It returns false on any failure and then last_error() says which (Timeout or Io); rx is
//   unspecified after a failure.
// - tx.size() == rx.size() ≤ kMaxTransferWords.
// - Opening (a device, a socket) happens before, on the management thread; errors there are
//   strings naming the path and the failing call.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "ebike/link/frame.hpp"

namespace ebike::link {

inline constexpr std::size_t kMaxTransferWords = 32;

class Transport {
 public:
  virtual ~Transport() = default;
  Transport() = default;
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  [[nodiscard]] virtual bool transfer(std::span<const std::uint16_t> tx,
                                      std::span<std::uint16_t> rx) noexcept = 0;
  [[nodiscard]] virtual LinkError last_error() const noexcept = 0;
  [[nodiscard]] virtual const char* name() const noexcept = 0;
};

// Words to bytes MSB first and back (the byte wires: spidev at 8 bits per word, streams).
void to_wire_bytes(std::span<const std::uint16_t> words, std::span<std::uint8_t> bytes) noexcept;
void from_wire_bytes(std::span<const std::uint8_t> bytes, std::span<std::uint16_t> words) noexcept;

}  // namespace ebike::link
