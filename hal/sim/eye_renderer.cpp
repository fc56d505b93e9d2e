#include "hal/sim/eye_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {
namespace {

// Only BGR textures: cv::remap would otherwise reallocate the output with the texture's type.
bool usable(const TexturedPlane& plane) {
  return plane.texture != nullptr && !plane.texture->levels.empty() &&
         plane.texture->levels.front().type() == CV_8UC3;
}

}  // namespace

TexturePyramid TexturePyramid::build(const cv::Mat& bgr) {
  TexturePyramid pyramid;
  pyramid.levels.push_back(bgr);
  while (pyramid.levels.back().cols > 8 && pyramid.levels.back().rows > 8) {
    cv::Mat next;
    cv::pyrDown(pyramid.levels.back(), next);
    pyramid.levels.push_back(next);
  }
  return pyramid;
}

EyeRenderer::EyeRenderer(const CameraIntrinsics& k, const ImageEffects& effects, std::uint64_t seed)
    : intrinsics_(k), effects_(effects), rng_(seed == 0 ? 0x9e3779b97f4a7c15ULL : seed) {
  // cv::RNG treats state 0 specially (it would reseed to a constant), hence the substitute.
  detail::require_in("width_px", k.width_px, 16, 8192);
  detail::require_in("height_px", k.height_px, 16, 8192);
  detail::require_positive("fx_px", k.fx_px);
  detail::require_positive("fy_px", k.fy_px);
  detail::require_in("cx_px", k.cx_px, 0.0, static_cast<double>(k.width_px));
  detail::require_in("cy_px", k.cy_px, 0.0, static_cast<double>(k.height_px));
  for (double d : k.distortion) detail::require_in("distortion", d, -10.0, 10.0);
  detail::require_non_negative("blur_sigma_px", effects.blur_sigma_px);
  detail::require_non_negative("noise_sigma", effects.noise_sigma);

  // Distorted pixel -> normalised ray, once: with distortion this inverts the lens model
  // (cv::undistortPoints iterates), so every frame is exact without a second resampling.
  std::vector<cv::Point2f> pixels;
  pixels.reserve(static_cast<std::size_t>(k.width_px) * k.height_px);
  for (int v = 0; v < k.height_px; ++v)
    for (int u = 0; u < k.width_px; ++u)
      pixels.emplace_back(static_cast<float>(u), static_cast<float>(v));
  std::vector<cv::Point2f> normalised;
  cv::undistortPoints(pixels, normalised, cv::Mat(k.camera_matrix()),
                      cv::Mat(1, 5, CV_64F, const_cast<double*>(k.distortion.data())));
  rays_ = cv::Mat(k.height_px, k.width_px, CV_32FC2, normalised.data()).clone();

  depth_.create(k.height_px, k.width_px, CV_32FC1);
  owner_.create(k.height_px, k.width_px, CV_8UC1);
  for (std::size_t i = 0; i < kMaxPlanes; ++i) {
    map_x_[i].create(k.height_px, k.width_px, CV_32FC1);
    map_y_[i].create(k.height_px, k.width_px, CV_32FC1);
  }
  noise_.create(k.height_px, k.width_px, CV_16SC3);
  wide_.create(k.height_px, k.width_px, CV_16SC3);
}

void EyeRenderer::render(std::span<const TexturedPlane> planes,
                         const Eigen::Isometry3d& world_from_camera, cv::Mat& out) noexcept {
  const int rows = intrinsics_.height_px;
  const int cols = intrinsics_.width_px;
  out.create(rows, cols, CV_8UC3);
  out.setTo(effects_.empty_bgr);
  depth_.setTo(std::numeric_limits<float>::infinity());
  owner_.setTo(255);

  const std::size_t count = std::min(planes.size(), kMaxPlanes);
  const Eigen::Matrix3d camera_from_world = world_from_camera.linear().transpose();
  const Eigen::Vector3d origin = world_from_camera.translation();
  std::array<int, kMaxPlanes> level_of{};

  for (std::size_t i = 0; i < count; ++i) {
    const TexturedPlane& plane = planes[i];
    if (!usable(plane)) continue;
    // A plane point is top_left + a W right - b H up, (a, b) in [0, 1]^2; in the camera
    // frame X_c = M (a, b, 1). A pixel's ray r = (x_n, y_n, 1) hits it where X_c = r / h_2
    // with h = M^-1 r: h_2 > 0 means in front, and 1 / h_2 is the depth.
    const Eigen::Vector3d top_left = plane.center_m - 0.5 * plane.width_m * plane.right_unit +
                                     0.5 * plane.height_m * plane.up_unit;
    Eigen::Matrix3d m;
    m.col(0) = camera_from_world * plane.right_unit * plane.width_m;
    m.col(1) = -camera_from_world * plane.up_unit * plane.height_m;
    m.col(2) = camera_from_world * (top_left - origin);
    if (std::abs(m.determinant()) < 1e-12) continue;  // seen edge-on or from inside
    const Eigen::Matrix3f h = m.inverse().cast<float>();

    // Mip level: texels per pixel at the plane centre, one octave per level.
    const cv::Mat& base = plane.texture->levels.front();
    const double distance_m = (plane.center_m - origin).norm();
    const double texels_per_pixel = distance_m / intrinsics_.fx_px * base.cols / plane.width_m;
    int level =
        texels_per_pixel > 1.0 ? static_cast<int>(std::floor(std::log2(texels_per_pixel))) : 0;
    level = std::clamp(level, 0, static_cast<int>(plane.texture->levels.size()) - 1);
    level_of[i] = level;
    const cv::Mat& tex = plane.texture->levels[static_cast<std::size_t>(level)];
    const float tex_cols = static_cast<float>(tex.cols);
    const float tex_rows = static_cast<float>(tex.rows);

    for (int v = 0; v < rows; ++v) {
      const cv::Vec2f* ray = rays_.ptr<cv::Vec2f>(v);
      float* depth = depth_.ptr<float>(v);
      std::uint8_t* owner = owner_.ptr<std::uint8_t>(v);
      float* mx = map_x_[i].ptr<float>(v);
      float* my = map_y_[i].ptr<float>(v);
      for (int u = 0; u < cols; ++u) {
        const float x = ray[u][0];
        const float y = ray[u][1];
        const float h2 = h(2, 0) * x + h(2, 1) * y + h(2, 2);
        mx[u] = -1.0f;
        my[u] = -1.0f;
        if (!(h2 > 0.0f)) continue;
        const float a = (h(0, 0) * x + h(0, 1) * y + h(0, 2)) / h2;
        const float b = (h(1, 0) * x + h(1, 1) * y + h(1, 2)) / h2;
        if (a < 0.0f || a > 1.0f || b < 0.0f || b > 1.0f) continue;
        const float z = 1.0f / h2;
        if (z >= depth[u]) continue;
        depth[u] = z;
        owner[u] = static_cast<std::uint8_t>(i);
        // Clamped inside the texture: BORDER_TRANSPARENT skips a bilinear sample that
        // straddles the border, which would leave a seam of empty colour around the plane.
        mx[u] = std::clamp(a * tex_cols - 0.5f, 0.0f, tex_cols - 1.0f);
        my[u] = std::clamp(b * tex_rows - 0.5f, 0.0f, tex_rows - 1.0f);
      }
    }
  }

  // Only the nearest plane keeps each pixel; the others are sent outside their texture so
  // that BORDER_TRANSPARENT leaves the pixel alone.
  for (std::size_t i = 0; i < count; ++i) {
    const TexturedPlane& plane = planes[i];
    if (!usable(plane)) continue;
    for (int v = 0; v < rows; ++v) {
      const std::uint8_t* owner = owner_.ptr<std::uint8_t>(v);
      float* mx = map_x_[i].ptr<float>(v);
      for (int u = 0; u < cols; ++u)
        if (owner[u] != i) mx[u] = -1e6f;
    }
    cv::remap(plane.texture->levels[static_cast<std::size_t>(level_of[i])], out, map_x_[i],
              map_y_[i], cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  }

  if (effects_.blur_sigma_px > 0.0) {
    cv::GaussianBlur(out, out, cv::Size(0, 0), effects_.blur_sigma_px);
  }
  if (effects_.noise_sigma > 0.0) {
    rng_.fill(noise_, cv::RNG::NORMAL, 0.0, effects_.noise_sigma);
    out.convertTo(wide_, CV_16SC3);
    cv::add(wide_, noise_, wide_);
    wide_.convertTo(out, CV_8UC3);
  }
}

}  // namespace fovea::hal::sim
