#include "finder/finder.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace fovea::finder {
namespace {

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("finder: parameter " + what);
}

template <class T>
void check_range(const char* name, T value, T lo, T hi) {
  if (!(value >= lo && value <= hi)) {
    bad("'" + std::string(name) + "' = " + cv::format("%g", static_cast<double>(value)) +
        " is out of range [" + cv::format("%g", static_cast<double>(lo)) + ", " +
        cv::format("%g", static_cast<double>(hi)) + "]");
  }
}

int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
int ceil_div(int a, int b) { return -floor_div(-a, b); }

}  // namespace

void Config::validate() const {
  check_range("downscale", downscale, 1, 8);
  check_range("min_disparity_px", min_disparity_px, -512, 511);
  check_range("max_disparity_px", max_disparity_px, -511, 512);
  if (max_disparity_px <= min_disparity_px) {
    bad("'max_disparity_px' = " + std::to_string(max_disparity_px) +
        " must be greater than min_disparity_px = " + std::to_string(min_disparity_px));
  }
  if (max_disparity_px - min_disparity_px > 256 * downscale) {
    bad("'max_disparity_px' - 'min_disparity_px' = " +
        std::to_string(max_disparity_px - min_disparity_px) + " is more than 256 x downscale = " +
        std::to_string(256 * downscale) + " (the cost volume's disparities at map resolution)");
  }
  check_range("block_px", block_px, 3, 31);
  if (block_px % 2 == 0) bad("'block_px' = " + std::to_string(block_px) + " must be odd");
  check_range("min_texture", min_texture, 0.0, 31.0);
  check_range("uniqueness_percent", uniqueness_percent, 0, 100);
  check_range("lr_tolerance_px", lr_tolerance_px, 0, 8);
  check_range("min_area_px", min_area_px, 1.0, 1e7);
  check_range("disparity_tolerance_px", disparity_tolerance_px, 0.25, 64.0);
  check_range("tie_disparity_px", tie_disparity_px, 0.25, 64.0);
  check_range("max_extent_fraction", max_extent_fraction, 0.01, 1.0);
  check_range("min_relief_px", min_relief_px, 0.0, 256.0);
  check_range("min_size_m", min_size_m, 0.0, 10.0);
  check_range("min_edge_width_px", min_edge_width_px, 0.0, 1024.0);
}

bool ranks_before(const Candidate& a, const Candidate& b, double tie_disparity_px) noexcept {
  // A grid of tie_disparity_px keeps the order a strict weak ordering (a plain |da - db| < tie
  // would not be transitive); within one step of it the larger region wins.
  const double ka = std::floor(a.disparity_px / tie_disparity_px);
  const double kb = std::floor(b.disparity_px / tie_disparity_px);
  if (ka != kb) return ka > kb;
  return a.area_px > b.area_px;
}

namespace {

constexpr int kGradientCap = 31;  // StereoBM's x-Sobel prefilter cap: gradients clamp to ±31

// Sum over the block x block window around each pixel of a w x h image (borders replicated):
// one column sum per x carried down the rows, then each row's sums added across the window. The
// additions across are independent per x (they vectorise, a running sum along the row would
// not); `column` holds w + block - 1 sums, the edge ones replicated.
template <class In>
void box_sum(const In* image, int w, int h, int block, std::uint16_t* column,
             std::uint16_t* out) noexcept {
  const int r = block / 2;
  const auto row = [&](int y) {
    return image + static_cast<std::ptrdiff_t>(std::clamp(y, 0, h - 1)) * w;
  };
  std::uint16_t* col = column + r;
  for (int x = 0; x < w; ++x) col[x] = 0;
  for (int k = -r; k <= r; ++k) {
    const In* a = row(k);
    for (int x = 0; x < w; ++x) col[x] = static_cast<std::uint16_t>(col[x] + a[x]);
  }
  for (int y = 0; y < h; ++y) {
    for (int k = 1; k <= r; ++k) {
      col[-k] = col[0];
      col[w - 1 + k] = col[w - 1];
    }
    std::uint16_t* o = out + static_cast<std::ptrdiff_t>(y) * w;
    for (int x = 0; x < w; ++x) o[x] = column[x];
    for (int k = 1; k < block; ++k) {
      const std::uint16_t* c = column + k;
      for (int x = 0; x < w; ++x) o[x] = static_cast<std::uint16_t>(o[x] + c[x]);
    }
    const In* add = row(y + r + 1);
    const In* sub = row(y - r);
    for (int x = 0; x < w; ++x) col[x] = static_cast<std::uint16_t>(col[x] + add[x] - sub[x]);
  }
}

// The disparity at a point, refined at full resolution: the normalised cross-correlation of the
// left eye's patch of side `side` around (x, y) with the right eye's along x, over integer shifts
// within `radius` of `guess`, and a parabola through the peak and its neighbours. Returns false
// (leaving `disparity`) where the patch does not fit or the peak is at the edge of the search.
bool refine_disparity(const cv::Mat& left, const cv::Mat& right, int x, int y, int dy, int side,
                      double guess, int radius, double& disparity) noexcept {
  const int half = side / 2;
  const int g = static_cast<int>(std::lround(guess));
  if (y - half < 0 || y + half >= left.rows || x - half < 0 || x + half >= left.cols ||
      y + dy - half < 0 || y + dy + half >= right.rows ||
      x - half - (g + radius) < 0 || x + half - (g - radius) >= left.cols) {
    return false;
  }
  const double n = static_cast<double>(side) * side;
  double sl = 0, sll = 0;
  for (int v = -half; v <= half; ++v) {
    const std::uint8_t* l = left.ptr<std::uint8_t>(y + v) + x;
    for (int u = -half; u <= half; ++u) {
      sl += l[u];
      sll += l[u] * l[u];
    }
  }
  const double var_l = sll - sl * sl / n;
  if (var_l <= 0) return false;
  constexpr int kMaxShifts = 129;
  double score[kMaxShifts];
  const int shifts = 2 * radius + 1;
  int best = -1;
  for (int k = 0; k < shifts; ++k) {
    const int s = g - radius + k;
    double sr = 0, srr = 0, slr = 0;
    for (int v = -half; v <= half; ++v) {
      const std::uint8_t* l = left.ptr<std::uint8_t>(y + v) + x;
      const std::uint8_t* r = right.ptr<std::uint8_t>(y + dy + v) + x - s;
      int a = 0, b = 0, c = 0;
      for (int u = -half; u <= half; ++u) {
        a += r[u];
        b += r[u] * r[u];
        c += l[u] * r[u];
      }
      sr += a;
      srr += b;
      slr += c;
    }
    const double var_r = srr - sr * sr / n;
    score[k] = var_r > 0 ? (slr - sl * sr / n) / std::sqrt(var_l * var_r) : -1.0;
    if (best < 0 || score[k] > score[best]) best = k;
  }
  if (best <= 0 || best >= shifts - 1) return false;
  const double a = score[best - 1], b = score[best], c = score[best + 1];
  const double curvature = a + c - 2 * b;
  const double offset = curvature < 0 ? std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5) : 0.0;
  disparity = g - radius + best + offset;
  return true;
}

}  // namespace

Finder::Finder(const Config& config) : config_(config) {
  config_.validate();
  const int ds = config_.downscale;
  min_d_ = floor_div(config_.min_disparity_px, ds);
  num_d_ = ceil_div(config_.max_disparity_px, ds) - min_d_ + 1;
  config_min_d_ = min_d_;
}

namespace {

// An image point (full-resolution px from the centre) of an eye turned by `turn_rad` about its
// vertical axis, in the view of the same eye turned back to the parallel axes: the ray (x/f, y/f,
// 1) rotated about y.
cv::Point2d turned(double x, double y, double turn_rad, double f) noexcept {
  const double c = std::cos(turn_rad), s = std::sin(turn_rad);
  const double z = -(x / f) * s + c;
  return {f * ((x / f) * c + s) / z, y / z};
}

}  // namespace

Result Finder::find(const cv::Mat& left, const cv::Mat& right, const Eyes& eyes) noexcept {
  if (!(eyes.focal_px > 0) || !std::isfinite(eyes.vergence_deg) ||
      std::abs(eyes.vergence_deg) >= 90.0) {
    return find(left, right);
  }
  rectified_ = true;
  depth_known_ = true;
  view_ = ViewGeometry{};  // the parallel eyes' own views: infinity at 0, centred
  half_vergence_rad_ = eyes.vergence_deg * M_PI / 360.0;
  focal_px_ = eyes.focal_px;
  baseline_m_ = std::isfinite(eyes.baseline_m) && eyes.baseline_m > 0 ? eyes.baseline_m : 0.0;
  min_d_ = floor_div(-16, config_.downscale);
  Result r = find_in_range(left, right);
  rectified_ = false;
  depth_known_ = false;
  min_d_ = config_min_d_;
  return r;
}

Result Finder::find(const cv::Mat& left, const cv::Mat& right, const ViewGeometry& view) noexcept {
  rectified_ = false;
  depth_known_ = std::isfinite(view.infinity_disparity_px) && std::isfinite(view.centre_x_px) &&
                 std::isfinite(view.centre_y_px);
  view_ = view;
  min_d_ = config_min_d_;
  Result r = find_in_range(left, right);
  depth_known_ = false;
  return r;
}

Result Finder::find(const cv::Mat& left, const cv::Mat& right) noexcept {
  rectified_ = false;
  depth_known_ = false;
  min_d_ = config_min_d_;
  return find_in_range(left, right);
}

void Finder::prepare(const cv::Mat& image, cv::Mat& grey, cv::Mat& small_view,
                     std::vector<std::uint8_t>& gradient, double turn_rad) noexcept {
  const cv::Mat* src = &image;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    src = &grey;
  }
  cv::resize(*src, small_view, cv::Size(w_, h_), 0, 0, cv::INTER_AREA);
  const cv::Mat* view = &small_view;
  if (rectified_) {
    rectify(small_view, turn_rad);
    view = &warped_;
  }
  const cv::Mat& small = *view;
  // x-Sobel, clamped to ±31 and offset to 0..62, as StereoBM's XSOBEL prefilter: matching
  // gradients, not grey levels, makes the cost blind to the eyes' different exposures.
  for (int y = 0; y < h_; ++y) {
    const std::uint8_t* up = small.ptr<std::uint8_t>(std::max(y - 1, 0));
    const std::uint8_t* mid = small.ptr<std::uint8_t>(y);
    const std::uint8_t* down = small.ptr<std::uint8_t>(std::min(y + 1, h_ - 1));
    std::uint8_t* g = gradient.data() + static_cast<std::ptrdiff_t>(y) * w_;
    for (int x = 0; x < w_; ++x) {
      const int l = std::max(x - 1, 0), r = std::min(x + 1, w_ - 1);
      const int d = (up[r] - up[l]) + 2 * (mid[r] - mid[l]) + (down[r] - down[l]);
      g[x] = static_cast<std::uint8_t>(std::clamp(d, -kGradientCap, kGradientCap) + kGradientCap);
    }
  }
}

Result Finder::find_in_range(const cv::Mat& left, const cv::Mat& right) noexcept {
  Result result;
  if (left.empty() || left.size() != right.size() || left.type() != right.type() ||
      (left.type() != CV_8UC3 && left.type() != CV_8UC1) ||
      left.cols / config_.downscale < config_.block_px ||
      left.rows / config_.downscale < config_.block_px) {
    return result;
  }
  try {
    full_w_ = left.cols;
    full_h_ = left.rows;
    w_ = left.cols / config_.downscale;
    h_ = left.rows / config_.downscale;
    const std::size_t n = static_cast<std::size_t>(w_) * h_;
    if (column_.size() != static_cast<std::size_t>(w_ + config_.block_px - 1) ||
        label_.size() != n) {  // the first pair of this size
      grad_l_.resize(n);
      grad_r_.resize(n);
      cost_.resize(n * num_d_);
      column_.resize(w_ + config_.block_px - 1);
      texture_.resize(n);
      best_cost_.resize(n);
      second_cost_.resize(n);
      right_best_cost_.resize(n);
      best_d_.resize(n);
      right_best_d_.resize(n);
      label_.resize(n);
      queue_.resize(n);
      values_.resize(n);
      diff_.resize(n);
    }
    disparity_.create(h_, w_, CV_16SC1);
    if (rectified_) warped_.create(h_, w_, CV_8UC1);
    // The left eye is turned by +v/2 (towards the right eye), the right by -v/2: turning each
    // back puts a point at infinity straight ahead at the centre of both views.
    prepare(left, grey_l_, small_l_, grad_l_, half_vergence_rad_);
    prepare(right, grey_r_, small_r_, grad_r_, -half_vergence_rad_);
  } catch (...) {  // cv::Exception or bad_alloc: a rejected pair, the per-frame path goes on
    return result;
  }
  result.accepted = true;
  match();
  segment(result);
  // Each candidate's disparity at its centre, at full resolution: the low-resolution median is
  // the region's, a quarter-pixel there is a pixel here, and a slanted or bent object has another
  // disparity at the point a saccade and vergence will go to.
  const cv::Mat& gl = left.channels() == 3 ? grey_l_ : left;
  const cv::Mat& gr = right.channels() == 3 ? grey_r_ : right;
  const int side = 8 * config_.downscale - 1;
  for (std::size_t k = 0; k < result.count; ++k) {
    Candidate& c = result.candidates[k];
    c.right_y_px = c.y_px;
    if (!rectified_) {
      const int x = static_cast<int>(std::lround(c.x_px + (full_w_ - 1) / 2.0));
      const int y = static_cast<int>(std::lround(c.y_px + (full_h_ - 1) / 2.0));
      refine_disparity(gl, gr, x, y, 0, side, c.disparity_px, 2 * config_.downscale,
                       c.disparity_px);
      continue;
    }
    // Found in the rectified views: the centre in the left eye's own image, the matching point in
    // the right's (its row differs away from the middle), their disparity refined along that row.
    // The policy ranks by the rectified disparity (nearness); the refinement moves it alike.
    const cv::Point2d l = turned(c.x_px, c.y_px, -half_vergence_rad_, focal_px_);
    const cv::Point2d r = turned(c.x_px - c.disparity_px, c.y_px, half_vergence_rad_, focal_px_);
    const int x = static_cast<int>(std::lround(l.x + (full_w_ - 1) / 2.0));
    const int y = static_cast<int>(std::lround(l.y + (full_h_ - 1) / 2.0));
    const int dy = static_cast<int>(std::lround(r.y - l.y));
    double eyes_disparity = l.x - r.x;
    const double coarse = eyes_disparity;
    refine_disparity(gl, gr, x, y, dy, side, coarse, 2 * config_.downscale, eyes_disparity);
    rank_key_[k] = c.disparity_px + (eyes_disparity - coarse);
    c.x_px = l.x;
    c.y_px = l.y;
    c.disparity_px = eyes_disparity;
    c.right_y_px = l.y + dy;
  }
  if (rectified_) {
    // Sorted by the rectified disparities (the eyes' own grow towards the image sides).
    for (std::size_t k = 0; k < result.count; ++k) order_[k] = k;
    std::sort(order_.begin(), order_.begin() + result.count, [this, &result](std::size_t a, std::size_t b) {
      Candidate ca = result.candidates[a], cb = result.candidates[b];
      ca.disparity_px = rank_key_[a];
      cb.disparity_px = rank_key_[b];
      return ranks_before(ca, cb, config_.tie_disparity_px);
    });
    const std::array<Candidate, Result::kCapacity> found = result.candidates;
    for (std::size_t k = 0; k < result.count; ++k) result.candidates[k] = found[order_[k]];
  } else {
    std::sort(result.candidates.begin(), result.candidates.begin() + result.count,
              [this](const Candidate& a, const Candidate& b) {
                return ranks_before(a, b, config_.tie_disparity_px);
              });
  }
  result.found = result.count > 0;
  if (result.found) result.best = result.candidates[0];
  return result;
}

// The small view of an eye turned by `turn_rad`, seen from the parallel axes: each pixel of the
// rectified view samples the eye's view where its ray falls (bilinear, edges replicated, so that
// what the eye did not see is flat and untextured: never matched). At the small resolution the
// warp costs less than the resize before it.
void Finder::rectify(const cv::Mat& small, double turn_rad) noexcept {
  const double sx = static_cast<double>(full_w_) / w_, sy = static_cast<double>(full_h_) / h_;
  const double cx = (full_w_ - 1) / 2.0, cy = (full_h_ - 1) / 2.0;
  for (int v = 0; v < h_; ++v) {
    std::uint8_t* out = warped_.ptr<std::uint8_t>(v);
    const double y = (v + 0.5) * sy - 0.5 - cy;
    for (int u = 0; u < w_; ++u) {
      const double x = (u + 0.5) * sx - 0.5 - cx;
      const cv::Point2d p = turned(x, y, -turn_rad, focal_px_);
      const double us = std::clamp((p.x + cx + 0.5) / sx - 0.5, 0.0, w_ - 1.0);
      const double vs = std::clamp((p.y + cy + 0.5) / sy - 0.5, 0.0, h_ - 1.0);
      const int u0 = std::min(static_cast<int>(us), w_ - 2);
      const int v0 = std::min(static_cast<int>(vs), h_ - 2);
      const double a = us - u0, b = vs - v0;
      const std::uint8_t* r0 = small.ptr<std::uint8_t>(v0);
      const std::uint8_t* r1 = small.ptr<std::uint8_t>(v0 + 1);
      const double top = r0[u0] + a * (r0[u0 + 1] - r0[u0]);
      const double bottom = r1[u0] + a * (r1[u0 + 1] - r1[u0]);
      out[u] = static_cast<std::uint8_t>(std::lround(top + b * (bottom - top)));
    }
  }
}

void Finder::match() noexcept {
  const int w = w_, h = h_;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  const int block = config_.block_px;
  // The cost volume: for each disparity d, the block sum of |gl(x) - gr(x - d)| (right pixels
  // beyond the border replicate the edge column; such centres are not used below).
  for (int di = 0; di < num_d_; ++di) {
    const int d = min_d_ + di;
    for (int y = 0; y < h; ++y) {
      const std::uint8_t* gl = grad_l_.data() + static_cast<std::ptrdiff_t>(y) * w;
      const std::uint8_t* gr = grad_r_.data() + static_cast<std::ptrdiff_t>(y) * w;
      std::uint8_t* a = diff_.data() + static_cast<std::ptrdiff_t>(y) * w;
      const int lo = std::clamp(d, 0, w), hi = std::clamp(w + d, 0, w);
      for (int x = 0; x < lo; ++x) a[x] = static_cast<std::uint8_t>(std::abs(gl[x] - gr[0]));
      for (int x = lo; x < hi; ++x) a[x] = static_cast<std::uint8_t>(std::abs(gl[x] - gr[x - d]));
      for (int x = std::max(hi, lo); x < w; ++x) {
        a[x] = static_cast<std::uint8_t>(std::abs(gl[x] - gr[w - 1]));
      }
    }
    box_sum(diff_.data(), w, h, block, column_.data(), cost_.data() + n * di);
  }
  // Winner takes all, in both views: the left pixel x at disparity d is the right pixel x - d.
  std::fill(best_cost_.begin(), best_cost_.end(), UINT16_MAX);
  std::fill(right_best_cost_.begin(), right_best_cost_.end(), UINT16_MAX);
  std::fill(second_cost_.begin(), second_cost_.end(), UINT16_MAX);
  // The loops are branch-free (selects, not ifs) so that they vectorise.
  for (int di = 0; di < num_d_; ++di) {
    const int d = min_d_ + di;
    const int lo = std::clamp(d, 0, w), hi = std::clamp(w + d, 0, w);
    const auto dv = static_cast<std::int16_t>(di);
    for (int y = 0; y < h; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      const std::uint16_t* c = cost_.data() + n * di + row;
      std::uint16_t* b = best_cost_.data() + row;
      std::int16_t* bd = best_d_.data() + row;
      std::uint16_t* rb = right_best_cost_.data() + row - d;  // rb[x]: right pixel x - d
      std::int16_t* rbd = right_best_d_.data() + row - d;
      for (int x = lo; x < hi; ++x) {
        const std::uint16_t v = c[x];
        const bool left_better = v < b[x];
        b[x] = left_better ? v : b[x];
        bd[x] = left_better ? dv : bd[x];
        const bool right_better = v < rb[x];
        rb[x] = right_better ? v : rb[x];
        rbd[x] = right_better ? dv : rbd[x];
      }
    }
  }
  // StereoBM's uniqueness test: the best cost must beat every disparity but its neighbours by
  // uniqueness_percent.
  for (int di = 0; di < num_d_; ++di) {
    const int d = min_d_ + di;
    const int lo = std::clamp(d, 0, w), hi = std::clamp(w + d, 0, w);
    for (int y = 0; y < h; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      const std::uint16_t* c = cost_.data() + n * di + row;
      const std::int16_t* __restrict bd = best_d_.data() + row;
      std::uint16_t* __restrict second = second_cost_.data() + row;
      const auto below = static_cast<std::int16_t>(di - 1),
                 above = static_cast<std::int16_t>(di + 1);
      for (int x = lo; x < hi; ++x) {
        const bool other = (bd[x] < below) | (bd[x] > above);
        const std::uint16_t v = other ? c[x] : std::uint16_t{UINT16_MAX};
        second[x] = v < second[x] ? v : second[x];
      }
    }
  }
  // Texture: the block sum of |x-gradient| of the left image.
  for (std::size_t i = 0; i < n; ++i) {
    diff_[i] = static_cast<std::uint8_t>(std::abs(grad_l_[i] - kGradientCap));
  }
  box_sum(diff_.data(), w, h, block, column_.data(), texture_.data());
  const double min_texture = config_.min_texture * block * block;
  const int u = config_.uniqueness_percent;
  for (int y = 0; y < h; ++y) {
    std::int16_t* out = disparity_.ptr<std::int16_t>(y);
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      const std::size_t i = row + x;
      out[x] = kInvalid;
      const int best = best_cost_[i];
      if (best == UINT16_MAX || texture_[i] < min_texture) continue;
      if (second_cost_[i] != UINT16_MAX && 100 * second_cost_[i] < (100 + u) * best) continue;
      const int di = best_d_[i];
      const int d = min_d_ + di;
      if (std::abs(right_best_d_[row + x - d] - di) > config_.lr_tolerance_px) continue;
      // Sub-pixel: the parabola through the costs at d - 1, d, d + 1.
      double offset = 0.0;
      if (di > 0 && di + 1 < num_d_) {
        const int minus = cost_[n * (di - 1) + i], plus = cost_[n * (di + 1) + i];
        const int curvature = minus + plus - 2 * best;
        if (curvature > 0) offset = std::clamp(0.5 * (minus - plus) / curvature, -0.5, 0.5);
      }
      out[x] = static_cast<std::int16_t>(std::lround((d + offset) * 16.0));
    }
  }
}

// The box's centre in space: the plane d = a + b x + c y fitted to the region's disparities (a
// plane in space has disparities linear in the image of parallel eyes) gives the depth of each
// side's middle, Z ~ 1 / (d - infinity), and the midpoint of two points in space is seen at the
// depth-weighted mean of their image coordinates, (x1 Z1 + x2 Z2) / (Z1 + Z2), each from the
// principal point. Left as the box's centre where the fit is degenerate or a side is not nearer
// than infinity by kMinDepthDisparityPx.
void Finder::centre_in_space(std::size_t begin, std::size_t end, int x_lo, int x_hi, int y_lo,
                             int y_hi, double& cx, double& cy) const noexcept {
  constexpr double kMinDepthDisparityPx = 2.0;
  const int w = disparity_.cols;
  // Least squares over the region's pixels, x and y from the box's centre (map px).
  double n = 0, x1 = 0, y1 = 0, d1 = 0, xx = 0, yy = 0, xy = 0, xd = 0, yd = 0;
  for (std::size_t k = begin; k < end; ++k) {
    const double x = queue_[k] % w - cx, y = queue_[k] / w - cy;
    const double d = disparity_.at<std::int16_t>(queue_[k] / w, queue_[k] % w) / 16.0;
    n += 1;
    x1 += x;
    y1 += y;
    d1 += d;
    xx += x * x;
    yy += y * y;
    xy += x * y;
    xd += x * d;
    yd += y * d;
  }
  const cv::Matx33d m(n, x1, y1, x1, xx, xy, y1, xy, yy);
  if (n < 3 || !(std::abs(cv::determinant(m)) > 1e-9)) return;
  const cv::Matx31d abc = m.solve(cv::Matx31d(d1, xd, yd), cv::DECOMP_LU);  // on the stack
  const double scale = static_cast<double>(full_w_) / w;  // full-resolution px per map px
  const double sy_scale = static_cast<double>(full_h_) / disparity_.rows;
  const auto depth_disparity = [&](double x, double y) {  // at map offsets from (cx, cy)
    return (abc(0) + abc(1) * x + abc(2) * y) * scale - view_.infinity_disparity_px;
  };
  // Full-resolution coordinates from the principal point of map column x, row y, and back.
  const auto X = [&](double x) {
    return (x + 0.5) * scale - 0.5 - (full_w_ - 1) / 2.0 + view_.centre_x_px;
  };
  const auto Y = [&](double y) {
    return (y + 0.5) * sy_scale - 0.5 - (full_h_ - 1) / 2.0 + view_.centre_y_px;
  };
  const double dl = depth_disparity(x_lo - cx, 0), dr = depth_disparity(x_hi - cx, 0);
  const double dt = depth_disparity(0, y_lo - cy), db = depth_disparity(0, y_hi - cy);
  if (!(std::min({dl, dr, dt, db}) >= kMinDepthDisparityPx)) return;
  const double x = (X(x_lo) / dl + X(x_hi) / dr) / (1 / dl + 1 / dr);
  const double y = (Y(y_lo) / dt + Y(y_hi) / db) / (1 / dt + 1 / db);
  if (!view_.verged) cx = (x - view_.centre_x_px + 0.5 + (full_w_ - 1) / 2.0) / scale - 0.5;
  cy = (y - view_.centre_y_px + 0.5 + (full_h_ - 1) / 2.0) / sy_scale - 0.5;
}

// Whether a region's box (map px) reaches within a map px of, or beyond, an edge of either eye's
// image and is narrower than min_edge_width_px across it. The rectified views hold the eyes'
// images turned: the box's sides are turned back into each eye (the right's shifted by the
// region's disparity `d16`, 1/16 map px) before they are compared with the image's edges.
bool Finder::cut_by_edge(int x_lo, int x_hi, int y_lo, int y_hi, int d16) const noexcept {
  const double min_side = config_.min_edge_width_px;
  if (!(min_side > 0)) return false;
  const int w = disparity_.cols, h = disparity_.rows;
  const double sx = static_cast<double>(full_w_) / w, sy = static_cast<double>(full_h_) / h;
  const bool narrow = (x_hi - x_lo + 1) * sx < min_side, low = (y_hi - y_lo + 1) * sy < min_side;
  if (!narrow && !low) return false;
  // The box's sides, full-resolution px from the image centre: map px x covers [x sx, (x+1) sx).
  const double left = x_lo * sx - 0.5 - (full_w_ - 1) / 2.0;
  const double right = (x_hi + 1) * sx - 0.5 - (full_w_ - 1) / 2.0;
  const double top = y_lo * sy - 0.5 - (full_h_ - 1) / 2.0;
  const double bottom = (y_hi + 1) * sy - 0.5 - (full_h_ - 1) / 2.0;
  const double mid_x = 0.5 * (left + right), mid_y = 0.5 * (top + bottom);
  const double half_w = full_w_ / 2.0 - sx, half_h = full_h_ / 2.0 - sy;
  const double shifts[2] = {0.0, d16 / 16.0 * sx};
  const double turns[2] = {-half_vergence_rad_, half_vergence_rad_};
  for (int eye = 0; eye < 2; ++eye) {
    const auto in_eye = [&](double x, double y) {
      return rectified_ ? turned(x - shifts[eye], y, turns[eye], focal_px_)
                        : cv::Point2d(x - shifts[eye], y);
    };
    if (narrow && (in_eye(left, mid_y).x <= -half_w || in_eye(right, mid_y).x >= half_w)) {
      return true;
    }
    if (low && (in_eye(mid_x, top).y <= -half_h || in_eye(mid_x, bottom).y >= half_h)) return true;
  }
  return false;
}

void Finder::segment(Result& result) noexcept {
  const int w = disparity_.cols, h = disparity_.rows;
  const int ds = config_.downscale;
  const double sx = static_cast<double>(full_w_) / w, sy = static_cast<double>(full_h_) / h;
  const int invalid_below = kInvalid + 1;
  const int tolerance16 =
      std::max(1, static_cast<int>(std::lround(config_.disparity_tolerance_px / ds * 16.0)));
  const double min_count = config_.min_area_px / (sx * sy);
  std::fill(label_.begin(), label_.end(), -1);
  std::int32_t next_label = 0;
  std::size_t tail = 0;
  for (int y0 = 0; y0 < h; ++y0) {
    const std::int16_t* row0 = disparity_.ptr<std::int16_t>(y0);
    for (int x0 = 0; x0 < w; ++x0) {
      const std::size_t i0 = static_cast<std::size_t>(y0) * w + x0;
      if (row0[x0] < invalid_below || label_[i0] >= 0) continue;
      // Flood fill: a region is every pixel reached through 4-neighbours whose disparities differ
      // by at most the tolerance, so a slanted surface (the verged eyes see a frontal plane with a
      // disparity that grows towards the image sides) stays one region while a depth edge splits.
      const std::int32_t id = next_label++;
      const std::size_t begin = tail;
      label_[i0] = id;
      queue_[tail++] = static_cast<std::int32_t>(i0);
      int x_lo = x0, x_hi = x0, y_lo = y0, y_hi = y0;
      for (std::size_t head = begin; head < tail; ++head) {
        const int i = queue_[head];
        const int x = i % w, y = i / w;
        const int d = disparity_.at<std::int16_t>(y, x);
        x_lo = std::min(x_lo, x);
        x_hi = std::max(x_hi, x);
        y_lo = std::min(y_lo, y);
        y_hi = std::max(y_hi, y);
        const int nx[4] = {x - 1, x + 1, x, x};
        const int ny[4] = {y, y, y - 1, y + 1};
        for (int k = 0; k < 4; ++k) {
          if (nx[k] < 0 || nx[k] >= w || ny[k] < 0 || ny[k] >= h) continue;
          const std::size_t j = static_cast<std::size_t>(ny[k]) * w + nx[k];
          const int dj = disparity_.at<std::int16_t>(ny[k], nx[k]);
          if (label_[j] >= 0 || dj < invalid_below || std::abs(dj - d) > tolerance16) continue;
          label_[j] = id;
          queue_[tail++] = static_cast<std::int32_t>(j);
        }
      }
      const std::size_t count = tail - begin;
      ++result.regions;
      if (static_cast<double>(count) < min_count) continue;
      const double box = (x_hi - x_lo + 1.0) * (y_hi - y_lo + 1.0);
      const bool view_sized = box >= config_.max_extent_fraction * w * h;
      // The median disparity: robust to the mismatches a region collects along its edges.
      for (std::size_t k = begin; k < tail; ++k) {
        values_[k - begin] = disparity_.at<std::int16_t>(queue_[k] / w, queue_[k] % w);
      }
      const auto mid = values_.begin() + static_cast<std::ptrdiff_t>(count / 2);
      std::nth_element(values_.begin(), mid, values_.begin() + static_cast<std::ptrdiff_t>(count));
      const int d_region = *mid;
      // Figure and ground: an object occludes what is around it, so its disparity exceeds that of
      // the matched pixels around it (within a block's width of its bounding box). Pieces of the
      // background, split by untextured gaps, are surrounded by more background and fail; so does
      // a far plane seen through a gap. Without any matched surround (a target before a blank
      // wall) the region stands on its own.
      const int m = config_.block_px;
      std::size_t around = 0;
      for (int y = std::max(y_lo - m, 0); y <= std::min(y_hi + m, h - 1); ++y) {
        const std::int16_t* row = disparity_.ptr<std::int16_t>(y);
        const std::int32_t* lab = label_.data() + static_cast<std::ptrdiff_t>(y) * w;
        for (int x = std::max(x_lo - m, 0); x <= std::min(x_hi + m, w - 1); ++x) {
          if (row[x] >= invalid_below && lab[x] != id) values_[around++] = row[x];
        }
      }
      // The relief is measured where the surround is a quarter of the region, or, for a region
      // as large as half the view, where it is as large as the smallest region (an object that
      // fills the view leaves little around it in view: 035's had 1983 px for 8208).
      double relief_px = 1e9;
      const bool surrounded =
          around >= count / 4 || (view_sized && static_cast<double>(around) >= min_count);
      if (surrounded) {
        const auto at = values_.begin() + static_cast<std::ptrdiff_t>(around / 2);
        std::nth_element(values_.begin(), at,
                         values_.begin() + static_cast<std::ptrdiff_t>(around));
        relief_px = (d_region - *at) / 16.0 * sx;
      }
      // A region as large as half the view is the background, unless what is matched around it
      // lies farther: an object so near that it fills the view (seed 20's 035, a 0.39 m card at
      // 0.6 m, 445 x 436 px, cut by the image's top) stands out from the wall behind it. The
      // background's surround is what lies before it, or its own pieces, and never farther.
      if (view_sized && !surrounded) continue;
      if (relief_px < config_.min_relief_px) continue;
      // Smaller across than min_size_m in space (rectified, the baseline known): at disparity d the
      // distance is f B / d, so a side of s px is s B / d m. Beyond infinity (noise) it is kept.
      if (rectified_ && baseline_m_ > 0 && config_.min_size_m > 0) {
        const double d_px = d_region / 16.0 * sx;
        const double side_px = std::sqrt(static_cast<double>(count) * sx * sy);
        if (d_px > 0.5 && side_px * baseline_m_ / d_px < config_.min_size_m) continue;
      }
      if (cut_by_edge(x_lo, x_hi, y_lo, y_hi, d_region)) continue;
      Candidate c;
      // Low-resolution pixel x covers full-resolution [x sx, (x + 1) sx): its centre is
      // (x + 0.5) sx - 0.5, and the image centre is (W - 1) / 2.
      // The centre of the bounding box: block matching widens a region by about half a block on
      // every side alike, which shifts the centroid of an uneven shape but not the box's centre.
      // Where that centre is off the region (a ring, a bent branch) the region's pixel nearest
      // to it is taken instead, so that a saccade there lands on the object.
      double cx = 0.5 * (x_lo + x_hi), cy = 0.5 * (y_lo + y_hi);
      if (depth_known_) centre_in_space(begin, tail, x_lo, x_hi, y_lo, y_hi, cx, cy);
      const int ix = static_cast<int>(std::lround(cx)), iy = static_cast<int>(std::lround(cy));
      if (label_[static_cast<std::size_t>(iy) * w + ix] != id) {
        double nearest = 1e18;
        int ix_on = ix, iy_on = iy;
        for (std::size_t k = begin; k < tail; ++k) {
          const int px = queue_[k] % w, py = queue_[k] / w;
          const double e = (px - cx) * (px - cx) + (py - cy) * (py - cy);
          if (e < nearest) {
            nearest = e;
            ix_on = px;
            iy_on = py;
          }
        }
        cx = ix_on;
        cy = iy_on;
      }
      c.x_px = (cx + 0.5) * sx - 0.5 - (full_w_ - 1) / 2.0;
      c.y_px = (cy + 0.5) * sy - 0.5 - (full_h_ - 1) / 2.0;
      c.disparity_px = d_region / 16.0 * sx;
      c.area_px = count * sx * sy;
      c.width_px = (x_hi - x_lo + 1) * sx;
      c.height_px = (y_hi - y_lo + 1) * sy;
      c.confidence = static_cast<double>(count) / box;
      // Insert in policy order into the fixed-capacity list; past capacity the worst is dropped.
      auto& list = result.candidates;
      std::size_t at = 0;
      while (at < result.count && !ranks_before(c, list[at], config_.tie_disparity_px)) ++at;
      if (at >= Result::kCapacity) continue;
      const std::size_t last = std::min(result.count, Result::kCapacity - 1);
      for (std::size_t k = last; k > at; --k) list[k] = list[k - 1];
      list[at] = c;
      result.count = std::min(result.count + 1, Result::kCapacity);
    }
  }
}

}  // namespace fovea::finder
