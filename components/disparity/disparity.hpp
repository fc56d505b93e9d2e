// Horizontal disparity by disparity channels on log-polar maps (report section 3.1).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <string_view>
#include <vector>

#include "logpolar/logpolar.hpp"

namespace fovea::disparity {

/// Matching measure. All three are computed over a channel's matching cells only and normalised
/// by their number (or weight sum).
enum class Method {
  kNcc,   ///< eq. 3.3 in the running-sum form of eq. 3.4, grey; higher is better, in [-1, 1].
  kSsd1,  ///< eq. 3.1, grey, mean-subtracted; lower is better, grey levels^2 per cell.
  kSsd3,  ///< eq. 3.2, B, G, R as a vector, mean-subtracted; lower is better. MONO8 input -> kSsd1.
};

std::string_view to_string(Method method) noexcept;

/// Estimator parameters. Units are in the names.
struct Config {
  Method method = Method::kNcc;
  /// Number of disparity channels, spread evenly over [min_disparity_px, max_disparity_px].
  int channels = 60;
  double min_disparity_px = -100.0;
  double max_disparity_px = 100.0;
  /// Coarse-to-fine refinement: every integer disparity within this radius of the coarse peak is
  /// scored on all cells (the window walks on while the best sits on its edge), then a parabola
  /// through the best and its neighbours. 2 covers the +-1.7 px between 60 channels over 200 px.
  /// 0 -> parabola on the channels only.
  int refine_radius_px = 2;
  /// A channel is scored only if its matched weight is at least this fraction of the best
  /// channel's (few matches make noisy scores at extreme disparities).
  double min_match_fraction = 0.5;
  /// Match only left cells whose centre is nearer than this to the retina centre; 0 = all.
  double fovea_window_px = 0.0;
  /// Weight left cells by exp(-rho^2 / (2 sigma^2)); 0 = uniform weights.
  double eccentricity_sigma_px = 0.0;
  /// The coarse channel pass uses every n-th matchable left cell (in ring-major order, so every
  /// n-th sector of each ring), as iCub's vergence sums every 25th pixel; the refinement uses all
  /// cells. 1 = all cells in both passes.
  int coarse_cell_stride = 8;
  /// Use the AVX2 + FMA kernels where the CPU has them; false forces the portable scalar code
  /// (the tests run both against the reference).
  bool use_simd = true;
  logpolar::Geometry geometry{};
};

/// One estimate. The spans point into the Estimator and are valid until its next estimate.
struct Result {
  bool valid = false;
  /// Positive when the content sits further left in the right image: x_right = x_left - d.
  float disparity_px = 0.0f;
  /// disparity_px / image width (report section 3.3): in [-1, 1] for |d| <= width.
  float disparity_norm = 0.0f;
  /// clamp(s_best, 0, 1) * uniqueness, s = similarity below (s_best after refinement);
  /// uniqueness = clamp((s_c - s2) / 0.1, 0, 1), s_c the coarse peak, s2 the best other local
  /// peak of the coarse curve >= 3 channels away (uniqueness 1 if there is none).
  float confidence = 0.0f;
  int best_channel = -1;
  /// Matched left cells at the best channel.
  int matches = 0;
  /// Per channel: the method's own score (NCC, or SSD); NaN where the channel was not scored.
  std::span<const float> scores;
  /// Per channel, for every method: NCC, or 2 cov / (var_L + var_R) = 1 - SSD / (var_L + var_R)
  /// for the SSDs; in [-1, 1], higher is better; NaN where not scored.
  std::span<const float> similarity;
  /// Disparity of each channel in px.
  std::span<const float> channel_disparity_px;
};

/// Disparity channels over a log-polar retina shared by both views.
///
/// Per channel (and per integer disparity for the refinement) a table built once says which
/// right cell each left cell meets: the left cell's centre moved by -d in x, re-indexed in the
/// right retina; cells that leave the image or land in the open outermost ring are skipped and
/// the match count (weight) is kept. estimate() allocates nothing. Not thread-safe (per-frame
/// buffers are members): one Estimator per thread; logpolar::Retina::map is const and safe.
class Estimator {
 public:
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  Estimator(int width_px, int height_px, const Config& config = {}, double centre_x_px = -1.0,
            double centre_y_px = -1.0);
  // Result's spans point into this object's buffers: moving keeps them, copying would not.
  Estimator(const Estimator&) = delete;
  Estimator& operator=(const Estimator&) = delete;
  Estimator(Estimator&&) noexcept = default;
  Estimator& operator=(Estimator&&) noexcept = default;

  /// Left and right W x H images, both CV_8UC3 (BGR) or both CV_8UC1. Invalid result if not.
  const Result& estimate(const cv::Mat& left, const cv::Mat& right) noexcept;
  /// Same on retina maps (Retina::map output, CV_32FC3 or CV_32FC1 of retina().map_size()).
  const Result& estimate_maps(const cv::Mat& left_map, const cv::Mat& right_map) noexcept;

  const logpolar::Retina& retina() const noexcept { return retina_; }
  const Config& config() const noexcept { return config_; }
  int channels() const noexcept { return config_.channels; }
  /// Left cells taking part in matching (non-empty, inside the window, not in the open ring).
  int matchable_cells() const noexcept { return static_cast<int>(fine_.cells.size()); }
  /// Matched left cells of channel c (of the coarse subset).
  int channel_matches(int channel) const noexcept { return coarse_.table_matches[channel]; }

 private:
  struct Sums {
    double n, sl, sr, sll, srr, slr;
  };
  // Matching tables over one set of left cells: the coarse channels use every
  // coarse_cell_stride-th matchable cell, the refinement uses all of them.
  struct TableSet {
    std::vector<std::int32_t> cells;           // M left cells
    std::size_t padded = 0;                    // M rounded up to 16: the row length below
    std::vector<float> weight;                 // padded
    std::vector<std::uint16_t> right_index;    // tables x padded; unmatched -> dummy slot
    std::vector<std::int32_t> invalid_offset;  // tables + 1 offsets into invalid
    std::vector<std::int32_t> invalid;         // positions without a match, per table
    std::vector<double> table_weight;          // matched weight per table
    std::vector<std::int32_t> table_matches;   // matched cells per table
    std::vector<float> left_value;             // planes x padded: w (L - offset), per frame
    double left_total[6] = {};                 // per plane: sum w L, sum w L^2, per frame
    double max_weight = 0.0;
  };
  void build_table(TableSet& set, int table, double disparity_px);
  void load_maps(const cv::Mat& left_map, const cv::Mat& right_map) noexcept;
  bool score_table(const TableSet& set, int table, float& score, float& similarity) const noexcept;
  template <bool kWeighted>
  Sums sums(const TableSet& set, int table, int plane) const noexcept;

  Config config_;
  logpolar::Retina retina_;
  int planes_ = 1;         // 1 grey, 3 for SSD3 on colour input
  int fine_first_px_ = 0;  // integer disparity of the first refinement table
  int fine_tables_ = 0;
  bool weighted_ = false;
  bool use_avx2_ = false;  // AVX2 for the plane sums where the CPU has it
  enum class Kernel { kScalar, kAvx2 };
  Kernel kernel_ = Kernel::kScalar;  // gather kernel of the running sums
  TableSet coarse_;
  TableSet fine_;

  // Per-frame buffers, allocated in the constructor.
  cv::Mat left_map_grey_, right_map_grey_, left_map_bgr_, right_map_bgr_;
  std::vector<float> right_value_;  // planes x (cells + 1), centred; last slot = 0 (dummy)
  std::vector<float> left_plane_;   // one plane of the left map, cells
  std::vector<float> scores_, similarity_, channel_disparity_px_, fine_scores_, fine_similarity_;
  Result result_;
};

/// Plain scalar reference (the tests' oracle): scores one disparity straight from the maps with
/// the two-pass formulas of eq. 3.1-3.3, no tables. Returns NaN if nothing matches.
/// `cell_stride` picks every n-th matchable left cell, as Config::coarse_cell_stride.
double reference_score(const logpolar::Retina& retina, const cv::Mat& left_map,
                       const cv::Mat& right_map, double disparity_px, Method method,
                       double fovea_window_px = 0.0, double eccentricity_sigma_px = 0.0,
                       int cell_stride = 1, int* matches = nullptr);

}  // namespace fovea::disparity
