// The link over Linux spidev on the Raspberry Pi master (/dev/spidevB.C): one SPI_IOC_MESSAGE
// full-duplex transfer per tick.
//
// Conventions
// - open() runs on the management thread: opens the device, sets mode, bits per word and the
//   maximum speed with ioctl, and reads them back; errors name the path and the failing call.
// - transfer() runs on the control thread: builds one spi_ioc_transfer on the stack and issues
//   one ioctl (no allocation). The ioctl blocks only for the transfer itself:
//   kFrameBytes × 8 bits at speed_hz (192 µs at 1 MHz), which the tick budget must include.
// - bits_per_word 8 (the Pi's controller; words go as two bytes MSB first, which a 16-bit SPI
//   slave shifts as one word) or 16 (the kernel then takes native uint16 buffers).
#pragma once

#include <cstdint>
#include <string>

#include "ebike/link/transport.hpp"

namespace ebike::link {

struct SpidevConfig {
  std::string path = "/dev/spidev0.0";
  std::uint32_t speed_hz = 1'000'000;
  std::uint8_t mode = 0;  // SPI_MODE_0..3 (CPOL/CPHA); must match the slave's SPI setup
  std::uint8_t bits_per_word = 8;
};

class SpidevTransport final : public Transport {
 public:
  SpidevTransport() = default;
  ~SpidevTransport() override;

  // False with `error` set on failure (the transport stays closed).
  [[nodiscard]] bool open(const SpidevConfig& config, std::string& error);
  void close() noexcept;
  [[nodiscard]] bool is_open() const noexcept { return fd_ >= 0; }

  [[nodiscard]] bool transfer(std::span<const std::uint16_t> tx,
                              std::span<std::uint16_t> rx) noexcept override;
  [[nodiscard]] LinkError last_error() const noexcept override { return last_error_; }
  [[nodiscard]] const char* name() const noexcept override { return "spidev"; }

 private:
  int fd_ = -1;
  std::uint32_t speed_hz_ = 0;
  std::uint8_t bits_per_word_ = 8;
  LinkError last_error_ = LinkError::None;
};

}  // namespace ebike::link
