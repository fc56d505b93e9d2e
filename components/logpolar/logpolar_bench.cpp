// Log-polar mapping of a VGA photograph against cv::warpPolar (same output size) and against one
// cv::sum pass over the same image, all in one run so the ratios are on the same machine state.
#include <benchmark/benchmark.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "logpolar/logpolar.hpp"

namespace {

cv::Mat vga(int channels) {
  cv::Mat image = cv::imread(FOVEA_OPENCV_DATA "/baboon.jpg", cv::IMREAD_COLOR);
  if (image.empty()) return {};
  cv::resize(image, image, {640, 480}, 0, 0, cv::INTER_AREA);
  if (channels == 1) cv::cvtColor(image, image, cv::COLOR_BGR2GRAY);
  return image;
}

void BM_RetinaMap(benchmark::State& state) {
  const cv::Mat image = vga(static_cast<int>(state.range(0)));
  if (image.empty()) {
    state.SkipWithError("baboon.jpg not found");
    return;
  }
  fovea::logpolar::Geometry geometry;
  if (state.range(1) != 0) {
    geometry.sectors = 252;
    geometry.rings = 112;  // + 40 linear foveal rings = 152 rings in all, as iCub's default
  }
  // Third argument 0: the portable kernels (no SSSE3 / AVX-512 paths).
  const bool simd = state.range(2) != 0;
  const fovea::logpolar::Retina retina(640, 480, geometry, -1.0, -1.0, simd);
  cv::Mat out;
  for (auto _ : state) {
    retina.map(image, out);
    benchmark::DoNotOptimize(out.data);
    benchmark::ClobberMemory();
  }
  state.counters["cells"] = retina.cells();
  state.counters["runs"] = retina.row_runs();
  state.counters["windows"] = retina.window_rows();
}

void BM_WarpPolarLog(benchmark::State& state) {
  const cv::Mat image = vga(static_cast<int>(state.range(0)));
  if (image.empty()) {
    state.SkipWithError("baboon.jpg not found");
    return;
  }
  fovea::logpolar::Geometry geometry;
  if (state.range(1) != 0) {
    geometry.sectors = 252;
    geometry.rings = 112;
  }
  const fovea::logpolar::Retina retina(640, 480, geometry);
  // warpPolar's layout is angles x radii; same number of output samples as the retina.
  const cv::Size dsize(retina.rings_total(), retina.sectors());
  const cv::Point2f centre(319.5f, 239.5f);
  cv::Mat out;
  for (auto _ : state) {
    cv::warpPolar(image, out, dsize, centre, retina.rho_max_px(),
                  static_cast<int>(cv::INTER_LINEAR) | static_cast<int>(cv::WARP_POLAR_LOG));
    benchmark::DoNotOptimize(out.data);
    benchmark::ClobberMemory();
  }
}

void BM_CvSum(benchmark::State& state) {
  const cv::Mat image = vga(static_cast<int>(state.range(0)));
  if (image.empty()) {
    state.SkipWithError("baboon.jpg not found");
    return;
  }
  for (auto _ : state) {
    cv::Scalar s = cv::sum(image);
    benchmark::DoNotOptimize(s);
  }
}

// Fresh frames, as a camera delivers them: 64 MB of copies of the image, mapped in turn, so each
// comes from DRAM rather than cache. Baseline: cv::sum over the same bytes (as one channel: the
// 3-channel cv::sum is no bandwidth floor, README).
std::vector<cv::Mat> cold_copies(int channels) {
  const cv::Mat image = vga(channels);
  std::vector<cv::Mat> copies;
  if (image.empty()) return copies;
  const std::size_t n = (std::size_t{64} << 20) / image.total() / image.elemSize();
  for (std::size_t i = 0; i < n; ++i) copies.push_back(image.clone());
  return copies;
}

void BM_CvSumCold(benchmark::State& state) {
  const std::vector<cv::Mat> copies = cold_copies(static_cast<int>(state.range(0)));
  if (copies.empty()) {
    state.SkipWithError("baboon.jpg not found");
    return;
  }
  std::size_t i = 0;
  for (auto _ : state) {
    cv::Scalar s = cv::sum(copies[i].reshape(1));
    benchmark::DoNotOptimize(s);
    i = (i + 1) % copies.size();
  }
}

void BM_RetinaMapCold(benchmark::State& state) {
  const std::vector<cv::Mat> copies = cold_copies(static_cast<int>(state.range(0)));
  if (copies.empty()) {
    state.SkipWithError("baboon.jpg not found");
    return;
  }
  const fovea::logpolar::Retina retina(640, 480, {}, -1.0, -1.0, state.range(1) != 0);
  cv::Mat out;
  std::size_t i = 0;
  for (auto _ : state) {
    retina.map(copies[i], out);
    benchmark::DoNotOptimize(out.data);
    benchmark::ClobberMemory();
    i = (i + 1) % copies.size();
  }
}

}  // namespace

// Arguments of the cold benchmarks: {channels[, simd]}.
BENCHMARK(BM_CvSumCold)->Arg(3)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RetinaMapCold)
    ->Args({3, 1})
    ->Args({1, 1})
    ->Args({3, 0})
    ->Args({1, 0})
    ->Unit(benchmark::kMicrosecond);

// Arguments: {channels, geometry[, simd]}: channels 3 = BGR8, 1 = MONO8; geometry 0 = default
// (128 sectors x 72 rings), 1 = 252 sectors x 152 rings; simd 0 = the portable kernels.
BENCHMARK(BM_CvSum)->Args({3, 0})->Args({1, 0})->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RetinaMap)
    ->Args({3, 0, 1})
    ->Args({1, 0, 1})
    ->Args({3, 1, 1})
    ->Args({1, 1, 1})
    ->Args({1, 0, 0})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_WarpPolarLog)
    ->Args({3, 0})
    ->Args({1, 0})
    ->Args({3, 1})
    ->Args({1, 1})
    ->Unit(benchmark::kMicrosecond);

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
