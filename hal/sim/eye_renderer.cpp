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
  constexpr float kInf = std::numeric_limits<float>::infinity();
  row_y_.assign(static_cast<std::size_t>(k.height_px), {kInf, -kInf});
  col_x_.assign(static_cast<std::size_t>(k.width_px), {kInf, -kInf});
  for (int v = 0; v < k.height_px; ++v) {
    const cv::Vec2f* ray = rays_.ptr<cv::Vec2f>(v);
    for (int u = 0; u < k.width_px; ++u) {
      auto& [y_lo, y_hi] = row_y_[static_cast<std::size_t>(v)];
      auto& [x_lo, x_hi] = col_x_[static_cast<std::size_t>(u)];
      y_lo = std::min(y_lo, ray[u][1]);
      y_hi = std::max(y_hi, ray[u][1]);
      x_lo = std::min(x_lo, ray[u][0]);
      x_hi = std::max(x_hi, ray[u][0]);
    }
  }

  depth_.create(k.height_px, k.width_px, CV_32FC1);
  owner_.create(k.height_px, k.width_px, CV_8UC1);
  for (std::size_t i = 0; i < kMaxPlanes; ++i) {
    map_x_[i].create(k.height_px, k.width_px, CV_32FC1);
    map_y_[i].create(k.height_px, k.width_px, CV_32FC1);
    map_x_[i].setTo(0.0f);  // finite from the start: entries no plane wins are read as they are
    map_y_[i].setTo(0.0f);
  }
  if (effects.noise_sigma > 0.0) {
    noise_table_.create(k.height_px + kNoiseMargin, k.width_px + kNoiseMargin, CV_16SC3);
    rng_.fill(noise_table_, cv::RNG::NORMAL, 0.0, effects.noise_sigma);
  }
}

cv::Rect EyeRenderer::reach(const TexturedPlane& plane, const Eigen::Matrix3d& camera_from_world,
                            const Eigen::Vector3d& origin) const noexcept {
  const cv::Rect all(0, 0, intrinsics_.width_px, intrinsics_.height_px);
  // A convex quad in front of the camera projects inside the box of its corners' projections.
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, y_lo = x_lo, y_hi = -x_lo;
  for (const double a : {-0.5, 0.5}) {
    for (const double b : {-0.5, 0.5}) {
      const Eigen::Vector3d corner =
          camera_from_world * (plane.center_m - origin + a * plane.width_m * plane.right_unit +
                               b * plane.height_m * plane.up_unit);
      if (!(corner.z() > 1e-9)) return all;
      x_lo = std::min(x_lo, corner.x() / corner.z());
      x_hi = std::max(x_hi, corner.x() / corner.z());
      y_lo = std::min(y_lo, corner.y() / corner.z());
      y_hi = std::max(y_hi, corner.y() / corner.z());
    }
  }
  const auto first_last = [](const std::vector<std::pair<float, float>>& ranges, double lo,
                             double hi) {
    int first = -1, last = -2;
    for (std::size_t i = 0; i < ranges.size(); ++i) {
      if (ranges[i].first > hi || ranges[i].second < lo) continue;
      if (first < 0) first = static_cast<int>(i);
      last = static_cast<int>(i);
    }
    return std::pair{first, last};
  };
  const auto [u0, u1] = first_last(col_x_, x_lo, x_hi);
  const auto [v0, v1] = first_last(row_y_, y_lo, y_hi);
  if (u0 < 0 || v0 < 0) return {};
  return {u0, v0, u1 - u0 + 1, v1 - v0 + 1};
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
  std::array<cv::Rect, kMaxPlanes> roi{};
  for (std::size_t i = 0; i < count; ++i) {
    const TexturedPlane& plane = planes[i];
    if (!usable(plane)) continue;
    // Only the pixels the plane can reach are tested, sampled and composited: a target or a
    // distractor covers a small part of the image, the background all of it.
    roi[i] = reach(plane, camera_from_world, origin);
    if (roi[i].empty()) continue;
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

    const cv::Rect r = roi[i];
    for (int v = r.y; v < r.y + r.height; ++v) {
      const cv::Vec2f* ray = rays_.ptr<cv::Vec2f>(v);
      float* depth = depth_.ptr<float>(v);
      std::uint8_t* owner = owner_.ptr<std::uint8_t>(v);
      float* mx = map_x_[i].ptr<float>(v);
      float* my = map_y_[i].ptr<float>(v);
      for (int u = r.x; u < r.x + r.width; ++u) {
        const float x = ray[u][0];
        const float y = ray[u][1];
        const float h2 = h(2, 0) * x + h(2, 1) * y + h(2, 2);
        // A pixel this plane does not win keeps its old map entry: the pass below sends every
        // pixel another plane (or none) owns outside the texture.
        if (!(h2 > 0.0f)) continue;
        const float a = (h(0, 0) * x + h(0, 1) * y + h(0, 2)) / h2;
        const float b = (h(1, 0) * x + h(1, 1) * y + h(1, 2)) / h2;
        if (a < 0.0f || a > 1.0f || b < 0.0f || b > 1.0f) continue;
        const float z = 1.0f / h2;
        if (z >= depth[u]) continue;
        depth[u] = z;
        owner[u] = static_cast<std::uint8_t>(i);
        // Clamped inside the texture: BORDER_TRANSPARENT skips a bilinear sample that
        // straddles the border, which would leave a seam of empty colour around the plane. A
        // sample at the last texel itself straddles it too (its right neighbour has weight 0, but
        // is outside), and remap rounds to 1/32 px: the last 1/16 texel is kept clear. (At
        // cols - 1 the plane's last half-texel was left empty, 1/16 of an 8-texel plane's width:
        // eye_renderer_test, APlaneCoversExactlyThePixelsWhoseRaysHitIt.)
        constexpr float kEdge = 1.0f + 1.0f / 16.0f;
        mx[u] = std::clamp(a * tex_cols - 0.5f, 0.0f, tex_cols - kEdge);
        my[u] = std::clamp(b * tex_rows - 0.5f, 0.0f, tex_rows - kEdge);
      }
    }
  }

  // Only the nearest plane keeps each pixel; the others are sent outside their texture so
  // that BORDER_TRANSPARENT leaves the pixel alone.
  for (std::size_t i = 0; i < count; ++i) {
    const TexturedPlane& plane = planes[i];
    const cv::Rect r = roi[i];
    if (!usable(plane) || r.empty()) continue;
    for (int v = r.y; v < r.y + r.height; ++v) {
      const std::uint8_t* owner = owner_.ptr<std::uint8_t>(v);
      float* mx = map_x_[i].ptr<float>(v);
      for (int u = r.x; u < r.x + r.width; ++u)
        if (owner[u] != i) mx[u] = -1e6f;
    }
    cv::Mat dst = out(r);
    cv::remap(plane.texture->levels[static_cast<std::size_t>(level_of[i])], dst, map_x_[i](r),
              map_y_[i](r), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  }

  if (effects_.blur_sigma_px > 0.0) {
    cv::GaussianBlur(out, out, cv::Size(0, 0), effects_.blur_sigma_px);
  }
  if (effects_.noise_sigma > 0.0) {
    const int dx = rng_.uniform(0, kNoiseMargin + 1);
    const int dy = rng_.uniform(0, kNoiseMargin + 1);
    cv::add(out, noise_table_(cv::Rect(dx, dy, cols, rows)), out, cv::noArray(), CV_8UC3);
  }
}

}  // namespace fovea::hal::sim
