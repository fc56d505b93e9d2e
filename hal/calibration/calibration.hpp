#pragma once
// Stereo calibration from chessboard image pairs, its YAML file, and undistortion.

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "fovea/hal/stereo_camera.hpp"

namespace fovea::hal {

/// A calibrated stereo pair in OpenCV's conventions: x_right = R x_left + T.
struct StereoCalibration {
  cv::Mat K1, D1, K2, D2;  ///< camera matrices (3x3) and distortion (1x5: k1 k2 p1 p2 k3)
  cv::Mat R, T;            ///< rotation (3x3) and translation (3x1, metres) left -> right
  double rms_px = 0.0;     ///< stereo reprojection error
  cv::Size image_size;
  int pairs_used = 0;  ///< pairs where the board was found in both images

  CameraIntrinsics left_intrinsics() const;
  CameraIntrinsics right_intrinsics() const;
};

/// Detects a board of `board_cols` x `board_rows` inner corners (cv::findChessboardCorners,
/// refined by cv::cornerSubPix) in each pair, calibrates each camera, then the pair
/// (cv::stereoCalibrate). Pairs without the board in both images are skipped. Throws
/// std::invalid_argument for mismatched lists, bad board sizes, unreadable images, or
/// fewer than 3 usable pairs.
StereoCalibration stereo_calibrate(const std::vector<std::string>& left_files,
                                   const std::vector<std::string>& right_files, int board_cols,
                                   int board_rows, double square_m);

/// Writes OpenCV FileStorage YAML with keys K1 D1 K2 D2 R T rms image_width image_height.
void write_calibration(const std::string& path, const StereoCalibration& calibration);
/// Reads what write_calibration wrote; throws std::runtime_error naming the file and the
/// missing or malformed key.
StereoCalibration read_calibration(const std::string& path);

/// Removes lens distortion with maps computed once (cv::initUndistortRectifyMap) and applied
/// per frame with cv::remap. It undistorts only and keeps each camera matrix: the eyes
/// verge, so the pair's relative pose changes and a fixed stereo rectification would be
/// wrong as soon as they move.
class Undistorter {
 public:
  explicit Undistorter(const StereoCalibration& calibration);

  /// Undistorts `in` into `out` (allocated on first use only; must not alias `in`). `left`
  /// selects which camera's maps are used. Returns false, leaving `out` alone, when `in`
  /// does not have the calibrated size.
  bool apply(bool left, const cv::Mat& in, cv::Mat& out) const noexcept;

  cv::Size image_size() const noexcept { return size_; }

 private:
  cv::Size size_;
  std::array<cv::Mat, 2> map1_, map2_;
};

}  // namespace fovea::hal
