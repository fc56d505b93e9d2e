// The two eyes of a StereoImage sample as cv::Mat views of its memory (no copy), for the adapters
// that read the raw pair (patch_tracker, finder).
#pragma once

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>

#include "fovea/component.hpp"

namespace fovea::components {

/// Views of `image`'s left and right eye: CV_8UC3 for BGR8, CV_8UC1 for MONO8. False (the sample
/// is to be rejected) for another encoding, an empty size, or a size its buffers cannot hold.
inline bool stereo_views(const msg::StereoImage& image, cv::Mat& left, cv::Mat& right) noexcept {
  const std::uint32_t w = image.width();
  const std::uint32_t h = image.height();
  const bool bgr = image.encoding() == msg::ENCODING_BGR8;
  const int cn = bgr ? 3 : 1;
  if ((!bgr && image.encoding() != msg::ENCODING_MONO8) || w == 0 || h == 0 ||
      static_cast<std::size_t>(w) * h * cn > image.left().size()) {
    return false;
  }
  const int type = bgr ? CV_8UC3 : CV_8UC1;
  left = cv::Mat(static_cast<int>(h), static_cast<int>(w), type,
                 const_cast<std::uint8_t*>(image.left().data()));
  right = cv::Mat(static_cast<int>(h), static_cast<int>(w), type,
                  const_cast<std::uint8_t*>(image.right().data()));
  return true;
}

}  // namespace fovea::components
