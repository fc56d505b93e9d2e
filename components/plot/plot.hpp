#pragma once
// Plots for experiments and runs, drawn with OpenCV into PNG: axes with "nice" ticks and grid,
// line series, legends. Small on purpose: what fovea's reports need, nothing more.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fovea::plot {

/// Distinct series colours (BGR), cycled.
cv::Scalar colour(std::size_t i);
/// v with `decimals` decimals.
std::string number(double v, int decimals);
/// A "nice" tick step for `span`: 1, 2 or 5 times a power of ten, about `count` ticks.
double tick_step(double span, int count);

/// An axes box that maps data (x0..x1, y0..y1) to pixels of a canvas.
struct Panel {
  cv::Rect box;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  cv::Point at(double x, double y) const;
  /// Grid, ticks, tick labels, frame and axis labels.
  void draw(cv::Mat& canvas, const std::string& x_label, const std::string& y_label, int x_ticks, int y_ticks,
            int x_decimals, int y_decimals) const;
  /// A polyline through (xs[i], ys[i]), clamped into the panel; NaN values break the line.
  void line(cv::Mat& canvas, const std::vector<double>& xs, const std::vector<double>& ys, const cv::Scalar& colour,
            int thickness) const;
};

/// A legend box at `origin` with one entry per name, coloured as colour(i) with `thickness(i)`.
void legend(cv::Mat& canvas, cv::Point origin, const std::vector<std::string>& names,
            const std::vector<int>& thickness = {});
void title(cv::Mat& canvas, const std::string& text, cv::Point at);
/// Throws std::runtime_error naming the path when the file cannot be written.
void write_png(const cv::Mat& image, const std::string& path);

/// Min and max of several series (NaN ignored), padded by `pad` of the span; {0, 1} if empty.
std::pair<double, double> range_of(const std::vector<const std::vector<double>*>& series, double pad = 0.05);

}  // namespace fovea::plot
