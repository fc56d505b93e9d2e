#include "disparity/disparity.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace fovea::disparity {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// BT.601 luma, as cv::cvtColor(BGR2GRAY); the mean is linear, so grey of a cell mean is the mean
// of the grey pixels.
constexpr float kLumaB = 0.114f;
constexpr float kLumaG = 0.587f;
constexpr float kLumaR = 0.299f;
// Cells lighter than this weight do not take part (exp(-rho^2 / 2 sigma^2) < 1e-3: rho > 3.7
// sigma).
constexpr double kMinWeight = 1e-3;

template <typename T>
std::string range_error(const char* name, T value, const char* range) {
  std::ostringstream s;
  s << "disparity::Estimator: parameter '" << name << "' = " << value << " is out of range "
    << range;
  return s.str();
}

// Weight of a left cell in matching, 0 if it does not take part: cells without pixels carry no
// measurement of their own, the open ring is not a receptive field of bounded size.
double left_weight(const logpolar::Retina& retina, int cell, double window_px, double sigma_px) {
  if (retina.pixel_count(cell) == 0 || retina.is_open(cell)) return 0.0;
  const cv::Point2d c = retina.cell_centre_px(cell);
  const double rho = std::hypot(c.x - retina.centre_x_px(), c.y - retina.centre_y_px());
  if (window_px > 0.0 && rho >= window_px) return 0.0;
  if (sigma_px <= 0.0) return 1.0;
  const double w = std::exp(-rho * rho / (2.0 * sigma_px * sigma_px));
  return w < kMinWeight ? 0.0 : w;
}

// Right cell met by a left cell at disparity d (x_right = x_left - d), -1 if none.
int right_cell(const logpolar::Retina& retina, int left_cell, double disparity_px) {
  const cv::Point2d c = retina.cell_centre_px(left_cell);
  const double x = c.x - disparity_px;
  if (x < -0.5 || x >= retina.width_px() - 0.5) return -1;
  const int cell = retina.cell_at(x, c.y);
  return retina.is_open(cell) ? -1 : cell;
}

// Running sums of eq. 3.4 over one table: sum w r, sum w r^2, sum (w l) r, where r is the right
// value the table gathers. Portable scalar version; four accumulators break the add chains.
template <bool kWeighted>
void gather_sums_scalar(const std::uint16_t* index, const float* lv, const float* rv,
                        const float* w, std::size_t m, double out[3]) noexcept {
  float sr[4] = {0, 0, 0, 0};
  float srr[4] = {0, 0, 0, 0};
  float slr[4] = {0, 0, 0, 0};
  std::size_t i = 0;
  for (; i + 4 <= m; i += 4) {
    for (int k = 0; k < 4; ++k) {
      const float r = rv[index[i + k]];
      const float wr = kWeighted ? w[i + k] * r : r;
      sr[k] += wr;
      srr[k] += wr * r;
      slr[k] += lv[i + k] * r;
    }
  }
  for (; i < m; ++i) {
    const float r = rv[index[i]];
    const float wr = kWeighted ? w[i] * r : r;
    sr[0] += wr;
    srr[0] += wr * r;
    slr[0] += lv[i] * r;
  }
  out[0] = double(sr[0]) + sr[1] + sr[2] + sr[3];
  out[1] = double(srr[0]) + srr[1] + srr[2] + srr[3];
  out[2] = double(slr[0]) + slr[1] + slr[2] + slr[3];
}

// sum v and sum v^2, or sum v^2 / w when weights are given (v = w l -> sum w l^2). Portable
// version with independent partial sums so the additions do not form one latency chain.
void plane_sums_scalar(const float* v, const float* w, std::size_t n, double& sum,
                       double& sum_sq) noexcept {
  double s[4] = {0, 0, 0, 0};
  double q[4] = {0, 0, 0, 0};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    for (int k = 0; k < 4; ++k) {
      s[k] += v[i + k];
      q[k] += w == nullptr ? double(v[i + k]) * v[i + k] : double(v[i + k]) * v[i + k] / w[i + k];
    }
  }
  for (; i < n; ++i) {
    s[0] += v[i];
    q[0] += w == nullptr ? double(v[i]) * v[i] : double(v[i]) * v[i] / w[i];
  }
  sum = s[0] + s[1] + s[2] + s[3];
  sum_sq = q[0] + q[1] + q[2] + q[3];
}

#if defined(__x86_64__)
__attribute__((target("avx2,fma"))) double horizontal_sum(__m256 v) noexcept {
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, v);
  double s = 0.0;
  for (float x : lanes) s += x;
  return s;
}

template <bool kWeighted>
__attribute__((target("avx2,fma"))) inline void gather_step_avx2(const std::uint16_t* index,
                                                                 const float* lv, const float* rv,
                                                                 const float* w, __m256& sr,
                                                                 __m256& srr,
                                                                 __m256& slr) noexcept {
  // Eight scalar loads into one register (vmovss + vinsertps) rather than vgatherdps, the
  // indices taken four at a time from one 64-bit load: 0.18 ns per cell against 0.35 for the
  // AVX-512 gather on the Zen 4 we measured on, whose gathers are slower than scalar loads.
  std::uint64_t lo;
  std::uint64_t hi;
  std::memcpy(&lo, index, sizeof lo);
  std::memcpy(&hi, index + 4, sizeof hi);
  const __m256 r = _mm256_set_ps(rv[hi >> 48], rv[(hi >> 32) & 0xFFFF], rv[(hi >> 16) & 0xFFFF],
                                 rv[hi & 0xFFFF], rv[lo >> 48], rv[(lo >> 32) & 0xFFFF],
                                 rv[(lo >> 16) & 0xFFFF], rv[lo & 0xFFFF]);
  const __m256 wr = kWeighted ? _mm256_mul_ps(_mm256_loadu_ps(w), r) : r;
  sr = _mm256_add_ps(sr, wr);
  srr = _mm256_fmadd_ps(wr, r, srr);
  slr = _mm256_fmadd_ps(_mm256_loadu_ps(lv), r, slr);
}

__attribute__((target("avx2,fma"))) void plane_sums_avx2(const float* v, const float* w,
                                                         std::size_t n, double& sum,
                                                         double& sum_sq) noexcept {
  __m256 s = _mm256_setzero_ps();
  __m256 q = _mm256_setzero_ps();
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 x = _mm256_loadu_ps(v + i);
    s = _mm256_add_ps(s, x);
    const __m256 xx = _mm256_mul_ps(x, x);
    q = _mm256_add_ps(q, w == nullptr ? xx : _mm256_div_ps(xx, _mm256_loadu_ps(w + i)));
  }
  double tail_sum = 0.0;
  double tail_sq = 0.0;
  plane_sums_scalar(v + i, w == nullptr ? nullptr : w + i, n - i, tail_sum, tail_sq);
  sum = horizontal_sum(s) + tail_sum;
  sum_sq = horizontal_sum(q) + tail_sq;
}

// Same sums with AVX2 + FMA, 8 cells per step (gathered by scalar loads, gather_step_avx2) and two
// accumulator sets so the loads, not the FMA latency, bound the loop. Chosen at run time
// (Estimator constructor) where the CPU has it.
template <bool kWeighted>
__attribute__((target("avx2,fma"))) void gather_sums_avx2(const std::uint16_t* index,
                                                          const float* lv, const float* rv,
                                                          const float* w, std::size_t m,
                                                          double out[3]) noexcept {
  __m256 sr0 = _mm256_setzero_ps(), srr0 = _mm256_setzero_ps(), slr0 = _mm256_setzero_ps();
  __m256 sr1 = _mm256_setzero_ps(), srr1 = _mm256_setzero_ps(), slr1 = _mm256_setzero_ps();
  std::size_t i = 0;
  for (; i + 16 <= m; i += 16) {
    gather_step_avx2<kWeighted>(index + i, lv + i, rv, w + i, sr0, srr0, slr0);
    gather_step_avx2<kWeighted>(index + i + 8, lv + i + 8, rv, w + i + 8, sr1, srr1, slr1);
  }
  for (; i + 8 <= m; i += 8)
    gather_step_avx2<kWeighted>(index + i, lv + i, rv, w + i, sr0, srr0, slr0);
  double tail[3] = {0.0, 0.0, 0.0};
  gather_sums_scalar<kWeighted>(index + i, lv + i, rv, w + i, m - i, tail);
  out[0] = horizontal_sum(_mm256_add_ps(sr0, sr1)) + tail[0];
  out[1] = horizontal_sum(_mm256_add_ps(srr0, srr1)) + tail[1];
  out[2] = horizontal_sum(_mm256_add_ps(slr0, slr1)) + tail[2];
}

bool cpu_has_avx2() noexcept {
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
#else
bool cpu_has_avx2() noexcept { return false; }
#endif

// v[k] -= offset, and lv[i] = w[i] (grey[ids[i]] - offset) (w null: 1): the per-frame centring
// of both maps. GCC 12 at -O2 leaves such loops scalar; at VGA they were 13 % of a frame.
void centre_scalar(float* v, std::size_t n, float offset) noexcept {
  for (std::size_t k = 0; k < n; ++k) v[k] -= offset;
}
void left_values_scalar(const float* grey, const std::int32_t* ids, const float* w, std::size_t m,
                        float offset, float* lv) noexcept {
  if (w == nullptr) {
    for (std::size_t i = 0; i < m; ++i) lv[i] = grey[ids[i]] - offset;
  } else {
    for (std::size_t i = 0; i < m; ++i) lv[i] = w[i] * (grey[ids[i]] - offset);
  }
}
#if defined(__x86_64__)
__attribute__((target("avx2,fma"))) void centre_avx2(float* v, std::size_t n,
                                                     float offset) noexcept {
  const __m256 o = _mm256_set1_ps(offset);
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8) _mm256_storeu_ps(v + k, _mm256_sub_ps(_mm256_loadu_ps(v + k), o));
  centre_scalar(v + k, n - k, offset);
}
__attribute__((target("avx2,fma"))) void left_values_avx2(const float* grey,
                                                          const std::int32_t* ids, const float* w,
                                                          std::size_t m, float offset,
                                                          float* lv) noexcept {
  const __m256 o = _mm256_set1_ps(offset);
  std::size_t i = 0;
  for (; i + 8 <= m; i += 8) {
    const std::int32_t* d = ids + i;
    // ids increase: 8 of them 7 apart are consecutive cells, one load (the fine set's are, but
    // for the few empty and open-ring cells it skips).
    const __m256 g = d[7] - d[0] == 7
                         ? _mm256_loadu_ps(grey + d[0])
                         : _mm256_set_ps(grey[d[7]], grey[d[6]], grey[d[5]], grey[d[4]], grey[d[3]],
                                         grey[d[2]], grey[d[1]], grey[d[0]]);
    __m256 v = _mm256_sub_ps(g, o);
    if (w != nullptr) v = _mm256_mul_ps(_mm256_loadu_ps(w + i), v);
    _mm256_storeu_ps(lv + i, v);
  }
  left_values_scalar(grey, ids + i, w == nullptr ? nullptr : w + i, m - i, offset, lv + i);
}
#endif
void centre(bool avx2, float* v, std::size_t n, float offset) noexcept {
#if defined(__x86_64__)
  if (avx2) return centre_avx2(v, n, offset);
#endif
  (void)avx2;
  centre_scalar(v, n, offset);
}
void left_values(bool avx2, const float* grey, const std::int32_t* ids, const float* w,
                 std::size_t m, float offset, float* lv) noexcept {
#if defined(__x86_64__)
  if (avx2) return left_values_avx2(grey, ids, w, m, offset, lv);
#endif
  (void)avx2;
  left_values_scalar(grey, ids, w, m, offset, lv);
}

void plane_sums(bool avx2, const float* v, const float* w, std::size_t n, double& sum,
                double& sum_sq) noexcept {
#if defined(__x86_64__)
  if (avx2) return plane_sums_avx2(v, w, n, sum, sum_sq);
#endif
  (void)avx2;
  plane_sums_scalar(v, w, n, sum, sum_sq);
}

float grey_of(const float* bgr) { return kLumaB * bgr[0] + kLumaG * bgr[1] + kLumaR * bgr[2]; }

}  // namespace

std::string_view to_string(Method method) noexcept {
  switch (method) {
    case Method::kNcc:
      return "ncc";
    case Method::kSsd1:
      return "ssd1";
    case Method::kSsd3:
      return "ssd3";
  }
  return "unknown";
}

Estimator::Estimator(int width_px, int height_px, const Config& config, double centre_x_px,
                     double centre_y_px)
    : config_(config), retina_(width_px, height_px, config.geometry, centre_x_px, centre_y_px) {
  if (config_.channels < 2 || config_.channels > 1024) {
    throw std::invalid_argument(range_error("channels", config_.channels, "[2, 1024]"));
  }
  if (!(std::abs(config_.min_disparity_px) <= 4096.0)) {
    throw std::invalid_argument(
        range_error("min_disparity_px", config_.min_disparity_px, "[-4096, 4096]"));
  }
  if (!(config_.max_disparity_px > config_.min_disparity_px &&
        config_.max_disparity_px <= 4096.0)) {
    throw std::invalid_argument(
        range_error("max_disparity_px", config_.max_disparity_px, "(min_disparity_px, 4096]"));
  }
  if (config_.refine_radius_px < 0 || config_.refine_radius_px > 64) {
    throw std::invalid_argument(
        range_error("refine_radius_px", config_.refine_radius_px, "[0, 64]"));
  }
  if (!(config_.min_match_fraction >= 0.0 && config_.min_match_fraction <= 1.0)) {
    throw std::invalid_argument(
        range_error("min_match_fraction", config_.min_match_fraction, "[0, 1]"));
  }
  if (!(config_.fovea_window_px >= 0.0)) {
    throw std::invalid_argument(
        range_error("fovea_window_px", config_.fovea_window_px, "[0, inf) (0 = whole retina)"));
  }
  if (!(config_.eccentricity_sigma_px >= 0.0)) {
    throw std::invalid_argument(
        range_error("eccentricity_sigma_px", config_.eccentricity_sigma_px, "[0, inf) (0 = off)"));
  }
  if (config_.coarse_cell_stride < 1 || config_.coarse_cell_stride > 64) {
    throw std::invalid_argument(
        range_error("coarse_cell_stride", config_.coarse_cell_stride, "[1, 64]"));
  }
  // Right indices are 16-bit to halve the tables' memory traffic; one slot is the dummy.
  if (retina_.cells() >= 65535) {
    throw std::invalid_argument(
        range_error("geometry sectors x rings (cells)", retina_.cells(), "[1, 65534]"));
  }

  for (int cell = 0; cell < retina_.cells(); ++cell) {
    const double w =
        left_weight(retina_, cell, config_.fovea_window_px, config_.eccentricity_sigma_px);
    if (w <= 0.0) continue;
    if (fine_.cells.size() % config_.coarse_cell_stride == 0) {
      coarse_.cells.push_back(cell);
      coarse_.weight.push_back(static_cast<float>(w));
    }
    fine_.cells.push_back(cell);
    fine_.weight.push_back(static_cast<float>(w));
  }
  if (coarse_.cells.size() < 16) {
    throw std::invalid_argument(range_error("fovea_window_px", config_.fovea_window_px,
                                            "large enough for 16 x coarse_cell_stride cells"));
  }
  weighted_ = config_.eccentricity_sigma_px > 0.0;
  // Gathering the right values bounds the running sums. On the Zen 4 we measured on, eight
  // scalar loads per register beat the hardware gathers (AVX2 0.44, AVX-512 0.35, this 0.18 ns
  // per cell), so there is one SIMD kernel, AVX2 + FMA; the scalar one is the portable fallback.
  if (config_.use_simd && cpu_has_avx2()) kernel_ = Kernel::kAvx2;
  use_avx2_ = config_.use_simd && cpu_has_avx2();

  const int radius = config_.refine_radius_px;
  if (radius > 0) {
    // One table per integer disparity the refinement can visit, plus one either side so the
    // parabola always has both neighbours.
    fine_first_px_ = static_cast<int>(std::floor(config_.min_disparity_px)) - radius - 1;
    const int last = static_cast<int>(std::ceil(config_.max_disparity_px)) + radius + 1;
    fine_tables_ = last - fine_first_px_ + 1;
  }
  const auto dummy = static_cast<std::uint16_t>(retina_.cells());
  const auto allocate = [dummy](TableSet& set, int tables) {
    // Rows padded to 16 cells with dummy entries (right value 0, left value 0, weight 0) so the
    // SIMD kernels need no scalar tail.
    set.padded = (set.cells.size() + 15) / 16 * 16;
    set.weight.resize(set.padded, 0.0f);
    set.right_index.assign(static_cast<std::size_t>(tables) * set.padded, dummy);
    set.invalid_offset.assign(tables + 1, 0);
    set.table_weight.assign(tables, 0.0);
    set.table_matches.assign(tables, 0);
    set.left_value.assign(3 * set.padded, 0.0f);
  };
  allocate(coarse_, config_.channels);
  allocate(fine_, fine_tables_);
  channel_disparity_px_.resize(config_.channels);
  const double step =
      (config_.max_disparity_px - config_.min_disparity_px) / (config_.channels - 1);
  for (int c = 0; c < config_.channels; ++c) {
    channel_disparity_px_[c] = static_cast<float>(config_.min_disparity_px + c * step);
    build_table(coarse_, c, config_.min_disparity_px + c * step);
  }
  for (int f = 0; f < fine_tables_; ++f) build_table(fine_, f, fine_first_px_ + f);

  // Per-frame buffers: mapping into them and every vector below keeps its size from now on.
  left_map_grey_.create(retina_.map_size(), CV_32FC1);
  right_map_grey_.create(retina_.map_size(), CV_32FC1);
  left_map_bgr_.create(retina_.map_size(), CV_32FC3);
  right_map_bgr_.create(retina_.map_size(), CV_32FC3);
  right_value_.assign(3 * (static_cast<std::size_t>(retina_.cells()) + 1), 0.0f);
  left_plane_.assign(static_cast<std::size_t>(retina_.cells()), 0.0f);
  scores_.assign(config_.channels, kNaN);
  similarity_.assign(config_.channels, kNaN);
  fine_scores_.assign(std::max(fine_tables_, 1), kNaN);
  fine_similarity_.assign(std::max(fine_tables_, 1), kNaN);
  result_.scores = scores_;
  result_.similarity = similarity_;
  result_.channel_disparity_px = channel_disparity_px_;
}

void Estimator::build_table(TableSet& set, int table, double disparity_px) {
  const std::size_t m = set.cells.size();
  const auto dummy = static_cast<std::uint16_t>(retina_.cells());
  std::uint16_t* index = set.right_index.data() + static_cast<std::size_t>(table) * set.padded;
  double weight = 0.0;
  int matches = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const int cell = right_cell(retina_, set.cells[i], disparity_px);
    if (cell < 0) {
      index[i] = dummy;
      set.invalid.push_back(static_cast<std::int32_t>(i));
      continue;
    }
    index[i] = static_cast<std::uint16_t>(cell);
    weight += set.weight[i];
    ++matches;
  }
  set.invalid_offset[table + 1] = static_cast<std::int32_t>(set.invalid.size());
  set.table_weight[table] = weight;
  set.table_matches[table] = matches;
  set.max_weight = std::max(set.max_weight, weight);
}

const Result& Estimator::estimate(const cv::Mat& left, const cv::Mat& right) noexcept {
  const bool colour = left.channels() == 3;
  cv::Mat& lm = colour ? left_map_bgr_ : left_map_grey_;
  cv::Mat& rm = colour ? right_map_bgr_ : right_map_grey_;
  if (left.channels() != right.channels() || !retina_.map(left, lm) || !retina_.map(right, rm)) {
    result_.valid = false;
    return result_;
  }
  return estimate_maps(lm, rm);
}

void Estimator::load_maps(const cv::Mat& left_map, const cv::Mat& right_map) noexcept {
  const bool colour = left_map.channels() == 3;
  planes_ = (colour && config_.method == Method::kSsd3) ? 3 : 1;
  const std::size_t cells = static_cast<std::size_t>(retina_.cells());
  const cv::Size size = retina_.map_size();
  // One plane of every cell of a map: grey (cvtColor's BT.601, SIMD) or one colour plane.
  const auto plane_of = [&](const cv::Mat& map, int p, float* out) {
    cv::Mat dst(size, CV_32FC1, out);  // a header over preallocated memory: no allocation
    if (planes_ == 3) {
      const float* m = map.ptr<float>();
      for (std::size_t c = 0; c < cells; ++c) out[c] = m[3 * c + p];
    } else if (colour) {
      cv::cvtColor(map, dst, cv::COLOR_BGR2GRAY);
    } else {
      map.copyTo(dst);
    }
  };
  float* const lgrey = left_plane_.data();
  for (int p = 0; p < planes_; ++p) {
    float* rv = right_value_.data() + p * (cells + 1);
    plane_of(right_map, p, rv);
    plane_of(left_map, p, lgrey);
    double sum = 0.0;
    double sum_sq = 0.0;
    plane_sums(use_avx2_, rv, nullptr, cells, sum, sum_sq);
    // Both maps are centred on the right map's mean: NCC and the mean-subtracted SSDs do not
    // change with a common offset, and the float running sums of eq. 3.4 then lose no precision
    // to it.
    const auto offset = static_cast<float>(sum / static_cast<double>(cells));
    centre(use_avx2_, rv, cells, offset);
    rv[cells] = 0.0f;  // the dummy slot unmatched cells point at
    for (TableSet* set : {&coarse_, &fine_}) {
      const std::size_t m = set->cells.size();
      float* lv = set->left_value.data() + p * set->padded;
      const float* w = set->weight.data();
      left_values(use_avx2_, lgrey, set->cells.data(), weighted_ ? w : nullptr, m, offset, lv);
      // Totals sum w l and sum w l^2 = sum (w l)^2 / w.
      plane_sums(use_avx2_, lv, weighted_ ? w : nullptr, m, set->left_total[2 * p],
                 set->left_total[2 * p + 1]);
    }
  }
}

template <bool kWeighted>
Estimator::Sums Estimator::sums(const TableSet& set, int table, int plane) const noexcept {
  const std::size_t m = set.padded;
  const std::uint16_t* index = set.right_index.data() + static_cast<std::size_t>(table) * m;
  const float* lv = set.left_value.data() + plane * m;
  const float* rv = right_value_.data() + plane * (static_cast<std::size_t>(retina_.cells()) + 1);
  const float* w = set.weight.data();
  // eq. 3.4: only products of raw values inside the loop, the means enter afterwards. Unmatched
  // cells read the dummy 0 and add nothing to the right sums.
  double g[3];
#if defined(__x86_64__)
  if (kernel_ == Kernel::kAvx2) {
    gather_sums_avx2<kWeighted>(index, lv, rv, w, m, g);
  } else {
    gather_sums_scalar<kWeighted>(index, lv, rv, w, m, g);
  }
#else
  gather_sums_scalar<kWeighted>(index, lv, rv, w, m, g);
#endif
  // Left sums over matched cells only: the whole-set totals minus the few unmatched cells, in
  // four independent partial sums (one chain of double subtractions was latency-bound).
  double sl[4] = {set.left_total[2 * plane], 0.0, 0.0, 0.0};
  double sll[4] = {set.left_total[2 * plane + 1], 0.0, 0.0, 0.0};
  const int begin = set.invalid_offset[table];
  const int end = set.invalid_offset[table + 1];
  const auto unmatch = [&](int k, int a) {
    const int j = set.invalid[k];
    const double wl = lv[j];  // w l
    sl[a] -= wl;
    sll[a] -= kWeighted ? wl * wl / w[j] : wl * wl;
  };
  int k = begin;
  for (; k + 4 <= end; k += 4) {
    for (int a = 0; a < 4; ++a) unmatch(k + a, a);
  }
  for (; k < end; ++k) unmatch(k, 0);
  return {set.table_weight[table],
          (sl[0] + sl[1]) + (sl[2] + sl[3]),
          g[0],
          (sll[0] + sll[1]) + (sll[2] + sll[3]),
          g[1],
          g[2]};
}

bool Estimator::score_table(const TableSet& set, int table, float& score,
                            float& similarity) const noexcept {
  double cov = 0.0;
  double var_l = 0.0;
  double var_r = 0.0;
  double n = 0.0;
  for (int p = 0; p < planes_; ++p) {
    const Sums s = weighted_ ? sums<true>(set, table, p) : sums<false>(set, table, p);
    n = s.n;
    // eq. 3.4: sum (L - mL)(R - mR) = sum LR - sum L sum R / n, likewise for the squares.
    cov += s.slr - s.sl * s.sr / s.n;
    var_l += s.sll - s.sl * s.sl / s.n;
    var_r += s.srr - s.sr * s.sr / s.n;
  }
  const double tiny = 1e-9 * n;
  if (!(n > 0.0) || var_l <= tiny || var_r <= tiny) return false;
  if (config_.method == Method::kNcc) {
    score = static_cast<float>(cov / std::sqrt(var_l * var_r));
    similarity = score;
  } else {
    // eq. 3.1 / 3.2: (1/N) sum ||(L - mL) - (R - mR)||^2 = (var_L + var_R - 2 cov) / N.
    score = static_cast<float>(std::max(0.0, var_l + var_r - 2.0 * cov) / n);
    similarity = static_cast<float>(2.0 * cov / (var_l + var_r));
  }
  return true;
}

const Result& Estimator::estimate_maps(const cv::Mat& left_map, const cv::Mat& right_map) noexcept {
  Result& r = result_;
  r.valid = false;
  r.best_channel = -1;
  r.confidence = 0.0f;
  r.matches = 0;
  const cv::Size size = retina_.map_size();
  if (left_map.size() != size || right_map.size() != size || left_map.type() != right_map.type() ||
      (left_map.type() != CV_32FC1 && left_map.type() != CV_32FC3) || !left_map.isContinuous() ||
      !right_map.isContinuous()) {
    return r;
  }
  load_maps(left_map, right_map);

  // Coarse pass over the channels; channels with too few matches are left out. The report picks
  // the highest NCC and the lowest SSD.
  const float sign = config_.method == Method::kNcc ? 1.0f : -1.0f;
  const double coarse_min_weight = config_.min_match_fraction * coarse_.max_weight;
  int best = -1;
  for (int c = 0; c < config_.channels; ++c) {
    scores_[c] = kNaN;
    similarity_[c] = kNaN;
    if (coarse_.table_weight[c] < coarse_min_weight) continue;
    if (!score_table(coarse_, c, scores_[c], similarity_[c])) continue;
    if (best < 0 || sign * scores_[c] > sign * scores_[best]) best = c;
  }
  if (best < 0) return r;
  // Uniqueness against the best other local peak at least 3 channels away.
  float second = -std::numeric_limits<float>::infinity();
  for (int c = 0; c < config_.channels; ++c) {
    if (std::abs(c - best) < 3 || std::isnan(similarity_[c])) continue;
    const float left = c > 0 ? similarity_[c - 1] : kNaN;
    const float right = c + 1 < config_.channels ? similarity_[c + 1] : kNaN;
    if (!(left > similarity_[c]) && !(right > similarity_[c])) {
      second = std::max(second, similarity_[c]);
    }
  }

  double disparity = channel_disparity_px_[best];
  float best_similarity = similarity_[best];
  int matches = coarse_.table_matches[best];
  // Parabola vertex offset through (-1, a), (0, b), (1, c) of the score, in [-0.5, 0.5]; the
  // same formula serves a maximum (NCC) and a minimum (SSD).
  const auto vertex = [](double a, double b, double c) {
    const double denom = a - 2.0 * b + c;
    if (!(std::abs(denom) > 1e-12)) return 0.0;
    return std::clamp(0.5 * (a - c) / denom, -0.5, 0.5);
  };
  if (fine_tables_ > 0) {
    // Coarse-to-fine (anchors.md): every integer disparity within refine_radius_px of the coarse
    // peak on all cells; if the best lies on the window's edge the window walks uphill until the
    // score turns, so a coarse peak one channel off is still caught. Then a parabola through the
    // best and its neighbours. Scores are cached per table: nothing is scored twice.
    const double fine_min_weight = config_.min_match_fraction * fine_.max_weight;
    std::fill(fine_scores_.begin(), fine_scores_.end(), kNaN);
    std::fill(fine_similarity_.begin(), fine_similarity_.end(), kNaN);
    const auto fine_score = [&](int f) {
      if (f < 0 || f >= fine_tables_) return false;
      if (std::isnan(fine_scores_[f])) {
        if (fine_.table_weight[f] < fine_min_weight ||
            !score_table(fine_, f, fine_scores_[f], fine_similarity_[f])) {
          fine_scores_[f] = kNaN;
          return false;
        }
      }
      return true;
    };
    const auto better = [&](int f, int than) {
      return than < 0 || sign * fine_scores_[f] > sign * fine_scores_[than];
    };
    const int centre = static_cast<int>(std::lround(disparity)) - fine_first_px_;
    const int radius = config_.refine_radius_px;
    int lo = std::max(0, centre - radius);
    int hi = std::min(fine_tables_ - 1, centre + radius);
    int best_f = -1;
    for (int f = lo; f <= hi; ++f) {
      if (fine_score(f) && better(f, best_f)) best_f = f;
    }
    while (best_f >= 0 && best_f == hi && fine_score(hi + 1) && better(hi + 1, best_f)) {
      best_f = ++hi;
    }
    while (best_f >= 0 && best_f == lo && fine_score(lo - 1) && better(lo - 1, best_f)) {
      best_f = --lo;
    }
    if (best_f >= 0) {
      disparity = fine_first_px_ + best_f;
      best_similarity = fine_similarity_[best_f];
      matches = fine_.table_matches[best_f];
      if (fine_score(best_f - 1) && fine_score(best_f + 1)) {
        disparity +=
            vertex(fine_scores_[best_f - 1], fine_scores_[best_f], fine_scores_[best_f + 1]);
      }
    }
  } else if (best > 0 && best + 1 < config_.channels && !std::isnan(scores_[best - 1]) &&
             !std::isnan(scores_[best + 1])) {
    const double step = channel_disparity_px_[1] - channel_disparity_px_[0];
    disparity += step * vertex(scores_[best - 1], scores_[best], scores_[best + 1]);
  }

  // Uniqueness compares the coarse peak with the best other coarse peak, both on the same
  // channel sampling: full once the other peak is kConfidenceMargin lower (twice the 0.05 margin
  // by which iCub's vergence lets another peak win), 0 if it is as high.
  constexpr float kConfidenceMargin = 0.1f;
  const float s_best = std::clamp(best_similarity, 0.0f, 1.0f);
  const float uniqueness = std::clamp((similarity_[best] - second) / kConfidenceMargin, 0.0f, 1.0f);
  r.valid = true;
  r.best_channel = best;
  r.disparity_px = static_cast<float>(disparity);
  r.disparity_norm = static_cast<float>(disparity / retina_.width_px());
  r.confidence = s_best * uniqueness;
  r.matches = matches;
  return r;
}

double reference_score(const logpolar::Retina& retina, const cv::Mat& left_map,
                       const cv::Mat& right_map, double disparity_px, Method method,
                       double fovea_window_px, double eccentricity_sigma_px, int cell_stride,
                       int* matches) {
  CV_Assert(cell_stride >= 1);
  CV_Assert(left_map.size() == retina.map_size() && right_map.size() == retina.map_size());
  CV_Assert(left_map.type() == right_map.type());
  CV_Assert(left_map.type() == CV_32FC1 || left_map.type() == CV_32FC3);
  const int cn = left_map.channels();
  const int planes = (cn == 3 && method == Method::kSsd3) ? 3 : 1;
  const auto value = [&](const cv::Mat& map, int cell, int p) -> double {
    const float* v = map.ptr<float>() + static_cast<std::size_t>(cell) * cn;
    if (planes == 3) return v[p];
    return cn == 3 ? grey_of(v) : v[0];
  };
  struct Pair {
    int left, right;
    double w;
  };
  std::vector<Pair> pairs;
  int matchable = 0;
  for (int cell = 0; cell < retina.cells(); ++cell) {
    const double w = left_weight(retina, cell, fovea_window_px, eccentricity_sigma_px);
    if (w <= 0.0) continue;
    if (matchable++ % cell_stride != 0) continue;
    const int rc = right_cell(retina, cell, disparity_px);
    if (rc >= 0) pairs.push_back({cell, rc, w});
  }
  if (matches) *matches = static_cast<int>(pairs.size());
  if (pairs.empty()) return std::numeric_limits<double>::quiet_NaN();
  double n = 0.0;
  for (const Pair& q : pairs) n += q.w;
  double cov = 0.0, var_l = 0.0, var_r = 0.0, ssd = 0.0;
  for (int p = 0; p < planes; ++p) {
    // Two passes: means of the matching cells, then eq. 3.1-3.3 literally.
    double mean_l = 0.0, mean_r = 0.0;
    for (const Pair& q : pairs) {
      mean_l += q.w * value(left_map, q.left, p);
      mean_r += q.w * value(right_map, q.right, p);
    }
    mean_l /= n;
    mean_r /= n;
    for (const Pair& q : pairs) {
      const double l = value(left_map, q.left, p) - mean_l;
      const double r = value(right_map, q.right, p) - mean_r;
      cov += q.w * l * r;
      var_l += q.w * l * l;
      var_r += q.w * r * r;
      ssd += q.w * (l - r) * (l - r);
    }
  }
  if (method == Method::kNcc) return cov / std::sqrt(var_l * var_r);
  return ssd / n;
}

}  // namespace fovea::disparity
