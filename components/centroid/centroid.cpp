#include "centroid/centroid.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace fovea::centroid {
namespace {

void require_in(const char* name, double value, double lo, double hi, const char* range) {
  if (!(value >= lo && value <= hi)) {  // also rejects NaN
    std::ostringstream s;
    s << "centroid::Centroid: parameter '" << name << "' = " << value << " is out of range "
      << range;
    throw std::invalid_argument(s.str());
  }
}

}  // namespace

Centroid::Centroid(const logpolar::Retina& retina, const Config& c)
    : config_(c), map_size_(retina.map_size()) {
  require_in("min_area_px", c.min_area_px, 0.0, 1e9, "[0, 1e9]");
  require_in("half_confidence_area_px", c.half_confidence_area_px, 1e-3, 1e9, "[0.001, 1e9]");
  const double cx = (retina.width_px() - 1) / 2.0;
  const double cy = (retina.height_px() - 1) / 2.0;
  area_px_.resize(static_cast<std::size_t>(retina.cells()));
  offset_px_.resize(static_cast<std::size_t>(retina.cells()));
  for (int cell = 0; cell < retina.cells(); ++cell) {
    area_px_[cell] = retina.is_open(cell) ? 0.0 : retina.pixel_count(cell);
    offset_px_[cell] = retina.cell_centre_px(cell) - cv::Point2d(cx, cy);
  }
}

Result Centroid::compute(const cv::Mat& mask) const noexcept {
  Result r;
  if (mask.type() != CV_8UC1 || mask.size() != map_size_) return r;
  double sum_w = 0.0, sum_x = 0.0, sum_y = 0.0, sum_xx = 0.0;
  int cells = 0;
  for (int ring = 0; ring < mask.rows; ++ring) {
    const std::uint8_t* m = mask.ptr<std::uint8_t>(ring);
    for (int s = 0; s < mask.cols; ++s) {
      if (!m[s]) continue;
      const int cell = ring * mask.cols + s;
      const double w = area_px_[cell];
      if (w <= 0.0) continue;
      const cv::Point2d p = offset_px_[cell];
      sum_w += w;
      sum_x += w * p.x;
      sum_y += w * p.y;
      sum_xx += w * (p.x * p.x + p.y * p.y);
      ++cells;
    }
  }
  r.area_px = sum_w;
  r.cells = cells;
  if (sum_w <= 0.0 || sum_w < config_.min_area_px) return r;
  r.x_px = sum_x / sum_w;
  r.y_px = sum_y / sum_w;
  // E[|p|²] − |E[p]|², the cells' own extent left out.
  r.spread_px = std::sqrt(std::max(0.0, sum_xx / sum_w - r.x_px * r.x_px - r.y_px * r.y_px));
  r.confidence = sum_w / (sum_w + config_.half_confidence_area_px);
  r.valid = true;
  return r;
}

}  // namespace fovea::centroid
