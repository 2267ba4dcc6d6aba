#include "ebike/link/spidev_transport.hpp"

#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <linux/spi/spidev.h>
#include <sys/ioctl.h>
#include <unistd.h>

namespace ebike::link {
namespace {

std::string describe(const std::string& path, const char* call) {
  return "spidev '" + path + "': " + call + ": " + std::strerror(errno);
}

}  // namespace

SpidevTransport::~SpidevTransport() { close(); }

void SpidevTransport::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SpidevTransport::open(const SpidevConfig& config, std::string& error) {
  close();
  if (config.bits_per_word != 8 && config.bits_per_word != 16) {
    error = "spidev '" + config.path + "': bits_per_word must be 8 or 16, not " +
            std::to_string(config.bits_per_word);
    return false;
  }
  if (config.mode > 3 || config.speed_hz == 0) {
    error = "spidev '" + config.path + "': mode must be 0..3 and speed_hz > 0";
    return false;
  }
  const int fd = ::open(config.path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    error = describe(config.path, "open()");
    return false;
  }
  std::uint8_t mode = config.mode;
  std::uint8_t bits = config.bits_per_word;
  std::uint32_t speed = config.speed_hz;
  const char* failed = nullptr;
  if (ioctl(fd, SPI_IOC_WR_MODE, &mode) != 0) {
    failed = "ioctl(SPI_IOC_WR_MODE)";
  } else if (ioctl(fd, SPI_IOC_WR_BITS_PER_WORD, &bits) != 0) {
    failed = "ioctl(SPI_IOC_WR_BITS_PER_WORD)";
  } else if (ioctl(fd, SPI_IOC_WR_MAX_SPEED_HZ, &speed) != 0) {
    failed = "ioctl(SPI_IOC_WR_MAX_SPEED_HZ)";
  } else if (ioctl(fd, SPI_IOC_RD_MODE, &mode) != 0 ||
             ioctl(fd, SPI_IOC_RD_BITS_PER_WORD, &bits) != 0 ||
             ioctl(fd, SPI_IOC_RD_MAX_SPEED_HZ, &speed) != 0) {
    failed = "ioctl(SPI_IOC_RD_*)";
  }
  if (failed != nullptr) {
    error = describe(config.path, failed);
    ::close(fd);
    return false;
  }
  if (mode != config.mode || bits != config.bits_per_word) {
    error = "spidev '" + config.path + "': the driver kept mode " + std::to_string(mode) + ", " +
            std::to_string(bits) + " bits per word";
    ::close(fd);
    return false;
  }
  fd_ = fd;
  speed_hz_ = config.speed_hz;
  bits_per_word_ = config.bits_per_word;
  return true;
}

bool SpidevTransport::transfer(std::span<const std::uint16_t> tx,
                               std::span<std::uint16_t> rx) noexcept {
  last_error_ = LinkError::None;
  if (fd_ < 0 || tx.size() != rx.size() || tx.size() > kMaxTransferWords) {
    last_error_ = LinkError::Io;
    return false;
  }
  std::uint8_t tx_bytes[2 * kMaxTransferWords];
  std::uint8_t rx_bytes[2 * kMaxTransferWords];
  const std::size_t bytes = 2 * tx.size();
  spi_ioc_transfer message{};
  if (bits_per_word_ == 8) {
    to_wire_bytes(tx, std::span<std::uint8_t>(tx_bytes, bytes));
    message.tx_buf = reinterpret_cast<std::uintptr_t>(tx_bytes);
    message.rx_buf = reinterpret_cast<std::uintptr_t>(rx_bytes);
  } else {
    // 16-bit words: the driver shifts each native uint16 MSB first.
    message.tx_buf = reinterpret_cast<std::uintptr_t>(tx.data());
    message.rx_buf = reinterpret_cast<std::uintptr_t>(rx.data());
  }
  message.len = static_cast<std::uint32_t>(bytes);
  message.speed_hz = speed_hz_;
  message.bits_per_word = bits_per_word_;
  message.cs_change = 0;  // chip select frames the whole message: the slave's frame boundary
  if (ioctl(fd_, SPI_IOC_MESSAGE(1), &message) < 0) {
    last_error_ = LinkError::Io;
    return false;
  }
  if (bits_per_word_ == 8) from_wire_bytes(std::span<const std::uint8_t>(rx_bytes, bytes), rx);
  return true;
}

}  // namespace ebike::link
