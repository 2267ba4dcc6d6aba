#include "ebike/link/spidev_transport.hpp"

#include <gtest/gtest.h>

#include <string>

namespace ebike::link {
namespace {

// No SPI hardware here: what can be checked is every path that does not need a device.
class SpidevTransportTest : public ::testing::Test {};

TEST_F(SpidevTransportTest, MissingDeviceNamesThePath) {
  // GIVEN a spidev path that does not exist WHEN opened THEN open fails with an error naming the path, the call and the errno text
  SpidevTransport spi;
  SpidevConfig config;
  config.path = "/dev/spidev9.7-does-not-exist";
  std::string error;
  EXPECT_FALSE(spi.open(config, error));
  EXPECT_FALSE(spi.is_open());
  EXPECT_NE(error.find("/dev/spidev9.7-does-not-exist"), std::string::npos) << error;
  EXPECT_NE(error.find("open()"), std::string::npos) << error;
  EXPECT_NE(error.find("No such file"), std::string::npos) << error;
}

TEST_F(SpidevTransportTest, NonSpiDeviceFailsAtTheFirstIoctl) {
  // GIVEN /dev/null, which opens but is no SPI device WHEN opened THEN the mode ioctl fails, the error says so with the path, and the transport stays closed
  SpidevTransport spi;
  SpidevConfig config;
  config.path = "/dev/null";
  std::string error;
  EXPECT_FALSE(spi.open(config, error));
  EXPECT_FALSE(spi.is_open());
  EXPECT_NE(error.find("/dev/null"), std::string::npos) << error;
  EXPECT_NE(error.find("SPI_IOC_WR_MODE"), std::string::npos) << error;
}

TEST_F(SpidevTransportTest, BadSettingsAreRefusedBeforeOpening) {
  // GIVEN 12 bits per word, or mode 4 WHEN opened THEN each is refused with a message naming the setting
  SpidevTransport spi;
  SpidevConfig config;
  config.path = "/dev/null";
  config.bits_per_word = 12;
  std::string error;
  EXPECT_FALSE(spi.open(config, error));
  EXPECT_NE(error.find("bits_per_word"), std::string::npos) << error;
  config.bits_per_word = 8;
  config.mode = 4;
  EXPECT_FALSE(spi.open(config, error));
  EXPECT_NE(error.find("mode"), std::string::npos) << error;
}

TEST_F(SpidevTransportTest, TransferOnAClosedTransportIsAnIoError) {
  // GIVEN a transport never opened WHEN a frame is transferred THEN it fails at once with Io
  SpidevTransport spi;
  FrameWords tx{};
  FrameWords rx{};
  EXPECT_FALSE(spi.transfer(tx, rx));
  EXPECT_EQ(spi.last_error(), LinkError::Io);
}

}  // namespace
}  // namespace ebike::link
