#include "foxglove/images.hpp"

#include <algorithm>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace fovea::foxglove {
namespace {

// Foxglove's foxglove/Time.idl, RawImage.idl and CompressedImage.idl (field names, types and
// order as published), concatenated so that the text needs no #include.
constexpr const char* kTimeIdl = R"(
// A timestamp composed of seconds and nanoseconds
struct Time {
  // The number of seconds since a user-defined epoch
  uint32 sec;

  // The number of nanoseconds since the sec value
  uint32 nsec;
};
)";

constexpr const char* kRawImageIdl = R"(
// A raw image
struct RawImage {
  // Timestamp of image
  Time timestamp;

  // Frame of reference for the image
  string frame_id;

  // Image width in pixels
  uint32 width;

  // Image height in pixels
  uint32 height;

  // Encoding of the raw image data (fovea sends bgr8 or mono8)
  string encoding;

  // Byte length of a single row
  uint32 step;

  // Raw image data
  sequence<uint8> data;
};
)";

constexpr const char* kCompressedImageIdl = R"(
// A compressed image
struct CompressedImage {
  // Timestamp of image
  Time timestamp;

  // Frame of reference for the image
  string frame_id;

  // Compressed image data
  sequence<uint8> data;

  // Image format (fovea sends jpeg)
  string format;
};
)";

std::string idl_module(const char* type) {
  return std::string("module foxglove {\n") + kTimeIdl + type + "\n};\n";
}

// Little-endian CDR (XCDR1, as Foxglove's CdrReader reads it): each primitive aligned to its size,
// counted from the end of the 4-byte encapsulation header.
class CdrWriter {
 public:
  explicit CdrWriter(std::vector<std::uint8_t>& out) : out_(out) {
    out_.clear();
    out_.insert(out_.end(), {0x00, 0x01, 0x00, 0x00});  // CDR_LE, options 0
  }
  void u32(std::uint32_t v) {
    align(4);
    for (int i = 0; i < 4; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void string(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));  // the length counts the terminating NUL
    out_.insert(out_.end(), s.begin(), s.end());
    out_.push_back(0);
  }
  void octets(std::span<const std::uint8_t> bytes) {
    u32(static_cast<std::uint32_t>(bytes.size()));
    const std::size_t at = out_.size();
    out_.resize(at + bytes.size());
    if (!bytes.empty()) std::memcpy(out_.data() + at, bytes.data(), bytes.size());
  }
  void time(std::int64_t stamp_ns) {
    const std::int64_t ns = std::max<std::int64_t>(stamp_ns, 0);
    u32(static_cast<std::uint32_t>(ns / 1'000'000'000));
    u32(static_cast<std::uint32_t>(ns % 1'000'000'000));
  }
  void reserve(std::size_t n) { out_.reserve(n); }

 private:
  void align(std::size_t n) {
    while ((out_.size() - 4) % n != 0) out_.push_back(0);
  }
  std::vector<std::uint8_t>& out_;
};

template <class Stereo>
bool eye_of_impl(const Stereo& stereo, Eye eye, EyeImage& out, std::string* error) {
  const std::uint8_t encoding = stereo.encoding();
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (encoding != msg::ENCODING_BGR8 && encoding != msg::ENCODING_MONO8) {
    return fail("field 'encoding' = " + std::to_string(encoding) + " is not ENCODING_BGR8 (" +
                std::to_string(msg::ENCODING_BGR8) + ") or ENCODING_MONO8 (" +
                std::to_string(msg::ENCODING_MONO8) + ")");
  }
  const auto& pixels = eye == Eye::left ? stereo.left() : stereo.right();
  const std::size_t cn = encoding == msg::ENCODING_BGR8 ? 3 : 1;
  const std::size_t bytes = static_cast<std::size_t>(stereo.width()) * stereo.height() * cn;
  if (stereo.width() == 0 || stereo.height() == 0 || bytes > pixels.size()) {
    return fail("fields 'width' x 'height' = " + std::to_string(stereo.width()) + " x " +
                std::to_string(stereo.height()) + " x " + std::to_string(cn) +
                " channels: must be non-zero and fit the " + std::to_string(pixels.size()) +
                " bytes of an eye");
  }
  const auto& id = stereo.hdr().frame_id();
  const std::string frame(id.data(), strnlen(id.data(), id.size()));
  const char* side = eye == Eye::left ? "left" : "right";
  out.stamp_ns = stereo.hdr().stamp_ns();
  out.frame_id = frame.empty() ? std::string(side) : frame + "/" + side;
  out.width = stereo.width();
  out.height = stereo.height();
  out.encoding = encoding;
  out.pixels = std::span<const std::uint8_t>(pixels.data(), bytes);
  return true;
}

}  // namespace

const Schema& raw_image_schema() {
  static const Schema schema{"foxglove::RawImage", "omgidl", idl_module(kRawImageIdl)};
  return schema;
}

const Schema& compressed_image_schema() {
  static const Schema schema{"foxglove::CompressedImage", "omgidl",
                             idl_module(kCompressedImageIdl)};
  return schema;
}

bool eye_of(const msg::StereoImage& stereo, Eye eye, EyeImage& out, std::string* error) {
  return eye_of_impl(stereo, eye, out, error);
}

bool eye_of(const msg::StereoImageHD& stereo, Eye eye, EyeImage& out, std::string* error) {
  return eye_of_impl(stereo, eye, out, error);
}

std::string_view foxglove_encoding(std::uint8_t fovea_encoding) {
  return fovea_encoding == msg::ENCODING_BGR8 ? "bgr8" : "mono8";
}

void raw_image_cdr(const EyeImage& eye, std::vector<std::uint8_t>& out) {
  CdrWriter w(out);
  w.reserve(64 + eye.frame_id.size() + eye.pixels.size());
  w.time(eye.stamp_ns);
  w.string(eye.frame_id);
  w.u32(eye.width);
  w.u32(eye.height);
  w.string(foxglove_encoding(eye.encoding));
  w.u32(eye.width * static_cast<std::uint32_t>(eye.channels()));
  w.octets(eye.pixels);
}

bool compressed_image_cdr(const EyeImage& eye, int quality, std::vector<std::uint8_t>& out) {
  const cv::Mat image(static_cast<int>(eye.height), static_cast<int>(eye.width),
                      eye.channels() == 3 ? CV_8UC3 : CV_8UC1,
                      const_cast<std::uint8_t*>(eye.pixels.data()));
  // thread_local: the encoder's buffer is reused from frame to frame on each converting thread.
  thread_local std::vector<std::uint8_t> jpeg;
  jpeg.clear();
  try {
    if (!cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, std::clamp(quality, 1, 100)}))
      return false;
  } catch (const cv::Exception&) {
    return false;
  }
  CdrWriter w(out);
  w.reserve(64 + eye.frame_id.size() + jpeg.size());
  w.time(eye.stamp_ns);
  w.string(eye.frame_id);
  w.octets(jpeg);
  w.string("jpeg");
  return true;
}

}  // namespace fovea::foxglove
