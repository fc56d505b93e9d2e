// Zero-disparity filter on log-polar stereo maps (report section 4.1, eq. 4.1-4.6).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "logpolar/logpolar.hpp"

namespace fovea::zdf {

/// How the similarity threshold S(ξ) of eq. 4.4 falls with the ring index ξ (1-based, ξ = 1 at the
/// centre, ξmax = rings_total). The report's eq. 4.5 is garbled; both forms keep its stated
/// properties: S(1) = s0, decreasing outwards, so the centre is judged more leniently than the
/// periphery.
enum class SimilarityProfile {
  /// S(ξ) = s0 (ξmax + 2 − ξ) / (ξmax + 1): from s0 at ξ = 1 to 2 s0 / (ξmax + 1) at ξmax.
  linear,
  /// S(ξ) = s0 exp(−(ξ − 1) / decay_rings).
  exponential,
};

/// Filter parameters. Gradients are in grey levels per Cartesian pixel (eq. 4.1), so the
/// thresholds do not depend on the retina's geometry.
struct Config {
  /// Q of eq. 4.2: both eyes' |∂I/∂x| must exceed it (a vertical edge is present), grey/px.
  double quality_threshold = 3.0;
  /// s0 = S(1) of eq. 4.4-4.5, grey/px.
  double similarity_s0 = 3.0;
  SimilarityProfile profile = SimilarityProfile::linear;
  /// Exponential profile's decay length, rings.
  double decay_rings = 40.0;
  /// Orientation test (beyond the report): both eyes' |∂I/∂x| must be at least this times their
  /// |∂I/∂y| (0 = off). A near-horizontal edge looks the same after any horizontal shift (the
  /// aperture problem), so it passes eq. 4.4 at every disparity: on the sim head the building's
  /// floor lines were marked as zero disparity 4 m behind the target.
  double min_orientation_ratio = 0.0;
  /// Cleanup 1: drop mask cells with fewer than this many set 8-neighbours (0 = off). Sectors
  /// wrap around, rings do not.
  int min_neighbours = 0;
  /// Cleanup 2: a 3 x 3 morphological closing (dilate, then erode) after the neighbour test,
  /// joining the edge fragments of one object into a blob.
  bool close = false;
};

/// Zero-disparity filter: marks cells where both eyes see a vertical edge (quality, eq. 4.2-4.3)
/// with the same horizontal gradient (similarity, eq. 4.4), i.e. scene points at the fixation
/// depth (joint test, eq. 4.6).
class Filter {
 public:
  /// Keeps a reference to `retina` (it must outlive the filter) and allocates all buffers.
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  Filter(const logpolar::Retina& retina, const Config& config);

  /// Runs eq. 4.1-4.6 on the left and right maps (CV_32FC1, retina.map_size()). Writes `mask`
  /// (CV_8UC1, rings x sectors, 255 = zero disparity, 0 = not); `mask` is (re)allocated only if
  /// its size or type differ. The outermost (open) ring is always 0: it pools everything beyond
  /// rho_max. Returns false, leaving `mask` alone, for maps of another size or type.
  bool apply(const cv::Mat& left_map, const cv::Mat& right_map, cv::Mat& mask) noexcept;

  /// S(ξ) for the 0-based ring index `ring` (ξ = ring + 1), grey/px.
  double similarity_threshold(int ring) const noexcept { return similarity_[ring]; }
  /// ∂I/∂x of the last apply(), eq. 4.1, grey/px (CV_32FC1 rings x sectors).
  const cv::Mat& gradient_x_left() const noexcept { return dx_left_; }
  const cv::Mat& gradient_x_right() const noexcept { return dx_right_; }
  /// Cells set by the last apply().
  int marked_cells() const noexcept { return marked_; }
  const Config& config() const noexcept { return config_; }

 private:
  void remove_isolated(cv::Mat& mask) noexcept;
  void dilate_or_erode(const cv::Mat& in, cv::Mat& out, bool dilate) noexcept;

  const logpolar::Retina& retina_;
  Config config_;
  std::vector<double> similarity_;  // S per ring
  cv::Mat dx_left_, dy_left_, dx_right_, dy_right_;
  cv::Mat scratch_a_, scratch_b_;
  int marked_ = 0;
};

}  // namespace fovea::zdf
