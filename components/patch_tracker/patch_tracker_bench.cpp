// The patch tracker on a 640x480 stereo pair (baboon, moved a few px each frame), BGR8 and MONO8,
// against one cv::matchTemplate of the full-resolution template over the same search region (the
// search the coarse-to-fine scheme replaces) in the same run.
#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "patch_tracker/patch_tracker.hpp"

namespace {

using fovea::patch_tracker::Config;
using fovea::patch_tracker::PatchTracker;

std::vector<cv::Mat> frames(bool grey) {
  cv::Mat baboon = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/baboon.jpg", cv::IMREAD_COLOR);
  cv::resize(baboon, baboon, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  if (grey) cv::cvtColor(baboon, baboon, cv::COLOR_BGR2GRAY);
  std::vector<cv::Mat> out;
  for (int k = 0; k < 8; ++k) {  // a small circle, as a pursued target's slip
    const cv::Matx23d t(1, 0, 3.0 * std::cos(k * 0.8), 0, 1, 3.0 * std::sin(k * 0.8));
    cv::Mat m;
    cv::warpAffine(baboon, m, t, baboon.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    out.push_back(m);
  }
  return out;
}

void BM_PatchTrackerPair(benchmark::State& state) {
  const auto f = frames(state.range(0) == 1);
  PatchTracker t{Config{}};
  t.track(f[0], f[0]);
  std::size_t k = 0;
  for (auto _ : state) {
    const cv::Mat& m = f[++k % f.size()];
    auto r = t.track(m, m);
    benchmark::DoNotOptimize(r);
  }
}

// Baseline: one eye's full-resolution search, one cv::matchTemplate over the same region.
void BM_FullResolutionSearchOneEye(benchmark::State& state) {
  const auto f = frames(true);
  const Config c;
  const int p = c.patch_px, s = c.search_px;
  const cv::Mat tpl = f[0](cv::Rect(320 - p / 2, 240 - p / 2, p, p)).clone();
  const cv::Rect roi(320 - p / 2 - s, 240 - p / 2 - s, p + 2 * s, p + 2 * s);
  cv::Mat result;
  std::size_t k = 0;
  for (auto _ : state) {
    cv::matchTemplate(f[++k % f.size()](roi), tpl, result, cv::TM_CCOEFF_NORMED);
    benchmark::DoNotOptimize(result.data);
  }
}

BENCHMARK(BM_PatchTrackerPair)->Arg(3)->Arg(1)->ArgName("channels")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FullResolutionSearchOneEye)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
