// One eye of a stereo pair as Foxglove image messages, checked from the other side: Foxglove's
// OMG IDL parser and deserialiser (node) read the bytes with the schema fovea advertises, and the
// schema's fields match the definition Foxglove publishes.
#include "foxglove/images.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "foxglove/node_client.hpp"

namespace fovea::foxglove {
namespace {

class TempFiles {
 public:
  TempFiles() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "fovea-images-XXXXXX").string();
    dir_ = mkdtemp(tmpl.data());
  }
  ~TempFiles() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  std::string write(const std::string& name, const void* data, std::size_t size) const {
    const std::string p = dir_ + "/" + name;
    std::ofstream(p, std::ios::binary)
        .write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    return p;
  }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  static std::vector<std::uint8_t> read(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }

 private:
  std::string dir_;
};

// A smooth pattern (JPEG keeps it close) that differs between the eyes and the channels.
template <class Stereo>
std::unique_ptr<Stereo> pattern(std::uint32_t w, std::uint32_t h, std::uint8_t encoding) {
  auto s = std::make_unique<Stereo>();
  s->width(w);
  s->height(h);
  s->encoding(encoding);
  s->hdr().stamp_ns(12'345'678'901);
  const char id[] = "head";
  std::copy(id, id + 4, s->hdr().frame_id().begin());
  const int cn = encoding == msg::ENCODING_BGR8 ? 3 : 1;
  for (std::uint32_t y = 0; y < h; ++y) {
    for (std::uint32_t x = 0; x < w; ++x) {
      for (int c = 0; c < cn; ++c) {
        const std::size_t i = (static_cast<std::size_t>(y) * w + x) * cn + c;
        s->left()[i] = static_cast<std::uint8_t>((x * 255 / w + 40 * c) % 256);
        s->right()[i] = static_cast<std::uint8_t>((y * 255 / h + 60 * c) % 256);
      }
    }
  }
  return s;
}

struct Decoded {
  nlohmann::json report;
  std::vector<std::uint8_t> data;
};

Decoded decode(const TempFiles& files, const Schema& schema, const std::vector<std::uint8_t>& cdr) {
  const auto schema_file = files.write("schema.idl", schema.text.data(), schema.text.size());
  const auto cdr_file = files.write("sample.cdr", cdr.data(), cdr.size());
  const auto data_file = files.path("data.bin");
  const auto r = test::run_node("foxglove_image_decode.js",
                                schema.name + " " + schema_file + " " + cdr_file + " " + data_file);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return {r.report, TempFiles::read(data_file)};
}

TEST(FoxgloveImages, RawImageDecodesWithFoxglovesReaderToTheEyesPixels) {
  TempFiles files;
  const auto stereo = pattern<msg::StereoImage>(640, 480, msg::ENCODING_BGR8);
  for (Eye eye : {Eye::left, Eye::right}) {
    EyeImage view;
    ASSERT_TRUE(eye_of(*stereo, eye, view));
    std::vector<std::uint8_t> cdr;
    raw_image_cdr(view, cdr);
    const auto d = decode(files, raw_image_schema(), cdr);
    ASSERT_TRUE(d.report.is_object()) << d.report;
    EXPECT_TRUE(d.report["sameFieldsAsFoxglove"].get<bool>());
    const auto& f = d.report["fields"];
    EXPECT_EQ(f["width"], 640);
    EXPECT_EQ(f["height"], 480);
    EXPECT_EQ(f["step"], 640 * 3);
    EXPECT_EQ(f["encoding"], "bgr8");
    EXPECT_EQ(f["frame_id"], eye == Eye::left ? "head/left" : "head/right");
    EXPECT_EQ(f["timestamp"]["sec"], 12);
    EXPECT_EQ(f["timestamp"]["nsec"], 345'678'901);
    const auto& source = eye == Eye::left ? stereo->left() : stereo->right();
    ASSERT_EQ(d.data.size(), 640u * 480 * 3);
    EXPECT_TRUE(std::equal(d.data.begin(), d.data.end(), source.begin()));
  }
}

TEST(FoxgloveImages, MonoAndHdFramesKeepTheirSizeAndEncoding) {
  TempFiles files;
  const auto mono = pattern<msg::StereoImage>(320, 240, msg::ENCODING_MONO8);
  EyeImage view;
  ASSERT_TRUE(eye_of(*mono, Eye::right, view));
  std::vector<std::uint8_t> cdr;
  raw_image_cdr(view, cdr);
  auto d = decode(files, raw_image_schema(), cdr);
  EXPECT_EQ(d.report["fields"]["encoding"], "mono8");
  EXPECT_EQ(d.report["fields"]["step"], 320);
  ASSERT_EQ(d.data.size(), 320u * 240);
  EXPECT_TRUE(std::equal(d.data.begin(), d.data.end(), mono->right().begin()));

  const auto hd = pattern<msg::StereoImageHD>(1280, 720, msg::ENCODING_BGR8);
  ASSERT_TRUE(eye_of(*hd, Eye::left, view));
  raw_image_cdr(view, cdr);
  d = decode(files, raw_image_schema(), cdr);
  EXPECT_EQ(d.report["fields"]["width"], 1280);
  EXPECT_EQ(d.report["fields"]["height"], 720);
  ASSERT_EQ(d.data.size(), 1280u * 720 * 3);
  EXPECT_TRUE(std::equal(d.data.begin(), d.data.end(), hd->left().begin()));
}

TEST(FoxgloveImages, CompressedImageIsAJpegCloseToTheSource) {
  TempFiles files;
  const auto stereo = pattern<msg::StereoImage>(640, 480, msg::ENCODING_BGR8);
  EyeImage view;
  ASSERT_TRUE(eye_of(*stereo, Eye::left, view));
  std::vector<std::uint8_t> cdr;
  ASSERT_TRUE(compressed_image_cdr(view, 90, cdr));
  const auto d = decode(files, compressed_image_schema(), cdr);
  ASSERT_TRUE(d.report.is_object()) << d.report;
  EXPECT_TRUE(d.report["sameFieldsAsFoxglove"].get<bool>());
  EXPECT_EQ(d.report["fields"]["format"], "jpeg");
  EXPECT_EQ(d.report["fields"]["frame_id"], "head/left");
  EXPECT_LT(d.data.size(), 640u * 480 * 3 / 4) << "a smooth picture compresses well";
  const cv::Mat decoded = cv::imdecode(d.data, cv::IMREAD_COLOR);
  ASSERT_EQ(decoded.cols, 640);
  ASSERT_EQ(decoded.rows, 480);
  const cv::Mat source(480, 640, CV_8UC3, stereo->left().data());
  cv::Mat diff;
  cv::absdiff(decoded, source, diff);
  const cv::Scalar mean = cv::mean(diff);
  for (int c = 0; c < 3; ++c) EXPECT_LT(mean[c], 3.0) << "channel " << c;
}

TEST(FoxgloveImages, BadSamplesAreRefusedNamingTheField) {
  auto stereo = pattern<msg::StereoImage>(64, 48, msg::ENCODING_BGR8);
  EyeImage view;
  std::string error;
  stereo->encoding(7);
  EXPECT_FALSE(eye_of(*stereo, Eye::left, view, &error));
  EXPECT_NE(error.find("'encoding' = 7"), std::string::npos) << error;
  stereo->encoding(msg::ENCODING_BGR8);
  stereo->width(1920);
  stereo->height(1080);
  EXPECT_FALSE(eye_of(*stereo, Eye::left, view, &error));
  EXPECT_NE(error.find("1920 x 1080"), std::string::npos) << error;
  stereo->width(0);
  EXPECT_FALSE(eye_of(*stereo, Eye::left, view, &error));
}

}  // namespace
}  // namespace fovea::foxglove
