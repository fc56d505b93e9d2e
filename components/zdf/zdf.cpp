#include "zdf/zdf.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace fovea::zdf {
namespace {

template <typename T>
void require_in(const char* name, T value, T lo, T hi, const char* range) {
  if (!(value >= lo && value <= hi)) {  // also rejects NaN
    std::ostringstream s;
    s << "zdf::Filter: parameter '" << name << "' = " << value << " is out of range " << range;
    throw std::invalid_argument(s.str());
  }
}

}  // namespace

Filter::Filter(const logpolar::Retina& retina, const Config& c) : retina_(retina), config_(c) {
  require_in("quality_threshold", c.quality_threshold, 0.0, 1e4, "[0, 10000]");
  require_in("similarity_s0", c.similarity_s0, 0.0, 1e4, "[0, 10000]");
  require_in("decay_rings", c.decay_rings, 1e-3, 1e6, "[0.001, 1000000]");
  require_in("min_neighbours", c.min_neighbours, 0, 8, "[0, 8]");
  require_in("min_orientation_ratio", c.min_orientation_ratio, 0.0, 100.0, "[0, 100]");
  if (c.profile != SimilarityProfile::linear && c.profile != SimilarityProfile::exponential) {
    std::ostringstream s;
    s << "zdf::Filter: parameter 'profile' = " << static_cast<int>(c.profile)
      << " is not valid; valid values: linear, exponential";
    throw std::invalid_argument(s.str());
  }
  const int rings = retina.rings_total();
  similarity_.resize(static_cast<std::size_t>(rings));
  for (int r = 0; r < rings; ++r) {
    const double xi = r + 1.0;  // the report's ξ starts at 1
    similarity_[r] = c.profile == SimilarityProfile::linear
                         ? c.similarity_s0 * (rings + 2.0 - xi) / (rings + 1.0)
                         : c.similarity_s0 * std::exp(-(xi - 1.0) / c.decay_rings);
  }
  const cv::Size size = retina.map_size();
  for (cv::Mat* m : {&dx_left_, &dy_left_, &dx_right_, &dy_right_}) m->create(size, CV_32FC1);
  scratch_a_.create(size, CV_8UC1);
  scratch_b_.create(size, CV_8UC1);
}

bool Filter::apply(const cv::Mat& left, const cv::Mat& right, cv::Mat& mask) noexcept {
  const cv::Size size = retina_.map_size();
  if (left.type() != CV_32FC1 || right.type() != CV_32FC1 || left.size() != size ||
      right.size() != size) {
    return false;
  }
  // eq. 4.1: ∂I/∂x from ∂I/∂ξ and ∂I/∂η. The inputs are checked above, so gradient_xy's own
  // checks cannot throw, and the outputs have their final size: no allocation.
  logpolar::gradient_xy(retina_, left, dx_left_, dy_left_);
  logpolar::gradient_xy(retina_, right, dx_right_, dy_right_);
  if (mask.size() != size || mask.type() != CV_8UC1) mask.create(size, CV_8UC1);

  const int rings = size.height;
  const int sectors = size.width;
  const float q = static_cast<float>(config_.quality_threshold);
  const float ratio = static_cast<float>(config_.min_orientation_ratio);
  for (int r = 0; r < rings; ++r) {
    const float* gl = dx_left_.ptr<float>(r);
    const float* gr = dx_right_.ptr<float>(r);
    const float* hl = dy_left_.ptr<float>(r);
    const float* hr = dy_right_.ptr<float>(r);
    std::uint8_t* m = mask.ptr<std::uint8_t>(r);
    const float s = static_cast<float>(similarity_[r]);
    const bool open_ring = r == rings - 1;
    for (int c = 0; c < sectors; ++c) {
      // eq. 4.2-4.3: quality in both eyes; eq. 4.4: similarity; eq. 4.6: both.
      const bool quality = std::abs(gl[c]) > q && std::abs(gr[c]) > q;
      const bool similar = std::abs(gl[c] - gr[c]) < s;
      const bool oriented = std::abs(gl[c]) >= ratio * std::abs(hl[c]) &&
                            std::abs(gr[c]) >= ratio * std::abs(hr[c]);
      m[c] = (quality && similar && oriented && !open_ring) ? 255 : 0;
    }
  }
  if (config_.min_neighbours > 0) remove_isolated(mask);
  if (config_.close) {
    dilate_or_erode(mask, scratch_a_, true);
    dilate_or_erode(scratch_a_, mask, false);
    mask.row(rings - 1).setTo(0);
  }
  marked_ = cv::countNonZero(mask);
  return true;
}

void Filter::remove_isolated(cv::Mat& mask) noexcept {
  mask.copyTo(scratch_b_);
  const int rings = mask.rows;
  const int sectors = mask.cols;
  for (int r = 0; r < rings; ++r) {
    std::uint8_t* out = mask.ptr<std::uint8_t>(r);
    for (int c = 0; c < sectors; ++c) {
      if (!out[c]) continue;
      int n = 0;
      for (int dr = -1; dr <= 1; ++dr) {
        const int rr = r + dr;
        if (rr < 0 || rr >= rings) continue;  // rings do not wrap
        const std::uint8_t* in = scratch_b_.ptr<std::uint8_t>(rr);
        for (int dc = -1; dc <= 1; ++dc) {
          if (dr == 0 && dc == 0) continue;
          n += in[(c + dc + sectors) % sectors] != 0;  // sectors wrap around
        }
      }
      if (n < config_.min_neighbours) out[c] = 0;
    }
  }
}

void Filter::dilate_or_erode(const cv::Mat& in, cv::Mat& out, bool dilate) noexcept {
  const int rings = in.rows;
  const int sectors = in.cols;
  for (int r = 0; r < rings; ++r) {
    std::uint8_t* o = out.ptr<std::uint8_t>(r);
    for (int c = 0; c < sectors; ++c) {
      bool any = false;
      bool all = true;
      for (int dr = -1; dr <= 1; ++dr) {
        const int rr = std::clamp(r + dr, 0, rings - 1);
        const std::uint8_t* row = in.ptr<std::uint8_t>(rr);
        for (int dc = -1; dc <= 1; ++dc) {
          const bool set = row[(c + dc + sectors) % sectors] != 0;
          any = any || set;
          all = all && set;
        }
      }
      o[c] = (dilate ? any : all) ? 255 : 0;
    }
  }
}

}  // namespace fovea::zdf
