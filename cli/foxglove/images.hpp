#pragma once
// One eye of a fovea stereo pair as the image messages Foxglove's Image panel shows:
// foxglove.RawImage and foxglove.CompressedImage (JPEG), serialized as CDR exactly as Foxglove's
// OMG IDL schemas (@foxglove/schemas, foxglove-sdk schemas/omgidl/foxglove/) define them, with
// the self-contained IDL text to advertise or record next to them. No DDS: the bridge and the MCAP
// recorder both use it.
//
//   fovea::foxglove::EyeImage eye;
//   std::string error;
//   if (fovea::foxglove::eye_of(stereo, fovea::foxglove::Eye::left, eye, &error)) {
//     std::vector<std::uint8_t> cdr;
//     fovea::foxglove::raw_image_cdr(eye, cdr);  // publish under raw_image_schema()
//   }

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "fovea/msg/messages.hpp"

namespace fovea::foxglove {

enum class Eye { left, right };

/// A schema as a channel or MCAP Schema record carries it.
struct Schema {
  std::string name;      ///< the root type's IDL name, e.g. "foxglove::RawImage"
  std::string encoding;  ///< "omgidl"
  std::string text;      ///< self-contained OMG IDL (foxglove::Time declared first), no #include
};

/// foxglove::RawImage {Time timestamp; string frame_id; uint32 width; uint32 height;
/// string encoding; uint32 step; sequence<uint8> data}.
const Schema& raw_image_schema();
/// foxglove::CompressedImage {Time timestamp; string frame_id; sequence<uint8> data;
/// string format}.
const Schema& compressed_image_schema();

/// One eye of a stereo sample: a view of the sample's memory, valid while the sample is.
struct EyeImage {
  std::int64_t stamp_ns = 0;  ///< the pair's hdr.stamp_ns
  std::string frame_id;       ///< "<hdr.frame_id>/left" or ".../right" ("left" without one)
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint8_t encoding = 0;             ///< msg::ENCODING_BGR8 or msg::ENCODING_MONO8
  std::span<const std::uint8_t> pixels;  ///< width * height * channels bytes, row-major

  int channels() const { return encoding == msg::ENCODING_BGR8 ? 3 : 1; }
};

/// The eye of `stereo`. False, with `error` (when given) naming the field and what would be
/// valid, for an unknown encoding, a zero size or a size larger than the sample's arrays hold.
bool eye_of(const msg::StereoImage& stereo, Eye eye, EyeImage& out, std::string* error = nullptr);
bool eye_of(const msg::StereoImageHD& stereo, Eye eye, EyeImage& out, std::string* error = nullptr);

/// Foxglove's name of a fovea pixel encoding: "bgr8" or "mono8".
std::string_view foxglove_encoding(std::uint8_t fovea_encoding);

/// `eye` as a foxglove::RawImage sample (little-endian CDR with its encapsulation header) in
/// `out`, whose capacity is reused.
void raw_image_cdr(const EyeImage& eye, std::vector<std::uint8_t>& out);

/// `eye` compressed to JPEG (OpenCV, `quality` 1-100) as a foxglove::CompressedImage sample in
/// `out`. False when OpenCV cannot encode it.
bool compressed_image_cdr(const EyeImage& eye, int quality, std::vector<std::uint8_t>& out);

}  // namespace fovea::foxglove
