#include "optical_flow/optical_flow.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace fovea::optical_flow {
namespace {

template <typename T>
void require_in(const char* name, T value, T lo, T hi, const char* range) {
  if (!(value >= lo && value <= hi)) {  // also rejects NaN
    std::ostringstream s;
    s << "optical_flow::NormalFlow: parameter '" << name << "' = " << value << " is out of range "
      << range;
    throw std::invalid_argument(s.str());
  }
}

// The taps sum to 1.0001: normalise so smoothing keeps the mean grey level.
constexpr float kTapSum = kGaussianTaps[0] + kGaussianTaps[1] + kGaussianTaps[2] +
                          kGaussianTaps[3] + kGaussianTaps[4] + kGaussianTaps[5] + kGaussianTaps[6];

// One 3 x 3 dilation step on a log-polar mask: sectors wrap, rings are clamped.
constexpr int kMaxSectors = 4096;  // logpolar::Geometry's upper bound on sectors

void dilate_once(const cv::Mat& in, cv::Mat& out) noexcept {
  const int rings = in.rows;
  const int sectors = in.cols;
  // The OR of the three rings, padded with the wrapped sectors at both ends, then the OR of three
  // neighbouring sectors: both loops vectorise (per cell with the wrap inside, they did not).
  std::array<std::uint8_t, kMaxSectors + 2> v{};
  for (int r = 0; r < rings; ++r) {
    const std::uint8_t* a = in.ptr<std::uint8_t>(std::max(r - 1, 0));
    const std::uint8_t* b = in.ptr<std::uint8_t>(r);
    const std::uint8_t* c = in.ptr<std::uint8_t>(std::min(r + 1, rings - 1));
    std::uint8_t* o = out.ptr<std::uint8_t>(r);
    for (int s = 0; s < sectors; ++s) v[static_cast<std::size_t>(s) + 1] = a[s] | b[s] | c[s];
    v[0] = v[static_cast<std::size_t>(sectors)];
    v[static_cast<std::size_t>(sectors) + 1] = v[1];
    for (int s = 0; s < sectors; ++s) {
      const auto i = static_cast<std::size_t>(s);
      o[s] = v[i] | v[i + 1] | v[i + 2];
    }
  }
}

}  // namespace

void smooth_log_polar(const cv::Mat& in, cv::Mat& out, cv::Mat& scratch) noexcept {
  const int rings = in.rows;
  const int sectors = in.cols;
  if (scratch.size() != in.size() || scratch.type() != CV_32FC1)
    scratch.create(in.size(), CV_32FC1);
  if (out.size() != in.size() || out.type() != CV_32FC1) out.create(in.size(), CV_32FC1);
  // Along η: the sectors close a circle, so the kernel wraps. Only the three sectors at each end
  // need the wrapped index; the interior runs without it (the modulo per tap was most of the cost).
  const int interior_end = std::max(3, sectors - 3);
  for (int r = 0; r < rings; ++r) {
    const float* a = in.ptr<float>(r);
    float* o = scratch.ptr<float>(r);
    const auto wrapped = [&](int s) {
      float sum = 0.0f;
      for (int k = -3; k <= 3; ++k) sum += kGaussianTaps[k + 3] * a[((s + k) % sectors + sectors) % sectors];
      return sum / kTapSum;
    };
    for (int s = 0; s < std::min(3, sectors); ++s) o[s] = wrapped(s);
    for (int s = 3; s < interior_end; ++s) {
      const auto& g = kGaussianTaps;
      o[s] = (g[0] * a[s - 3] + g[1] * a[s - 2] + g[2] * a[s - 1] + g[3] * a[s] + g[4] * a[s + 1] +
              g[5] * a[s + 2] + g[6] * a[s + 3]) /
             kTapSum;
    }
    for (int s = interior_end; s < sectors; ++s) o[s] = wrapped(s);
  }
  // Along ξ: the centre and the outer edge are not neighbours; replicate the edge rings.
  for (int r = 0; r < rings; ++r) {
    float* o = out.ptr<float>(r);
    for (int s = 0; s < sectors; ++s) o[s] = 0.0f;
    for (int k = -3; k <= 3; ++k) {
      const float* a = scratch.ptr<float>(std::clamp(r + k, 0, rings - 1));
      const float w = kGaussianTaps[k + 3] / kTapSum;
      for (int s = 0; s < sectors; ++s) o[s] += w * a[s];
    }
  }
}

NormalFlow::NormalFlow(const logpolar::Retina& retina, const Config& c)
    : retina_(retina), config_(c) {
  require_in("min_gradient", c.min_gradient, 0.0, 1e4, "[0, 10000]");
  require_in("mask_dilation_cells", c.mask_dilation_cells, 0, 64, "[0, 64]");
  require_in("min_cells", c.min_cells, 2, 1 << 24, "[2, 16777216]");
  require_in("robust_iterations", c.robust_iterations, 0, 20, "[0, 20]");
  require_in("min_eigen_ratio", c.min_eigen_ratio, 0.0, 1.0, "[0, 1]");
  const cv::Size size = retina.map_size();
  for (cv::Mat* m : {&average_, &scratch_, &smooth_, &smooth_prev_, &time_smooth_,
                     &time_smooth_prev_, &centred_, &ix_, &iy_, &it_, &u_, &v_}) {
    m->create(size, CV_32FC1);
    m->setTo(0);
  }
  dilated_.create(size, CV_8UC1);
  dilate_scratch_.create(size, CV_8UC1);
  residuals_.resize(static_cast<std::size_t>(retina.cells()));
  used_cells_.resize(static_cast<std::size_t>(retina.cells()));
}

bool NormalFlow::update(const cv::Mat& left, const cv::Mat& right, std::int64_t dt_ns) noexcept {
  const cv::Size size = retina_.map_size();
  if (left.type() != CV_32FC1 || right.type() != CV_32FC1 || left.size() != size ||
      right.size() != size || (frames_ > 0 && dt_ns <= 0)) {
    frames_ = 0;
    ready_ = false;
    return false;
  }
  // eq. 4.14: one image for the verged pair.
  for (int r = 0; r < size.height; ++r) {
    const float* a = left.ptr<float>(r);
    const float* b = right.ptr<float>(r);
    float* o = average_.ptr<float>(r);
    for (int s = 0; s < size.width; ++s) o[s] = 0.5f * (a[s] + b[s]);
  }
  cv::swap(smooth_, smooth_prev_);
  if (config_.spatial_smoothing) {
    smooth_log_polar(average_, smooth_, scratch_);  // Fig. 4.3
  } else {
    average_.copyTo(smooth_);
  }
  cv::swap(time_smooth_, time_smooth_prev_);
  ++frames_;
  if (config_.time_smoothing) {
    if (frames_ < 2) {
      ready_ = false;
      return false;
    }
    cv::addWeighted(smooth_, 0.5, smooth_prev_, 0.5, 0.0, time_smooth_);  // eq. 4.15
  } else {
    smooth_.copyTo(time_smooth_);
  }
  const int needed = config_.time_smoothing ? 3 : 2;
  if (frames_ < needed) {
    ready_ = false;
    return false;
  }
  frames_ = needed;  // saturate: only "enough history" matters
  // Temporal derivative by the difference of consecutive (time-smoothed) maps; the spatial
  // gradient on their mean, so both are centred on the same instant.
  const float inv_dt_s = static_cast<float>(1e9 / static_cast<double>(dt_ns));
  for (int r = 0; r < size.height; ++r) {
    const float* a = time_smooth_.ptr<float>(r);
    const float* b = time_smooth_prev_.ptr<float>(r);
    float* t = it_.ptr<float>(r);
    float* m = centred_.ptr<float>(r);
    for (int s = 0; s < size.width; ++s) {
      t[s] = (a[s] - b[s]) * inv_dt_s;
      m[s] = 0.5f * (a[s] + b[s]);
    }
  }
  // eq. 4.13; the maps have their final size and type, so this cannot throw or allocate.
  logpolar::gradient_xy(retina_, centred_, ix_, iy_);
  // eq. 4.12: the flow along the gradient, the only component the constraint (4.8) fixes.
  const float min_g2 = static_cast<float>(config_.min_gradient * config_.min_gradient);
  for (int r = 0; r < size.height; ++r) {
    const float* gx = ix_.ptr<float>(r);
    const float* gy = iy_.ptr<float>(r);
    const float* t = it_.ptr<float>(r);
    float* u = u_.ptr<float>(r);
    float* v = v_.ptr<float>(r);
    for (int s = 0; s < size.width; ++s) {
      const float g2 = gx[s] * gx[s] + gy[s] * gy[s];
      const bool usable = g2 >= min_g2 && g2 > 0.0f;
      u[s] = usable ? -t[s] * gx[s] / g2 : 0.0f;
      v[s] = usable ? -t[s] * gy[s] / g2 : 0.0f;
    }
  }
  ready_ = true;
  return true;
}

Velocity NormalFlow::estimate(const cv::Mat& mask) noexcept {
  Velocity out;
  const cv::Size size = retina_.map_size();
  if (!ready_ || mask.type() != CV_8UC1 || mask.size() != size) return out;
  const float min_g2 = static_cast<float>(config_.min_gradient * config_.min_gradient);
  const int sectors = size.width;
  const cv::Mat* use = &mask;
  for (int k = 0; k < config_.mask_dilation_cells; ++k) {
    // Ping-pong between the two buffers; the caller's mask is never written.
    cv::Mat& out = (k % 2 == 0) ? dilated_ : dilate_scratch_;
    dilate_once(*use, out);
    use = &out;
  }
  int n = 0;
  for (int r = 0; r < size.height - 1; ++r) {  // the open outer ring pools the image corners
    const std::uint8_t* m = use->ptr<std::uint8_t>(r);
    const float* gx = ix_.ptr<float>(r);
    const float* gy = iy_.ptr<float>(r);
    for (int s = 0; s < sectors; ++s) {
      if (m[s] && gx[s] * gx[s] + gy[s] * gy[s] >= min_g2) used_cells_[n++] = r * sectors + s;
    }
  }
  out.cells = n;
  if (n < config_.min_cells) return out;
  const float* gx = ix_.ptr<float>(0);
  const float* gy = iy_.ptr<float>(0);
  const float* gt = it_.ptr<float>(0);
  double u = 0.0, v = 0.0, scale = 0.0;
  for (int pass = 0; pass <= config_.robust_iterations; ++pass) {
    // Weighted normal equations of eq. 4.9 over the cells; Huber weights after the first pass.
    double a11 = 0, a12 = 0, a22 = 0, b1 = 0, b2 = 0;
    for (int i = 0; i < n; ++i) {
      const int c = used_cells_[i];
      double w = 1.0;
      if (pass > 0 && scale > 0.0) {
        const double res = std::abs(gx[c] * u + gy[c] * v + gt[c]);
        const double k = 1.345 * scale;
        w = res <= k ? 1.0 : k / res;
      }
      a11 += w * gx[c] * gx[c];
      a12 += w * gx[c] * gy[c];
      a22 += w * gy[c] * gy[c];
      b1 -= w * gx[c] * gt[c];
      b2 -= w * gy[c] * gt[c];
    }
    const double det = a11 * a22 - a12 * a12;
    const double half_trace = 0.5 * (a11 + a22);
    const double root = std::sqrt(std::max(0.0, half_trace * half_trace - det));
    const double lambda_max = half_trace + root;
    const double lambda_min = half_trace - root;
    out.eigen_ratio = lambda_max > 0.0 ? lambda_min / lambda_max : 0.0;
    if (!(out.eigen_ratio >= config_.min_eigen_ratio) || det <= 0.0) return out;
    u = (a22 * b1 - a12 * b2) / det;
    v = (a11 * b2 - a12 * b1) / det;
    // Robust scale: 1.4826 × the median absolute residual.
    double sum2 = 0.0;
    for (int i = 0; i < n; ++i) {
      const int c = used_cells_[i];
      const float res = static_cast<float>(gx[c] * u + gy[c] * v + gt[c]);
      residuals_[i] = std::abs(res);
      sum2 += static_cast<double>(res) * res;
    }
    out.rms_residual = std::sqrt(sum2 / n);
    // The scale weights the next pass: the last pass needs none (the selection was a third of
    // estimate()'s time at 2 robust iterations, control_bench BM_OpticalFlow).
    if (pass == config_.robust_iterations) break;
    std::nth_element(residuals_.begin(), residuals_.begin() + n / 2, residuals_.begin() + n);
    scale = 1.4826 * residuals_[n / 2];
  }
  out.x_px_s = u;
  out.y_px_s = v;
  out.valid = std::isfinite(u) && std::isfinite(v);
  return out;
}

}  // namespace fovea::optical_flow
