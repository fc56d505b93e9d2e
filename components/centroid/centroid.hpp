// Centroid of a zero-disparity mask in image pixels (report section 4.2, CLogPolarCentroid).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "logpolar/logpolar.hpp"

namespace fovea::centroid {

struct Config {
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
  Result compute(const cv::Mat& mask) const noexcept;

  const Config& config() const noexcept { return config_; }

 private:
  Config config_;
  cv::Size map_size_;
  std::vector<double> area_px_;         // per cell, 0 for the open ring and empty cells
  std::vector<cv::Point2d> offset_px_;  // cell centre relative to the image centre
};

}  // namespace fovea::centroid
