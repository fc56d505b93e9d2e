#pragma once
/// @file
/// The stereo camera interface every camera of the head implements (simulated, device, file).

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace fovea::hal {

/// Pinhole intrinsics of one camera, in pixels, with OpenCV's distortion model
/// (k1, k2, p1, p2, k3). All-zero distortion means an ideal pinhole.
struct CameraIntrinsics {
  int width_px = 640;
  int height_px = 480;
  double fx_px = 534.0;
  double fy_px = 534.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
  std::array<double, 5> distortion{};  ///< k1, k2, p1, p2, k3 (dimensionless)

  /// The 3x3 camera matrix K.
  cv::Matx33d camera_matrix() const {
    return {fx_px, 0.0, cx_px, 0.0, fy_px, cy_px, 0.0, 0.0, 1.0};
  }
};

/// What a camera delivers: size and pixel encoding are fixed for its lifetime.
struct StereoCameraInfo {
  int width_px = 0;   ///< of each eye's image
  int height_px = 0;  ///< of each eye's image
  int cv_type = 0;    ///< OpenCV type of each image, CV_8UC3 (BGR) for every camera here
  std::string encoding = "bgr8";
  bool has_intrinsics = false;  ///< false for uncalibrated real cameras
  CameraIntrinsics left;
  CameraIntrinsics right;
};

/// A synchronised pair. The caller keeps one StereoFrame and hands it to every grab():
/// images of the declared size and type are written in place, so steady-state grabbing
/// does not allocate.
struct StereoFrame {
  cv::Mat left;
  cv::Mat right;
  std::int64_t left_stamp_ns = 0;   ///< capture time of the left image
  std::int64_t right_stamp_ns = 0;  ///< capture time of the right image
  std::uint64_t sequence = 0;       ///< counts delivered pairs from 0

  /// Allocates both images for `info` (no-op when they already match).
  void allocate(const StereoCameraInfo& info) {
    left.create(info.height_px, info.width_px, info.cv_type);
    right.create(info.height_px, info.width_px, info.cv_type);
  }
};

enum class CameraHealth {
  ok,        ///< delivering frames
  lost,      ///< the last read failed; a retry is scheduled
  retrying,  ///< one or more reopen attempts failed; backing off
};

const char* to_string(CameraHealth health) noexcept;

struct CameraStatus {
  CameraHealth health = CameraHealth::ok;
  std::string message;       ///< why the camera is not ok (empty when ok); set on changes only
  std::uint64_t frames = 0;  ///< pairs delivered
  std::uint64_t failed_reads = 0;     ///< reads that returned no image
  std::uint64_t reopen_attempts = 0;  ///< attempts to reopen a lost camera
  std::int64_t next_retry_ns = 0;     ///< when the next reopen is due (lost/retrying only)
};

/// A synchronised stereo pair.
///
/// Time is passed in: `now_ns` is the caller's clock (the runtime's steady clock, or the
/// lockstep simulation time), used for retry backoff and, by simulated cameras, as the
/// capture time. grab() never throws: failures are reported through status().
class StereoCamera {
 public:
  virtual ~StereoCamera() = default;

  virtual const StereoCameraInfo& info() const noexcept = 0;

  /// Writes the next pair into `frame` (allocating it only if its images do not match
  /// info()). Returns true when a new pair was written; false leaves `frame` untouched.
  virtual bool grab(std::int64_t now_ns, StereoFrame& frame) noexcept = 0;

  virtual const CameraStatus& status() const noexcept = 0;
};

}  // namespace fovea::hal
