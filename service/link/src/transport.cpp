#include "ebike/link/transport.hpp"

namespace ebike::link {

void to_wire_bytes(std::span<const std::uint16_t> words, std::span<std::uint8_t> bytes) noexcept {
  for (std::size_t i = 0; i < words.size() && 2 * i + 1 < bytes.size(); ++i) {
    bytes[2 * i] = static_cast<std::uint8_t>(words[i] >> 8);
    bytes[2 * i + 1] = static_cast<std::uint8_t>(words[i] & 0xFFu);
  }
}

void from_wire_bytes(std::span<const std::uint8_t> bytes, std::span<std::uint16_t> words) noexcept {
  for (std::size_t i = 0; i < words.size() && 2 * i + 1 < bytes.size(); ++i) {
    words[i] =
        static_cast<std::uint16_t>((static_cast<unsigned>(bytes[2 * i]) << 8) | bytes[2 * i + 1]);
  }
}

}  // namespace ebike::link
