#pragma once
// Renders what one pinhole camera sees of a scene of textured planes, by ray casting: each
// pixel's ray (through the lens distortion model) is intersected with every plane, the
// nearest hit wins, and its texture is sampled with cv::remap. Exact for planes, with no
// ghost images from planes behind the camera.

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "fovea/hal/stereo_camera.hpp"

namespace fovea::hal::sim {

/// A texture with its mip levels, so that far planes are sampled without aliasing.
struct TexturePyramid {
  std::vector<cv::Mat> levels;  ///< level 0 is the full-size BGR image
  static TexturePyramid build(const cv::Mat& bgr);
};

struct TexturedPlane {
  const TexturePyramid* texture = nullptr;  ///< BGR (CV_8UC3); other types are not drawn
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d right_unit = Eigen::Vector3d::UnitX();  ///< texture +x in the world
  Eigen::Vector3d up_unit = Eigen::Vector3d::UnitY();     ///< texture -y (rows go down)
  double width_m = 1.0;
  double height_m = 1.0;
};

/// Camera imperfections applied after rendering, in this order: blur (optics), then noise
/// (sensor). Radial distortion is part of the ray model (CameraIntrinsics::distortion).
struct ImageEffects {
  double blur_sigma_px = 0.0;     ///< Gaussian blur, 0 = off
  double noise_sigma = 0.0;       ///< Gaussian noise std-dev in grey levels, 0 = off
  cv::Scalar empty_bgr{0, 0, 0};  ///< colour of rays that hit no plane
};

class EyeRenderer {
 public:
  static constexpr std::size_t kMaxPlanes = 8;

  /// Throws std::invalid_argument for an image size outside [16, 8192] px, a focal length
  /// <= 0, or negative blur or noise.
  EyeRenderer(const CameraIntrinsics& intrinsics, const ImageEffects& effects, std::uint64_t seed);

  /// Renders `planes` (at most kMaxPlanes) seen from `world_from_camera` into `out`, which
  /// is (re)allocated to the camera size as CV_8UC3. Deterministic given the seed and the
  /// sequence of calls.
  void render(std::span<const TexturedPlane> planes, const Eigen::Isometry3d& world_from_camera,
              cv::Mat& out) noexcept;

  const CameraIntrinsics& intrinsics() const noexcept { return intrinsics_; }

 private:
  CameraIntrinsics intrinsics_;
  ImageEffects effects_;
  cv::RNG rng_;
  /// The pixels a plane can cover: the rows and columns whose rays reach the bounding box of its
  /// corners' normalised coordinates (all of the image when a corner is behind the camera).
  cv::Rect reach(const TexturedPlane& plane, const Eigen::Matrix3d& camera_from_world,
                 const Eigen::Vector3d& origin) const noexcept;

  cv::Mat rays_;   // CV_32FC2: normalised image coordinates of each pixel's ray
  // The range of each row's normalised y and each column's normalised x (distortion bends them).
  std::vector<std::pair<float, float>> row_y_, col_x_;
  cv::Mat depth_;  // CV_32FC1: nearest hit so far
  cv::Mat owner_;  // CV_8UC1: index of the nearest plane
  std::array<cv::Mat, kMaxPlanes> map_x_, map_y_;
  // Gaussian noise drawn once (CV_16SC3, kNoiseMargin px wider and taller than the image); each
  // frame adds a window of it at a random offset. Drawing 0.9 M normals per eye and frame cost
  // about as much as the render (hal_render_bench, 640x480, in one run: 11.7-15.6 ms an eye with
  // noise, 7.8-8.8 without; with the table and reach(): 6.3-8.4 ms), and on the system clock the
  // head, at 36 ms a pair, rendered below 30 Hz.
  static constexpr int kNoiseMargin = 64;
  cv::Mat noise_table_;
};

}  // namespace fovea::hal::sim
