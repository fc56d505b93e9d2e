#include "plot/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace fovea::plot {
namespace {
const cv::Scalar kInk(40, 40, 40);
const cv::Scalar kGrid(225, 225, 225);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
}  // namespace

cv::Scalar colour(std::size_t i) {
  static const cv::Scalar colours[] = {{200, 90, 30}, {40, 40, 220}, {40, 160, 40}, {160, 60, 160}, {0, 140, 220}};
  return colours[i % std::size(colours)];
}

std::string number(double v, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, std::abs(v) < 1e-12 ? 0.0 : v);
  return buffer;
}

double tick_step(double span, int count) {
  const double raw = span / std::max(count, 1);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

cv::Point Panel::at(double x, double y) const {
  const double u = (x - x0) / (x1 - x0);
  const double v = (y - y0) / (y1 - y0);
  return {box.x + static_cast<int>(std::lround(u * box.width)),
          box.y + box.height - static_cast<int>(std::lround(v * box.height))};
}

void Panel::draw(cv::Mat& canvas, const std::string& x_label, const std::string& y_label, int x_ticks, int y_ticks,
                 int x_decimals, int y_decimals) const {
  const double xs = tick_step(x1 - x0, x_ticks);
  for (double x = std::ceil(x0 / xs) * xs; x_ticks > 0 && x <= x1 + 1e-9; x += xs) {
    const cv::Point p = at(x, y0);
    cv::line(canvas, {p.x, box.y}, {p.x, box.y + box.height}, kGrid, 1);
    cv::line(canvas, p, {p.x, p.y + 5}, kInk, 1);
    const std::string t = number(x, x_decimals);
    const cv::Size ts = cv::getTextSize(t, kFont, 0.4, 1, nullptr);
    cv::putText(canvas, t, {p.x - ts.width / 2, p.y + 18}, kFont, 0.4, kInk, 1, cv::LINE_AA);
  }
  const double ys = tick_step(y1 - y0, y_ticks);
  for (double y = std::ceil(y0 / ys) * ys; y_ticks > 0 && y <= y1 + 1e-9; y += ys) {
    const cv::Point p = at(x0, y);
    cv::line(canvas, {box.x, p.y}, {box.x + box.width, p.y}, kGrid, 1);
    cv::line(canvas, p, {p.x - 5, p.y}, kInk, 1);
    const std::string t = number(y, y_decimals);
    const cv::Size ts = cv::getTextSize(t, kFont, 0.4, 1, nullptr);
    cv::putText(canvas, t, {p.x - 8 - ts.width, p.y + 4}, kFont, 0.4, kInk, 1, cv::LINE_AA);
  }
  cv::rectangle(canvas, box, kInk, 1);
  const cv::Size xl = cv::getTextSize(x_label, kFont, 0.5, 1, nullptr);
  cv::putText(canvas, x_label, {box.x + (box.width - xl.width) / 2, box.y + box.height + 38}, kFont, 0.5, kInk, 1,
              cv::LINE_AA);
  // The y label is drawn on a strip and rotated: OpenCV draws text horizontally only.
  const cv::Size yl = cv::getTextSize(y_label, kFont, 0.5, 1, nullptr);
  cv::Mat strip(yl.height + 8, yl.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(strip, y_label, {2, yl.height + 2}, kFont, 0.5, kInk, 1, cv::LINE_AA);
  cv::Mat rotated;
  cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  const int left = std::max(0, box.x - 60);
  const int top = std::max(0, box.y + (box.height - rotated.rows) / 2);
  if (left + rotated.cols <= canvas.cols && top + rotated.rows <= canvas.rows) {
    rotated.copyTo(canvas(cv::Rect(left, top, rotated.cols, rotated.rows)));
  }
}

void Panel::line(cv::Mat& canvas, const std::vector<double>& xs, const std::vector<double>& ys,
                 const cv::Scalar& c, int thickness) const {
  std::vector<cv::Point> run;
  auto flush = [&] {
    if (run.size() > 1) cv::polylines(canvas, run, false, c, thickness, cv::LINE_AA);
    run.clear();
  };
  for (std::size_t i = 0; i < std::min(xs.size(), ys.size()); ++i) {
    if (std::isnan(xs[i]) || std::isnan(ys[i])) {
      flush();
      continue;
    }
    run.push_back(at(std::clamp(xs[i], x0, x1), std::clamp(ys[i], std::min(y0, y1), std::max(y0, y1))));
  }
  flush();
}

void legend(cv::Mat& canvas, cv::Point origin, const std::vector<std::string>& names, const std::vector<int>& thickness) {
  int width = 60;
  for (const auto& n : names) width = std::max(width, 56 + cv::getTextSize(n, kFont, 0.45, 1, nullptr).width);
  const int h = 20 * static_cast<int>(names.size()) + 8;
  cv::rectangle(canvas, cv::Rect(origin.x, origin.y, width, h), cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(canvas, cv::Rect(origin.x, origin.y, width, h), cv::Scalar(120, 120, 120), 1);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const int y = origin.y + 16 + 20 * static_cast<int>(i);
    const int t = i < thickness.size() ? thickness[i] : 2;
    cv::line(canvas, {origin.x + 8, y - 4}, {origin.x + 38, y - 4}, colour(i), t, cv::LINE_AA);
    cv::putText(canvas, names[i], {origin.x + 46, y}, kFont, 0.45, kInk, 1, cv::LINE_AA);
  }
}

void title(cv::Mat& canvas, const std::string& text, cv::Point at) {
  cv::putText(canvas, text, at, kFont, 0.6, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
}

void write_png(const cv::Mat& image, const std::string& path) {
  if (!cv::imwrite(path, image)) throw std::runtime_error("cannot write '" + path + "'");
}

std::pair<double, double> range_of(const std::vector<const std::vector<double>*>& series, double pad) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto* s : series) {
    for (double v : *s) {
      if (std::isnan(v)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  if (!(lo <= hi)) return {0.0, 1.0};
  if (hi - lo < 1e-9) {
    lo -= 0.5;
    hi += 0.5;
  }
  const double p = (hi - lo) * pad;
  return {lo - p, hi + p};
}

}  // namespace fovea::plot
