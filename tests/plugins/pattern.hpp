#pragma once
// The test pattern shared by test_pattern_camera and test_image_sink: every byte of a frame is a
// function of the frame's sequence number, so a sink can prove a frame arrived whole and unaltered.

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "fovea/msg/messages.hpp"

namespace fovea::test {

inline std::uint8_t pattern_byte(std::uint64_t seq, std::size_t row, bool right) {
  return static_cast<std::uint8_t>(seq * 7 + row * 3 + (right ? 101 : 0));
}

inline void fill_pattern(msg::StereoImage& img, std::uint64_t seq, std::uint32_t width, std::uint32_t height) {
  img.width(width);
  img.height(height);
  img.encoding(msg::ENCODING_BGR8);
  const std::size_t row_bytes = static_cast<std::size_t>(width) * 3;
  for (std::size_t r = 0; r < height; ++r) {
    std::memset(img.left().data() + r * row_bytes, pattern_byte(seq, r, false), row_bytes);
    std::memset(img.right().data() + r * row_bytes, pattern_byte(seq, r, true), row_bytes);
  }
}

/// Checks the first and last byte of every row of both eyes.
inline bool check_pattern(const msg::StereoImage& img, std::uint64_t seq) {
  const std::size_t row_bytes = static_cast<std::size_t>(img.width()) * 3;
  if (row_bytes == 0 || img.height() == 0 || row_bytes * img.height() > img.left().size()) return false;
  for (std::size_t r = 0; r < img.height(); ++r) {
    const std::size_t a = r * row_bytes, b = a + row_bytes - 1;
    if (img.left()[a] != pattern_byte(seq, r, false) || img.left()[b] != pattern_byte(seq, r, false) ||
        img.right()[a] != pattern_byte(seq, r, true) || img.right()[b] != pattern_byte(seq, r, true)) {
      return false;
    }
  }
  return true;
}

}  // namespace fovea::test
