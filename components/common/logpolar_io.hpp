// What the log-polar adapters (zdf, centroid, optical_flow) share: the Retina that a sample's
// RetinaGeometry describes, and the sample's cells as grey cv::Mat maps without a copy where the
// layout allows. Layout (idl/fovea/msg/image.idl): the Retina's output map, rings_total x
// sectors, row-major, float, channels interleaved for BGR8.
//
// RetinaGeometry counts rings as the logpolar component publishes them: `rings` is the
// logarithmic rings, `fovea_rings` the linear ones inside rho_min, so a map has
// fovea_rings + rings rows (the IDL's LogPolarStereoImage). Reading `rings` as all rings rebuilt a
// retina 20 rings short (52 of 72 with the defaults, rho_max 93 px instead of 246 px), and the
// ZDF, centroid and flow saw only the middle of the image.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

#include "fovea/msg/messages.hpp"
#include "logpolar/logpolar.hpp"

namespace fovea::components {

inline bool same_geometry(const msg::RetinaGeometry& a, const msg::RetinaGeometry& b) noexcept {
  return a.source_width() == b.source_width() && a.source_height() == b.source_height() &&
         a.center_x() == b.center_x() && a.center_y() == b.center_y() &&
         a.sectors() == b.sectors() && a.rings() == b.rings() &&
         a.fovea_rings() == b.fovea_rings() && a.rho_min_px() == b.rho_min_px() &&
         a.log_factor() == b.log_factor();
}

/// Rows of the map a geometry describes: the foveal and the logarithmic rings.
inline std::size_t map_rings(const msg::RetinaGeometry& g) noexcept {
  return static_cast<std::size_t>(g.fovea_rings()) + g.rings();
}

inline std::string describe(const msg::RetinaGeometry& g) {
  return std::to_string(g.sectors()) + " sectors x " + std::to_string(map_rings(g)) + " rings (" +
         std::to_string(g.fovea_rings()) + " foveal + " + std::to_string(g.rings()) +
         " logarithmic) over " + std::to_string(g.source_width()) + "x" +
         std::to_string(g.source_height()) + " px";
}

/// The Retina with the sample's geometry (`rings` logarithmic, as the Retina's Geometry counts
/// them). Throws std::invalid_argument when the geometry is not one a Retina makes (the rebuilt
/// retina's foveal rings or size differ) or the cells do not fit `capacity_cells`.
inline std::unique_ptr<logpolar::Retina> retina_for(const msg::RetinaGeometry& g,
                                                    std::size_t capacity_cells) {
  if (g.rings() == 0 || map_rings(g) * g.sectors() > capacity_cells) {
    throw std::invalid_argument("log-polar geometry " + describe(g) +
                                " is not valid here (at most " + std::to_string(capacity_cells) +
                                " cells, at least one logarithmic ring)");
  }
  logpolar::Geometry geometry;
  geometry.sectors = static_cast<int>(g.sectors());
  geometry.rings = static_cast<int>(g.rings());
  geometry.rho_min_px = g.rho_min_px();
  geometry.log_factor = g.log_factor();
  auto retina = std::make_unique<logpolar::Retina>(static_cast<int>(g.source_width()),
                                                   static_cast<int>(g.source_height()), geometry,
                                                   g.center_x(), g.center_y());
  if (retina->fovea_rings() != static_cast<int>(g.fovea_rings())) {
    throw std::invalid_argument("log-polar geometry " + describe(g) + ": a retina with rho_min " +
                                std::to_string(g.rho_min_px()) + " px has " +
                                std::to_string(retina->fovea_rings()) + " foveal rings");
  }
  return retina;
}

/// The geometry of `retina`, as a log-polar publisher fills it.
inline void fill_geometry(const logpolar::Retina& retina, msg::RetinaGeometry& g) noexcept {
  g.source_width(static_cast<std::uint32_t>(retina.width_px()));
  g.source_height(static_cast<std::uint32_t>(retina.height_px()));
  g.center_x(static_cast<float>(retina.centre_x_px()));
  g.center_y(static_cast<float>(retina.centre_y_px()));
  g.sectors(static_cast<std::uint32_t>(retina.sectors()));
  g.rings(static_cast<std::uint32_t>(retina.log_rings()));
  g.fovea_rings(static_cast<std::uint32_t>(retina.fovea_rings()));
  g.rho_min_px(static_cast<float>(retina.rho_min_px()));
  g.log_factor(static_cast<float>(retina.log_factor()));
}

/// Grey maps (CV_32FC1, rings x sectors) of one log-polar stereo sample. MONO8 cells are wrapped
/// in place (no copy); BGR8 cells are averaged over their channels into the preallocated maps.
class GreyMaps {
 public:
  /// Allocates the maps for `retina`'s size (configure / geometry change only).
  void allocate(const logpolar::Retina& retina) {
    left_.create(retina.map_size(), CV_32FC1);
    right_.create(retina.map_size(), CV_32FC1);
  }

  /// Fills left() and right() from `s`; false for an unknown encoding. noexcept: no allocation
  /// once allocate() ran for the sample's geometry.
  bool read(const msg::LogPolarStereoImage& s) noexcept {
    const int rings = static_cast<int>(map_rings(s.geometry()));
    const int sectors = static_cast<int>(s.geometry().sectors());
    if (s.encoding() == msg::ENCODING_MONO8) {
      left_view_ = cv::Mat(rings, sectors, CV_32FC1, const_cast<float*>(s.left().data()));
      right_view_ = cv::Mat(rings, sectors, CV_32FC1, const_cast<float*>(s.right().data()));
      return true;
    }
    if (s.encoding() != msg::ENCODING_BGR8 || left_.rows != rings || left_.cols != sectors) {
      return false;
    }
    // The mean of B, G and R: the cores work on one grey channel (eq. 4.1 and 4.14 are written for
    // intensity); a weighted luma would favour green for no reason the matching cares about.
    mean_of_channels(s.left().data(), left_);
    mean_of_channels(s.right().data(), right_);
    left_view_ = left_;
    right_view_ = right_;
    return true;
  }

  const cv::Mat& left() const noexcept { return left_view_; }
  const cv::Mat& right() const noexcept { return right_view_; }

 private:
  static void mean_of_channels(const float* bgr, cv::Mat& grey) noexcept {
    float* out = grey.ptr<float>();
    const int n = grey.rows * grey.cols;
    constexpr float kThird = 1.0f / 3.0f;
    for (int i = 0; i < n; ++i) out[i] = (bgr[3 * i] + bgr[3 * i + 1] + bgr[3 * i + 2]) * kThird;
  }
  cv::Mat left_, right_;            // owned, for BGR8
  cv::Mat left_view_, right_view_;  // what the cores read
};

}  // namespace fovea::components
