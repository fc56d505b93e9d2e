// Centroid of a zero-disparity mask in image pixels (report section 4.2, CLogPolarCentroid).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "logpolar/logpolar.hpp"

namespace fovea::centroid {

/// Where in the chosen marks the target is.
enum class Estimate {
  /// Centroid of the marked cells, each weighted by its pixel area (the report's centroid).
  area_weighted,
  /// Centre of the marks' bounding box in image px, each side the `extent_trim_cells`-th outermost
  /// cell bound: the target's extent, not where its texture happens to have vertical edges.
  extent,
};

struct Config {
  Estimate estimate = Estimate::area_weighted;
  /// Marked cells closer than this many cells (log-polar 3 x 3 steps, sectors wrapping, the
  /// innermost ring one disk) form one cluster and only the cluster with the largest marked area
  /// counts (0 = every mark counts). Background matches away from the target drop out.
  int cluster_dilation_cells = 0;
  /// Extent: cells left out at each side (outliers at the target's border), cells.
  int extent_trim_cells = 3;
  /// Below this marked area the result is not valid (confidence 0), px.
  double min_area_px = 30.0;
  /// Marked area at which the confidence is 1/2, px: confidence = A / (A +
  /// half_confidence_area_px).
  double half_confidence_area_px = 500.0;
};

/// Centroid of the marked cells. Image axes: x right, y down, relative to the image centre
/// ((W − 1)/2, (H − 1)/2) — what the tracker turns into angles with the focal length.
struct Result {
  bool valid = false;
  double x_px = 0.0;
  double y_px = 0.0;
  double area_px = 0.0;     ///< marked pixels (cells weighted by their pixel count)
  int cells = 0;            ///< marked cells
  double spread_px = 0.0;   ///< RMS distance of the marked pixels from the centroid
  double confidence = 0.0;  ///< in [0, 1): A / (A + half_confidence_area_px), 0 when not valid
};

/// Centroid of a log-polar mask, each cell weighted by its Cartesian pixel area: a log-polar
/// cell's weight would otherwise fall as 1/ρ² and pull the centroid to the fovea.
class Centroid {
 public:
  /// Precomputes each cell's area and centre. Throws std::invalid_argument naming the parameter,
  /// its value and the valid range.
  Centroid(const logpolar::Retina& retina, const Config& config);

  /// `mask`: CV_8UC1, retina.map_size(), non-zero = marked. The open outermost ring is ignored.
  /// A mask of another size or type gives an invalid result.
  /// No allocation (the buffers are sized at construction).
  Result compute(const cv::Mat& mask) noexcept;

  const Config& config() const noexcept { return config_; }

 private:
  // Labels the clusters of `mask` (cluster_dilation_cells > 0) into label_; returns the label of
  // the one with the largest marked area, -1 if none.
  int largest_cluster(const cv::Mat& mask) noexcept;

  Config config_;
  cv::Size map_size_;
  std::vector<double> area_px_;         // per cell, 0 for the open ring and empty cells
  std::vector<cv::Point2d> offset_px_;  // cell centre relative to the image centre
  std::vector<cv::Rect2d> bounds_px_;   // cell's pixel extent relative to the image centre
  cv::Mat grown_, scratch_;             // dilated mask, and after the pass along the sectors
  std::vector<std::uint8_t> wrapped_;   // one ring, sectors wrapped at both ends
  // Runs of grown sectors in one ring, and the union-find over them.
  struct Run {
    int ring = 0, c0 = 0, c1 = 0;  // sectors c0..c1
  };
  int find(int run) noexcept;
  void unite(int a, int b) noexcept;
  std::vector<Run> runs_;
  std::vector<int> parent_;
  std::vector<int> label_;  // per cell of a run: its cluster's root run
  std::vector<double> cluster_area_;
  std::vector<double> low_x_, high_x_, low_y_, high_y_;  // extent: cell bounds of the marks
};

}  // namespace fovea::centroid
