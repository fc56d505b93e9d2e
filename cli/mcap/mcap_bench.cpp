// What fovea record's writer thread does per 640x480 BGR stereo frame: serialize the pair, make the
// Foxglove eye images (off / raw / JPEG), and write them into zstd, lz4 or uncompressed chunks.
// Baseline: the pair alone, uncompressed (the cost of the file itself). Frames per second must stay
// well above 30 for the recorder to keep up; mb_per_min is the file size a minute of 30 Hz stereo
// makes. The images are OpenCV's building.jpg and baboon.jpg with noise of sigma 1 grey, as the
// simulated head renders them.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "fovea/msg/cdr.hpp"
#include "foxglove/images.hpp"
#include "mcap/mcap.hpp"

namespace {

using fovea::mcap::Compression;

// Frames differ by their noise, as a camera's do: repeated frames would let zstd match whole
// frames inside a chunk and report sizes no camera gives.
std::unique_ptr<fovea::msg::StereoImage> stereo_frame(int index) {
  auto s = std::make_unique<fovea::msg::StereoImage>();
  s->width(640);
  s->height(480);
  s->encoding(fovea::msg::ENCODING_BGR8);
  cv::RNG rng(static_cast<std::uint64_t>(index) + 1);
  int eye = 0;
  for (const char* name : {"building.jpg", "baboon.jpg"}) {
    static std::map<std::string, cv::Mat> loaded;
    cv::Mat& source = loaded[name];
    if (source.empty()) {
      source = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/" + name, cv::IMREAD_COLOR);
      if (source.empty())
        throw std::runtime_error(std::string("cannot read ") + FOVEA_OPENCV_DATA + "/" + name);
      cv::resize(source, source, cv::Size(640, 480));
    }
    cv::Mat img = source.clone();
    cv::Mat noise(img.size(), CV_16SC3);
    rng.fill(noise, cv::RNG::NORMAL, 0, 1);
    cv::Mat noisy;
    img.convertTo(noisy, CV_16SC3);
    noisy += noise;
    noisy.convertTo(img, CV_8UC3);
    auto& dst = eye++ == 0 ? s->left() : s->right();
    std::memcpy(dst.data(), img.data, 640 * 480 * 3);
  }
  return s;
}

// range(0): compression (0 none, 1 zstd, 2 lz4); range(1): images (0 off: the pair alone, 1 raw:
// the pair and both eyes, 2 jpeg: both eyes as JPEG instead of the pair), as fovea record --images.
void BM_RecordStereoFrame(benchmark::State& state) {
  const auto compression = static_cast<Compression>(state.range(0));
  const int images = static_cast<int>(state.range(1));
  constexpr int kFrames = 32;  // 59 MB: more than a chunk holds, in any mode
  std::vector<std::unique_ptr<fovea::msg::StereoImage>> frames_in;
  for (int i = 0; i < kFrames; ++i) frames_in.push_back(stereo_frame(i));
  const std::string path = "/tmp/fovea-mcap-bench-" + std::to_string(getpid()) + ".mcap";
  std::uint64_t bytes_out = 0, frames = 0;
  {
    fovea::mcap::Writer w(path, {.compression = compression});
    const auto schema = w.add_schema("fovea::msg::StereoImage", "omgidl", std::string("(idl)"));
    const auto channel = w.add_channel(schema, "fovea/head/stereo", "cdr");
    const auto& fs = images == 2 ? fovea::foxglove::compressed_image_schema()
                                 : fovea::foxglove::raw_image_schema();
    const auto eye_schema = w.add_schema(fs.name, fs.encoding, fs.text);
    const std::uint16_t eyes[2] = {w.add_channel(eye_schema, "fovea/head/stereo/left", "cdr"),
                                   w.add_channel(eye_schema, "fovea/head/stereo/right", "cdr")};
    std::vector<std::uint8_t> eye_cdr;
    auto decoded = std::make_unique<fovea::msg::StereoImage>();
    for (auto _ : state) {
      // The recorder gets the pair as DDS carried it and decodes it for the eye images.
      const auto cdr = fovea::msg::to_cdr(*frames_in[frames % kFrames]);
      const std::uint64_t t = 1'000'000'000 + frames * 33'333'333;
      if (images != 2) w.write({channel, static_cast<std::uint32_t>(frames), t, t, cdr});
      if (images != 0) {
        fovea::msg::from_cdr(cdr, *decoded);
        for (int e = 0; e < 2; ++e) {
          fovea::foxglove::EyeImage eye;
          fovea::foxglove::eye_of(
              *decoded, e == 0 ? fovea::foxglove::Eye::left : fovea::foxglove::Eye::right, eye);
          if (images == 2) {
            fovea::foxglove::compressed_image_cdr(eye, 90, eye_cdr);
          } else {
            fovea::foxglove::raw_image_cdr(eye, eye_cdr);
          }
          w.write({eyes[e], static_cast<std::uint32_t>(frames), t, t, eye_cdr});
        }
      }
      ++frames;
    }
    w.close();
    bytes_out = w.bytes_written();
  }
  unlink(path.c_str());
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.counters["mb_per_min"] =
      static_cast<double>(bytes_out) / static_cast<double>(frames) * 30 * 60 / 1e6;
}

BENCHMARK(BM_RecordStereoFrame)
    ->ArgNames({"compression", "images"})
    ->Args({0, 0})  // baseline
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({1, 1})
    ->Args({2, 1})
    ->Args({1, 2})
    ->Args({2, 2})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2);

}  // namespace

BENCHMARK_MAIN();
