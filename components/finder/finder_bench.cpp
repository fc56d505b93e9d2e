// The finder on a 640x480 stereo pair (Middlebury's Aloe, resized), BGR8 and MONO8, on one core,
// against cv::StereoBM over the same signed range on the full-resolution pair in the same run (the
// dense map the low-resolution search replaces).
#include <benchmark/benchmark.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "finder/finder.hpp"

namespace {

struct Pair {
  cv::Mat left, right;
};

Pair aloe(bool grey) {
  const std::string d = FOVEA_OPENCV_DATA;
  Pair p;
  const int flag = grey ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR;
  cv::resize(cv::imread(d + "/aloeL.jpg", flag), p.left, {640, 480}, 0, 0, cv::INTER_AREA);
  cv::resize(cv::imread(d + "/aloeR.jpg", flag), p.right, {640, 480}, 0, 0, cv::INTER_AREA);
  return p;
}

void BM_FinderPair(benchmark::State& state) {
  cv::setNumThreads(1);  // one core: the vision process's other steps share the second
  const Pair p = aloe(state.range(0) == 1);
  fovea::finder::Finder f{fovea::finder::Config{}};
  f.find(p.left, p.right);
  std::size_t found = 0;
  for (auto _ : state) {
    const auto r = f.find(p.left, p.right);
    found += r.found;
    benchmark::DoNotOptimize(r);
  }
  state.counters["found"] = static_cast<double>(found) / static_cast<double>(state.iterations());
}

// Baseline: StereoBM on the full-resolution grey pair over the same ±128 px.
void BM_StereoBMFullResolution(benchmark::State& state) {
  cv::setNumThreads(1);
  const Pair p = aloe(true);
  auto bm = cv::StereoBM::create(256, 21);
  bm->setMinDisparity(-128);
  cv::Mat disparity;
  for (auto _ : state) {
    bm->compute(p.left, p.right, disparity);
    benchmark::DoNotOptimize(disparity.data);
  }
}

BENCHMARK(BM_FinderPair)->Arg(3)->Arg(1)->ArgName("channels")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StereoBMFullResolution)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
