// libFuzzer target: the calibration reader (hal/calibration) on one YAML file. Its contract: bad
// input throws std::runtime_error naming the file, nothing else.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "fuzz_util.hpp"
#include "hal/calibration/calibration.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fovea::fuzz::write_input("fuzzed_calibration.yaml", data, size);
  try {
    const auto c = fovea::hal::read_calibration(path);
    // What the reader accepts, the undistorter and the vision components use as it is.
    bool finite = std::isfinite(c.rms_px) && c.image_size.width > 0 && c.image_size.height > 0;
    for (const cv::Mat* m : {&c.K1, &c.D1, &c.K2, &c.D2, &c.R, &c.T}) finite &= cv::checkRange(*m);
    const auto is = [](const cv::Mat& m, int rows, int cols) {
      return m.rows == rows && m.cols == cols && m.type() == CV_64FC1;
    };
    if (!is(c.K1, 3, 3) || !is(c.K2, 3, 3) || !is(c.D1, 1, 5) || !is(c.D2, 1, 5) || !is(c.R, 3, 3) ||
        !is(c.T, 3, 1)) {
      std::fprintf(stderr, "read_calibration accepted a matrix of the wrong shape or type\n");
      std::abort();
    }
    if (!finite) {
      std::fprintf(stderr, "read_calibration accepted a non-finite value or an empty image size\n");
      std::abort();
    }
    (void)c.left_intrinsics();
    (void)c.right_intrinsics();
  } catch (const std::runtime_error& e) {
    if (std::string_view(e.what()).find(path) == std::string_view::npos) {
      std::fprintf(stderr, "a calibration error that does not name the file: %s\n", e.what());
      std::abort();
    }
  }
  return 0;
}
