// Disparity per method at the default geometry and at 252 sectors x 152 rings, against the plain
// scalar reference, on a VGA photograph pair (right = left shifted by 10 px).
#include <benchmark/benchmark.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "disparity/disparity.hpp"

namespace {

using fovea::disparity::Config;
using fovea::disparity::Estimator;
using fovea::disparity::Method;

struct Pair {
  cv::Mat left, right;
};

Pair vga_pair() {
  cv::Mat image = cv::imread(FOVEA_OPENCV_DATA "/fruits.jpg", cv::IMREAD_COLOR);
  if (image.empty()) return {};
  cv::resize(image, image, {640, 480}, 0, 0, cv::INTER_AREA);
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, -10, 0, 1, 0);
  cv::Mat right;
  cv::warpAffine(image, right, m, image.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return {image, right};
}

Config config_of(const benchmark::State& state) {
  Config c;
  c.method = static_cast<Method>(state.range(0));
  if (state.range(1) != 0) {
    c.geometry.sectors = 252;
    c.geometry.rings = 112;  // + 40 linear foveal rings = 152
  }
  return c;
}

// Maps both views and matches: the whole per-frame cost.
void BM_Estimate(benchmark::State& state) {
  const Pair p = vga_pair();
  if (p.left.empty()) {
    state.SkipWithError("fruits.jpg not found");
    return;
  }
  Estimator estimator(640, 480, config_of(state));
  for (auto _ : state) benchmark::DoNotOptimize(estimator.estimate(p.left, p.right).disparity_px);
  state.counters["cells"] = estimator.retina().cells();
  state.counters["matchable"] = estimator.matchable_cells();
}

// Matching only, on precomputed maps: 60 channels plus the refinement.
void BM_EstimateMaps(benchmark::State& state) {
  const Pair p = vga_pair();
  if (p.left.empty()) {
    state.SkipWithError("fruits.jpg not found");
    return;
  }
  Estimator estimator(640, 480, config_of(state));
  cv::Mat lm;
  cv::Mat rm;
  estimator.retina().map(p.left, lm);
  estimator.retina().map(p.right, rm);
  for (auto _ : state) benchmark::DoNotOptimize(estimator.estimate_maps(lm, rm).disparity_px);
}

// The scalar two-pass reference over the same 60 channels (no refinement).
void BM_Reference(benchmark::State& state) {
  const Pair p = vga_pair();
  if (p.left.empty()) {
    state.SkipWithError("fruits.jpg not found");
    return;
  }
  const Config c = config_of(state);
  Estimator estimator(640, 480, c);
  cv::Mat lm;
  cv::Mat rm;
  estimator.retina().map(p.left, lm);
  estimator.retina().map(p.right, rm);
  for (auto _ : state) {
    double best = 0.0;
    for (int ch = 0; ch < c.channels; ++ch) {
      const double d =
          c.min_disparity_px + ch * (c.max_disparity_px - c.min_disparity_px) / (c.channels - 1);
      best += fovea::disparity::reference_score(estimator.retina(), lm, rm, d, c.method);
    }
    benchmark::DoNotOptimize(best);
  }
}

}  // namespace

// Arguments: {method (0 NCC, 1 SSD1, 2 SSD3), geometry (0 default 128 x 72, 1 = 252 x 152)}.
#define FOVEA_DISPARITY_ARGS \
  Args({0, 0})->Args({1, 0})->Args({2, 0})->Args({0, 1})->Args({1, 1})->Args({2, 1})
BENCHMARK(BM_EstimateMaps)->FOVEA_DISPARITY_ARGS->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Estimate)->FOVEA_DISPARITY_ARGS->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Reference)->FOVEA_DISPARITY_ARGS->Unit(benchmark::kMicrosecond);

// One core: OpenCV's own thread pool would spread warpPolar / cvtColor over both cores and hide
// their cost from the CPU-time column.
int main(int argc, char** argv) {
  cv::setNumThreads(1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
