// The report's section 3.2 experiments as pure library functions (the CLI calls them later).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "disparity/disparity.hpp"

namespace fovea::disparity {

/// One disparity of a sweep: the true shift and each method's estimate, px.
struct SweepRow {
  double true_px = 0.0;
  double ncc_px = 0.0;
  double ssd1_px = 0.0;
  double ssd3_px = 0.0;
};

/// Report Test 1 / 2 (Fig. 3.4, 3.6): `image` (BGR8) scaled to `size` is the left view; the right
/// view is the left translated horizontally so that x_right = x_left - d (replicated border), for
/// d = from_px, from_px + step_px, ... <= to_px. `base` sets everything but the method.
/// Throws std::invalid_argument on an empty image or a bad range.
std::vector<SweepRow> disparity_sweep(const cv::Mat& image, double from_px, double to_px,
                                      double step_px, cv::Size size = {640, 480},
                                      const Config& base = {});

/// CSV with the header exactly `true_px,ncc_px,ssd1_px,ssd3_px`. Throws std::runtime_error if
/// the file cannot be written.
void write_sweep_csv(const std::vector<SweepRow>& rows, const std::string& path);
/// True vs computed disparity, one colour per method, with an error panel below; BGR8.
cv::Mat plot_sweep(const std::vector<SweepRow>& rows, const std::string& title);
/// plot_sweep written as PNG. Throws std::runtime_error if the file cannot be written.
void write_sweep_png(const std::vector<SweepRow>& rows, const std::string& title,
                     const std::string& path);

/// Report Test 3 (Fig. 3.7): time of `repeat` estimates per method on `image` scaled to `size`,
/// translated by 10 px.
struct TimingRow {
  std::string method;
  int repeat = 0;
  double total_s = 0.0;
  double per_estimate_us = 0.0;
};
std::vector<TimingRow> disparity_timing(const cv::Mat& image, int repeat,
                                        cv::Size size = {640, 480}, const Config& base = {});
/// CSV with the header exactly `method,repeat,total_s,per_estimate_us`.
void write_timing_csv(const std::vector<TimingRow>& rows, const std::string& path);
/// Bar chart of per_estimate_us per method; BGR8.
cv::Mat plot_timing(const std::vector<TimingRow>& rows, const std::string& title);
/// plot_timing written as PNG. Throws std::runtime_error if the file cannot be written.
void write_timing_png(const std::vector<TimingRow>& rows, const std::string& title,
                      const std::string& path);

/// Disparity of what a retina centred at pixel (x_px, y_px) of the left image looks at.
struct PointDisparity {
  bool valid = false;
  double disparity_px = 0.0;
  double confidence = 0.0;
};
/// Config for disparity_at: left cells weighted by exp(-rho^2 / (2 (20 px)^2)), so the periphery
/// at other depths does not outvote the centre on real stereo (anchors.md). On Middlebury Aloe at
/// half size this beat both the whole retina and a hard 30 px window (disparity/README.md).
Config point_config(Method method);
/// Builds an Estimator centred at (x_px, y_px) (tables are rebuilt: a configure-time cost,
/// not a per-frame one) and estimates once. Both images BGR8 or both MONO8, same size.
PointDisparity disparity_at(const cv::Mat& left, const cv::Mat& right, int x_px, int y_px,
                            Method method);
PointDisparity disparity_at(const cv::Mat& left, const cv::Mat& right, int x_px, int y_px,
                            const Config& config);

}  // namespace fovea::disparity
