#include "centroid/centroid.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>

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

// out[i] |= in[i], eight bytes at a time (-O2 does not vectorise the byte loop).
void or_into(std::uint8_t* out, const std::uint8_t* in, int n) noexcept {
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t a, b;
    std::memcpy(&a, out + i, 8);
    std::memcpy(&b, in + i, 8);
    a |= b;
    std::memcpy(out + i, &a, 8);
  }
  for (; i < n; ++i) out[i] |= in[i];
}

}  // namespace

Centroid::Centroid(const logpolar::Retina& retina, const Config& c)
    : config_(c), map_size_(retina.map_size()) {
  require_in("min_area_px", c.min_area_px, 0.0, 1e9, "[0, 1e9]");
  require_in("half_confidence_area_px", c.half_confidence_area_px, 1e-3, 1e9, "[0.001, 1e9]");
  const double cx = (retina.width_px() - 1) / 2.0;
  const double cy = (retina.height_px() - 1) / 2.0;
  require_in("cluster_dilation_cells", c.cluster_dilation_cells, 0, 64, "[0, 64]");
  require_in("extent_trim_cells", c.extent_trim_cells, 0, 1000, "[0, 1000]");
  if (c.estimate != Estimate::area_weighted && c.estimate != Estimate::extent) {
    throw std::invalid_argument("centroid::Centroid: parameter 'estimate' = " +
                                std::to_string(static_cast<int>(c.estimate)) +
                                " is not valid; valid values: area_weighted, extent");
  }
  const auto cells = static_cast<std::size_t>(retina.cells());
  area_px_.resize(cells);
  offset_px_.resize(cells);
  std::vector<double> x0(cells, 1e300), x1(cells, -1e300), y0(cells, 1e300), y1(cells, -1e300);
  for (int y = 0; y < retina.height_px(); ++y) {
    for (int x = 0; x < retina.width_px(); ++x) {
      const int cell = retina.cell_of_pixel(x, y);
      x0[cell] = std::min(x0[cell], x - 0.5 - cx);
      x1[cell] = std::max(x1[cell], x + 0.5 - cx);
      y0[cell] = std::min(y0[cell], y - 0.5 - cy);
      y1[cell] = std::max(y1[cell], y + 0.5 - cy);
    }
  }
  bounds_px_.resize(cells);
  for (int cell = 0; cell < retina.cells(); ++cell) {
    area_px_[cell] = retina.is_open(cell) ? 0.0 : retina.pixel_count(cell);
    offset_px_[cell] = retina.cell_centre_px(cell) - cv::Point2d(cx, cy);
    if (x0[cell] > x1[cell]) {  // a cell without pixels: its centre
      x0[cell] = x1[cell] = offset_px_[cell].x;
      y0[cell] = y1[cell] = offset_px_[cell].y;
    }
    bounds_px_[cell] = cv::Rect2d(x0[cell], y0[cell], x1[cell] - x0[cell], y1[cell] - y0[cell]);
  }
  grown_.create(map_size_, CV_8UC1);
  wrapped_.resize(static_cast<std::size_t>(map_size_.width) +
                  2 * static_cast<std::size_t>(c.cluster_dilation_cells));
  scratch_.create(map_size_, CV_8UC1);
  label_.resize(cells);
  runs_.resize(cells);
  parent_.resize(cells);
  cluster_area_.resize(cells);
  for (auto* v : {&low_x_, &high_x_, &low_y_, &high_y_}) v->resize(cells);
}

int Centroid::largest_cluster(const cv::Mat& mask) noexcept {
  const int rings = mask.rows;
  const int sectors = mask.cols;
  // Grow the marks by d = cluster_dilation_cells steps of 3 x 3 in log-polar (sectors wrap, rings
  // clamp): one (2d + 1) square, done as a pass along the sectors and one across the rings. A gap
  // of d cells is a Cartesian gap that grows with the eccentricity, as the cells do.
  const int d = std::min(config_.cluster_dilation_cells, sectors);
  for (int r = 0; r < rings; ++r) {
    const std::uint8_t* in = mask.ptr<std::uint8_t>(r);
    std::uint8_t* row = wrapped_.data();  // the ring with d sectors wrapped on each side
    std::copy(in + sectors - d, in + sectors, row);
    std::copy(in, in + sectors, row + d);
    std::copy(in, in + d, row + d + sectors);
    std::uint8_t* o = scratch_.ptr<std::uint8_t>(r);
    std::copy(row, row + sectors, o);
    for (int k = 1; k <= 2 * d; ++k) or_into(o, row + k, sectors);
  }
  for (int r = 0; r < rings; ++r) {
    std::uint8_t* o = grown_.ptr<std::uint8_t>(r);
    std::fill(o, o + sectors, std::uint8_t{0});
    for (int rr = std::max(0, r - d); rr <= std::min(rings - 1, r + d); ++rr) {
      or_into(o, scratch_.ptr<std::uint8_t>(rr), sectors);
    }
  }
  // Connected clusters of the grown mask (8-connected, sectors wrap, the innermost ring's cells
  // all touch the centre), found on runs of grown sectors: the runs of one ring join the runs of
  // the previous ring they overlap or touch diagonally, through a union-find. Each cluster is
  // scored by the marked area of the original mask.
  int runs = 0, ring_first = 0;
  for (int r = 0; r < rings; ++r) {
    const std::uint8_t* g = grown_.ptr<std::uint8_t>(r);
    const int first = runs;
    for (int c = 0; c < sectors;) {
      if (!g[c]) {
        ++c;
        continue;
      }
      const int c0 = c;
      while (c < sectors && g[c]) ++c;
      runs_[runs] = Run{r, c0, c - 1};
      parent_[runs] = runs;
      ++runs;
    }
    // The ring closes on itself: a run ending at the last sector touches one starting at 0.
    if (runs - first >= 2 && runs_[first].c0 == 0 && runs_[runs - 1].c1 == sectors - 1) {
      unite(first, runs - 1);
    }
    if (r == 0) {
      for (int i = first + 1; i < runs; ++i) unite(first, i);
    } else {
      for (int a = ring_first; a < first; ++a) {
        for (int b = first; b < runs; ++b) {
          const Run& p = runs_[a];
          const Run& q = runs_[b];
          const bool overlap = p.c0 <= q.c1 + 1 && q.c0 <= p.c1 + 1;
          const bool across_seam =
              (p.c1 == sectors - 1 && q.c0 == 0) || (q.c1 == sectors - 1 && p.c0 == 0);
          if (overlap || across_seam) unite(a, b);
        }
      }
    }
    ring_first = first;
  }
  std::fill(cluster_area_.begin(), cluster_area_.begin() + runs, 0.0);
  for (int i = 0; i < runs; ++i) {
    const int root = find(i);
    const Run& run = runs_[i];
    const int base = run.ring * sectors;
    const std::uint8_t* m = mask.ptr<std::uint8_t>(run.ring);
    double area = 0.0;
    for (int c = run.c0; c <= run.c1; ++c) {
      label_[base + c] = root;
      if (m[c]) area += area_px_[base + c];
    }
    cluster_area_[root] += area;
  }
  int best = -1;
  for (int i = 0; i < runs; ++i) {
    if (parent_[i] == i && (best < 0 || cluster_area_[i] > cluster_area_[best])) best = i;
  }
  return best;
}

int Centroid::find(int run) noexcept {
  while (parent_[run] != run) {
    parent_[run] = parent_[parent_[run]];
    run = parent_[run];
  }
  return run;
}

void Centroid::unite(int a, int b) noexcept {
  a = find(a);
  b = find(b);
  if (a != b) parent_[std::max(a, b)] = std::min(a, b);
}

Result Centroid::compute(const cv::Mat& mask) noexcept {
  Result r;
  if (mask.type() != CV_8UC1 || mask.size() != map_size_ || !mask.isContinuous()) return r;
  const bool clustered = config_.cluster_dilation_cells > 0;
  const int chosen = clustered ? largest_cluster(mask) : -1;
  double sum_w = 0.0, sum_x = 0.0, sum_y = 0.0, sum_xx = 0.0;
  int cells = 0;
  for (int ring = 0; ring < mask.rows; ++ring) {
    const std::uint8_t* m = mask.ptr<std::uint8_t>(ring);
    for (int s = 0; s < mask.cols; ++s) {
      if (!m[s]) continue;
      const int cell = ring * mask.cols + s;
      const double w = area_px_[cell];
      if (w <= 0.0 || (clustered && label_[cell] != chosen)) continue;
      const cv::Point2d p = offset_px_[cell];
      sum_w += w;
      sum_x += w * p.x;
      sum_y += w * p.y;
      sum_xx += w * (p.x * p.x + p.y * p.y);
      const cv::Rect2d& b = bounds_px_[cell];
      low_x_[cells] = b.x;
      high_x_[cells] = b.x + b.width;
      low_y_[cells] = b.y;
      high_y_[cells] = b.y + b.height;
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
  if (config_.estimate == Estimate::extent) {
    // The k-th outermost bound on each side: k = extent_trim_cells, fewer for small clusters.
    const int k = std::min(config_.extent_trim_cells, (cells - 1) / 2);
    const auto low = [&](std::vector<double>& v) {
      std::nth_element(v.begin(), v.begin() + k, v.begin() + cells);
      return v[k];
    };
    const auto high = [&](std::vector<double>& v) {
      std::nth_element(v.begin(), v.begin() + (cells - 1 - k), v.begin() + cells);
      return v[cells - 1 - k];
    };
    r.x_px = 0.5 * (low(low_x_) + high(high_x_));
    r.y_px = 0.5 * (low(low_y_) + high(high_y_));
  }
  return r;
}

}  // namespace fovea::centroid
