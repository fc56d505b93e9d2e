// Cost of rendering one eye of the simulated head, over image sizes.

#include <benchmark/benchmark.h>

#include <opencv2/imgcodecs.hpp>

#include "hal/sim/eye_renderer.hpp"

namespace fovea::hal::sim {
namespace {

void BM_RenderEye(benchmark::State& state) {
  CameraIntrinsics k;
  k.width_px = static_cast<int>(state.range(0));
  k.height_px = static_cast<int>(state.range(1));
  k.fx_px = k.fy_px = 534.0 * k.width_px / 640.0;
  k.cx_px = (k.width_px - 1) / 2.0;
  k.cy_px = (k.height_px - 1) / 2.0;
  k.distortion = {-0.1, 0.0, 0.0, 0.0, 0.0};
  const TexturePyramid wall =
      TexturePyramid::build(cv::imread(std::string(FOVEA_OPENCV_DATA) + "/building.jpg"));
  const TexturePyramid target =
      TexturePyramid::build(cv::imread(std::string(FOVEA_OPENCV_DATA) + "/baboon.jpg"));
  const std::array<TexturedPlane, 2> planes{
      TexturedPlane{&wall, Eigen::Vector3d(0, 0, 5), Eigen::Vector3d::UnitX(),
                    -Eigen::Vector3d::UnitY(), 12, 9},
      TexturedPlane{&target, Eigen::Vector3d(0.05, 0, 1), Eigen::Vector3d::UnitX(),
                    -Eigen::Vector3d::UnitY(), 0.3, 0.3}};
  EyeRenderer renderer(
      k, {.blur_sigma_px = 0.0, .noise_sigma = static_cast<double>(state.range(2))}, 1);
  cv::Mat out;
  for (auto _ : state) {
    renderer.render(planes, Eigen::Isometry3d::Identity(), out);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_RenderEye)
    ->Args({320, 240, 0})
    ->Args({640, 480, 0})
    ->Args({640, 480, 3})
    ->Args({1280, 720, 0})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace fovea::hal::sim

BENCHMARK_MAIN();
