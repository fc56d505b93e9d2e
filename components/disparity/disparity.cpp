#include "disparity/disparity.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace fovea::disparity {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// BT.601 luma, as cv::cvtColor(BGR2GRAY); the mean is linear, so grey of a cell mean is the mean
// of the grey pixels.
constexpr float kLumaB = 0.114f;
constexpr float kLumaG = 0.587f;
constexpr float kLumaR = 0.299f;
// Cells lighter than this weight do not take part (exp(-rho^2 / 2 sigma^2) < 1e-3: rho > 3.7 sigma).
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
    : config_(config),
      retina_(width_px, height_px, config.geometry, centre_x_px, centre_y_px) {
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
    throw std::invalid_argument(range_error("eccentricity_sigma_px",
                                            config_.eccentricity_sigma_px, "[0, inf) (0 = off)"));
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
    left_cells_.push_back(cell);
    weight_.push_back(static_cast<float>(w));
  }
  if (left_cells_.size() < 16) {
    throw std::invalid_argument(range_error("fovea_window_px", config_.fovea_window_px,
                                            "large enough for 16 matchable cells"));
  }
  weighted_ = config_.eccentricity_sigma_px > 0.0;

  coarse_tables_ = config_.channels;
  const int radius = config_.refine_radius_px;
  if (radius > 0) {
    // One table per integer disparity the refinement can visit, plus one either side so the
    // parabola always has both neighbours.
    fine_first_px_ = static_cast<int>(std::floor(config_.min_disparity_px)) - radius - 1;
    const int last = static_cast<int>(std::ceil(config_.max_disparity_px)) + radius + 1;
    fine_tables_ = last - fine_first_px_ + 1;
  }
  const int tables = coarse_tables_ + fine_tables_;
  const std::size_t m = left_cells_.size();
  right_index_.resize(static_cast<std::size_t>(tables) * m);
  invalid_offset_.assign(tables + 1, 0);
  table_weight_.assign(tables, 0.0);
  table_matches_.assign(tables, 0);
  channel_disparity_px_.resize(config_.channels);
  const double step = (config_.max_disparity_px - config_.min_disparity_px) / (config_.channels - 1);
  for (int c = 0; c < coarse_tables_; ++c) {
    channel_disparity_px_[c] = static_cast<float>(config_.min_disparity_px + c * step);
    build_table(c, config_.min_disparity_px + c * step);
  }
  for (int f = 0; f < fine_tables_; ++f) build_table(coarse_tables_ + f, fine_first_px_ + f);

  // Per-frame buffers: mapping into them and every vector below keeps its size from now on.
  left_map_grey_.create(retina_.map_size(), CV_32FC1);
  right_map_grey_.create(retina_.map_size(), CV_32FC1);
  left_map_bgr_.create(retina_.map_size(), CV_32FC3);
  right_map_bgr_.create(retina_.map_size(), CV_32FC3);
  left_value_.assign(3 * m, 0.0f);
  right_value_.assign(3 * (static_cast<std::size_t>(retina_.cells()) + 1), 0.0f);
  left_total_.assign(6, 0.0);
  scores_.assign(config_.channels, kNaN);
  similarity_.assign(config_.channels, kNaN);
  fine_scores_.assign(std::max(fine_tables_, 1), kNaN);
  fine_similarity_.assign(std::max(fine_tables_, 1), kNaN);
  result_.scores = scores_;
  result_.similarity = similarity_;
  result_.channel_disparity_px = channel_disparity_px_;
}

void Estimator::build_table(int table, double disparity_px) {
  const std::size_t m = left_cells_.size();
  const auto dummy = static_cast<std::uint16_t>(retina_.cells());
  std::uint16_t* index = right_index_.data() + static_cast<std::size_t>(table) * m;
  double weight = 0.0;
  int matches = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const int cell = right_cell(retina_, left_cells_[i], disparity_px);
    if (cell < 0) {
      index[i] = dummy;
      invalid_.push_back(static_cast<std::int32_t>(i));
      continue;
    }
    index[i] = static_cast<std::uint16_t>(cell);
    weight += weight_[i];
    ++matches;
  }
  invalid_offset_[table + 1] = static_cast<std::int32_t>(invalid_.size());
  table_weight_[table] = weight;
  table_matches_[table] = matches;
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
  const std::size_t m = left_cells_.size();
  const std::size_t cells = static_cast<std::size_t>(retina_.cells());
  const float* lp = left_map.ptr<float>();
  const float* rp = right_map.ptr<float>();
  const int cn = left_map.channels();
  for (int p = 0; p < planes_; ++p) {
    const auto value = [&](const float* map, std::size_t cell) {
      return planes_ == 3 ? map[3 * cell + p] : (cn == 3 ? grey_of(map + 3 * cell) : map[cell]);
    };
    // Centre both maps on their means first: NCC and the mean-subtracted SSDs do not change, and
    // the float running sums of eq. 3.4 lose no precision to a large common offset.
    double mean_l = 0.0;
    for (std::size_t i = 0; i < m; ++i) mean_l += value(lp, left_cells_[i]);
    mean_l /= static_cast<double>(m);
    double mean_r = 0.0;
    for (std::size_t c = 0; c < cells; ++c) mean_r += value(rp, c);
    mean_r /= static_cast<double>(cells);
    float* lv = left_value_.data() + p * m;
    double swl = 0.0;
    double swll = 0.0;
    for (std::size_t i = 0; i < m; ++i) {
      const double l = value(lp, left_cells_[i]) - mean_l;
      const double w = weight_[i];
      lv[i] = static_cast<float>(w * l);
      swl += w * l;
      swll += w * l * l;
    }
    left_total_[2 * p] = swl;
    left_total_[2 * p + 1] = swll;
    float* rv = right_value_.data() + p * (cells + 1);
    for (std::size_t c = 0; c < cells; ++c) rv[c] = static_cast<float>(value(rp, c) - mean_r);
    rv[cells] = 0.0f;  // the dummy slot unmatched cells point at
  }
}

template <bool kWeighted>
Estimator::Sums Estimator::sums(int table, int plane) const noexcept {
  const std::size_t m = left_cells_.size();
  const std::uint16_t* index = right_index_.data() + static_cast<std::size_t>(table) * m;
  const float* lv = left_value_.data() + plane * m;
  const float* rv = right_value_.data() + plane * (static_cast<std::size_t>(retina_.cells()) + 1);
  const float* w = weight_.data();
  // eq. 3.4: only products of raw values inside the loop, the means enter afterwards. Unmatched
  // cells read the dummy 0 and add nothing to the right sums.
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
  // Left sums over matched cells only: the whole-retina totals minus the few unmatched cells.
  double sl = left_total_[2 * plane];
  double sll = left_total_[2 * plane + 1];
  for (int k = invalid_offset_[table]; k < invalid_offset_[table + 1]; ++k) {
    const int j = invalid_[k];
    const double wl = lv[j];  // w l
    sl -= wl;
    sll -= kWeighted ? wl * wl / w[j] : wl * wl;
  }
  return {table_weight_[table], sl, double(sr[0]) + sr[1] + sr[2] + sr[3],
          sll, double(srr[0]) + srr[1] + srr[2] + srr[3],
          double(slr[0]) + slr[1] + slr[2] + slr[3]};
}

bool Estimator::score_table(int table, float& score, float& similarity) const noexcept {
  double cov = 0.0;
  double var_l = 0.0;
  double var_r = 0.0;
  double n = 0.0;
  for (int p = 0; p < planes_; ++p) {
    const Sums s = weighted_ ? sums<true>(table, p) : sums<false>(table, p);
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

  // Coarse pass over the channels; channels with too few matches are left out.
  double max_weight = 0.0;
  for (int c = 0; c < coarse_tables_; ++c) max_weight = std::max(max_weight, table_weight_[c]);
  const double min_weight = config_.min_match_fraction * max_weight;
  // The report picks the highest NCC and the lowest SSD.
  const float sign = config_.method == Method::kNcc ? 1.0f : -1.0f;
  int best = -1;
  for (int c = 0; c < coarse_tables_; ++c) {
    scores_[c] = kNaN;
    similarity_[c] = kNaN;
    if (table_weight_[c] < min_weight) continue;
    if (!score_table(c, scores_[c], similarity_[c])) continue;
    if (best < 0 || sign * scores_[c] > sign * scores_[best]) best = c;
  }
  if (best < 0) return r;
  // Uniqueness against the best other local peak at least 3 channels away.
  float second = -std::numeric_limits<float>::infinity();
  for (int c = 0; c < coarse_tables_; ++c) {
    if (std::abs(c - best) < 3 || std::isnan(similarity_[c])) continue;
    const float left = c > 0 ? similarity_[c - 1] : kNaN;
    const float right = c + 1 < coarse_tables_ ? similarity_[c + 1] : kNaN;
    const bool peak = !(left > similarity_[c]) && !(right > similarity_[c]);
    if (peak) second = std::max(second, similarity_[c]);
  }

  double disparity = channel_disparity_px_[best];
  float best_similarity = similarity_[best];
  int matches = table_matches_[best];
  // Parabola vertex offset through (-1, a), (0, b), (1, c) of the score, in [-0.5, 0.5]; the
  // same formula serves a maximum (NCC) and a minimum (SSD).
  const auto vertex = [](double a, double b, double c) {
    const double denom = a - 2.0 * b + c;
    if (!(std::abs(denom) > 1e-12)) return 0.0;
    return std::clamp(0.5 * (a - c) / denom, -0.5, 0.5);
  };
  if (fine_tables_ > 0) {
    // Coarse-to-fine (anchors.md): integer disparities around the coarse peak, then a parabola.
    const int centre = static_cast<int>(std::lround(disparity));
    const int radius = config_.refine_radius_px;
    const auto fine_score = [&](int d, float& s, float& sim) {
      const int f = d - fine_first_px_;
      if (f < 0 || f >= fine_tables_ || table_weight_[coarse_tables_ + f] < min_weight) return false;
      return score_table(coarse_tables_ + f, s, sim);
    };
    int best_d = 0;
    float best_s = 0.0f;
    float best_sim = -2.0f;
    bool found = false;
    for (int d = centre - radius; d <= centre + radius; ++d) {
      float s = 0.0f;
      float sim = 0.0f;
      if (!fine_score(d, s, sim)) continue;
      if (!found || sign * s > sign * best_s) {
        best_d = d;
        best_s = s;
        best_sim = sim;
        found = true;
      }
    }
    if (found) {
      disparity = best_d;
      best_similarity = best_sim;
      matches = table_matches_[coarse_tables_ + best_d - fine_first_px_];
      float sm = 0.0f, sp = 0.0f, dummy = 0.0f;
      if (fine_score(best_d - 1, sm, dummy) && fine_score(best_d + 1, sp, dummy)) {
        disparity += vertex(sm, best_s, sp);
      }
    }
  } else if (best > 0 && best + 1 < coarse_tables_ && !std::isnan(scores_[best - 1]) &&
             !std::isnan(scores_[best + 1])) {
    const double step = channel_disparity_px_[1] - channel_disparity_px_[0];
    disparity += step * vertex(scores_[best - 1], scores_[best], scores_[best + 1]);
  }

  const float s_best = std::clamp(best_similarity, 0.0f, 1.0f);
  const float s2 = std::max(0.0f, second);
  const float uniqueness =
      second == -std::numeric_limits<float>::infinity()
          ? 1.0f
          : std::clamp((best_similarity - s2) / std::max(1e-6f, 1.0f - s2), 0.0f, 1.0f);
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
                       double fovea_window_px, double eccentricity_sigma_px, int* matches) {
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
  for (int cell = 0; cell < retina.cells(); ++cell) {
    const double w = left_weight(retina, cell, fovea_window_px, eccentricity_sigma_px);
    if (w <= 0.0) continue;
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
