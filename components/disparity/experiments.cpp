#include "disparity/experiments.hpp"

#include "plot/plot.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

namespace fovea::disparity {
namespace {

constexpr Method kMethods[] = {Method::kNcc, Method::kSsd1, Method::kSsd3};

cv::Mat scaled_bgr(const cv::Mat& image, cv::Size size) {
  if (image.empty() || image.type() != CV_8UC3) {
    throw std::invalid_argument("disparity experiments: image must be a non-empty CV_8UC3");
  }
  cv::Mat out;
  cv::resize(image, out, size, 0, 0, cv::INTER_AREA);
  return out;
}

cv::Mat translated(const cv::Mat& left, double disparity_px) {
  // x_right = x_left - d: the right view samples the left at x + d.
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, -disparity_px, 0, 1, 0);
  cv::Mat right;
  cv::warpAffine(left, right, m, left.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return right;
}

using plot::number;
using plot::Panel;
using plot::write_png;

// One colour per method, as in the legend.
cv::Scalar method_colour(std::size_t k) { return plot::colour(k); }

std::ofstream open_csv(const std::string& path) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("disparity experiments: cannot write '" + path + "'");
  return out;
}

}  // namespace

std::vector<SweepRow> disparity_sweep(const cv::Mat& image, double from_px, double to_px,
                                      double step_px, cv::Size size, const Config& base) {
  if (!(step_px > 0.0) || !(to_px >= from_px)) {
    throw std::invalid_argument(
        "disparity_sweep: need step_px > 0 and to_px >= from_px, got from " + number(from_px, 3) +
        " to " + number(to_px, 3) + " step " + number(step_px, 3));
  }
  const cv::Mat left = scaled_bgr(image, size);
  std::vector<Estimator> estimators;
  for (Method m : kMethods) {
    Config c = base;
    c.method = m;
    estimators.emplace_back(size.width, size.height, c);
  }
  std::vector<SweepRow> rows;
  const int n = static_cast<int>(std::floor((to_px - from_px) / step_px + 1e-9)) + 1;
  for (int i = 0; i < n; ++i) {
    const double d = from_px + i * step_px;
    const cv::Mat right = translated(left, d);
    SweepRow row;
    row.true_px = d;
    double* out[] = {&row.ncc_px, &row.ssd1_px, &row.ssd3_px};
    for (std::size_t k = 0; k < estimators.size(); ++k) {
      const Result& r = estimators[k].estimate(left, right);
      *out[k] = r.valid ? r.disparity_px : std::nan("");
    }
    rows.push_back(row);
  }
  return rows;
}

void write_sweep_csv(const std::vector<SweepRow>& rows, const std::string& path) {
  std::ofstream out = open_csv(path);
  out << "true_px,ncc_px,ssd1_px,ssd3_px\n";
  for (const SweepRow& r : rows) {
    out << r.true_px << ',' << r.ncc_px << ',' << r.ssd1_px << ',' << r.ssd3_px << '\n';
  }
}

cv::Mat plot_sweep(const std::vector<SweepRow>& rows, const std::string& title) {
  cv::Mat canvas(820, 760, CV_8UC3, cv::Scalar(255, 255, 255));
  if (rows.empty()) return canvas;
  double lo = rows.front().true_px;
  double hi = rows.back().true_px;
  if (hi <= lo) hi = lo + 1.0;
  double max_err = 0.5;
  for (const SweepRow& r : rows) {
    for (double v : {r.ncc_px, r.ssd1_px, r.ssd3_px}) {
      if (!std::isnan(v)) max_err = std::max(max_err, std::abs(v - r.true_px));
    }
  }
  max_err = std::ceil(max_err * 2.0) / 2.0;
  const Panel main{{90, 50, 640, 480}, lo, hi, lo, hi};
  const Panel error{{90, 620, 640, 140}, lo, hi, -max_err, max_err};
  main.draw(canvas, "true disparity [px]", "computed disparity [px]", 10, 10, 0, 0);
  error.draw(canvas, "true disparity [px]", "error [px]", 10, 4, 0, 1);
  cv::line(canvas, main.at(lo, lo), main.at(hi, hi), cv::Scalar(160, 160, 160), 1, cv::LINE_AA);
  cv::line(canvas, error.at(lo, 0), error.at(hi, 0), cv::Scalar(160, 160, 160), 1, cv::LINE_AA);
  for (int k = 0; k < 3; ++k) {
    std::vector<cv::Point> line;
    std::vector<cv::Point> err;
    for (const SweepRow& r : rows) {
      const double v = k == 0 ? r.ncc_px : (k == 1 ? r.ssd1_px : r.ssd3_px);
      if (std::isnan(v)) continue;
      line.push_back(main.at(r.true_px, std::clamp(v, lo, hi)));
      err.push_back(error.at(r.true_px, std::clamp(v - r.true_px, -max_err, max_err)));
    }
    // Thick to thin so that coinciding curves all stay visible.
    const int thickness = 5 - 2 * k;
    cv::polylines(canvas, line, false, method_colour(k), thickness, cv::LINE_AA);
    cv::polylines(canvas, err, false, method_colour(k), thickness, cv::LINE_AA);
  }
  plot::legend(canvas, {main.box.x + 12, main.box.y + 12}, {"NCC", "SSD1", "SSD3"}, {5, 3, 1});
  cv::putText(canvas, title, {90, 32}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(20, 20, 20), 1,
              cv::LINE_AA);
  return canvas;
}

void write_sweep_png(const std::vector<SweepRow>& rows, const std::string& title,
                     const std::string& path) {
  write_png(plot_sweep(rows, title), path);
}

std::vector<TimingRow> disparity_timing(const cv::Mat& image, int repeat, cv::Size size,
                                        const Config& base) {
  if (repeat < 1) {
    throw std::invalid_argument("disparity_timing: parameter 'repeat' = " + std::to_string(repeat) +
                                " is out of range [1, inf)");
  }
  const cv::Mat left = scaled_bgr(image, size);
  const cv::Mat right = translated(left, 10.0);
  std::vector<TimingRow> rows;
  for (Method m : kMethods) {
    Config c = base;
    c.method = m;
    Estimator estimator(size.width, size.height, c);
    estimator.estimate(left, right);  // warm the caches
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < repeat; ++i) estimator.estimate(left, right);
    const std::chrono::duration<double> dt = std::chrono::steady_clock::now() - t0;
    rows.push_back({std::string(to_string(m)), repeat, dt.count(), dt.count() / repeat * 1e6});
  }
  return rows;
}

void write_timing_csv(const std::vector<TimingRow>& rows, const std::string& path) {
  std::ofstream out = open_csv(path);
  out << "method,repeat,total_s,per_estimate_us\n";
  for (const TimingRow& r : rows) {
    out << r.method << ',' << r.repeat << ',' << r.total_s << ',' << r.per_estimate_us << '\n';
  }
}

cv::Mat plot_timing(const std::vector<TimingRow>& rows, const std::string& title) {
  cv::Mat canvas(520, 640, CV_8UC3, cv::Scalar(255, 255, 255));
  if (rows.empty()) return canvas;
  double top = 0.0;
  for (const TimingRow& r : rows) top = std::max(top, r.per_estimate_us);
  top = std::max(1.0, top * 1.15);
  const Panel panel{{100, 50, 500, 380}, 0.0, static_cast<double>(rows.size()), 0.0, top};
  panel.draw(canvas, "", "time per estimate [us]", 0, 8, 0, 0);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const cv::Point a = panel.at(i + 0.2, 0.0);
    const cv::Point b = panel.at(i + 0.8, rows[i].per_estimate_us);
    cv::rectangle(canvas, cv::Rect(a, b), method_colour(i), cv::FILLED);
    const std::string v = number(rows[i].per_estimate_us, 1);
    cv::putText(canvas, v, {a.x + 4, b.y - 6}, font, 0.45, cv::Scalar(40, 40, 40), 1, cv::LINE_AA);
    std::string name = rows[i].method;
    std::transform(name.begin(), name.end(), name.begin(), ::toupper);
    cv::putText(canvas, name, {a.x + 10, a.y + 40}, font, 0.55, cv::Scalar(40, 40, 40), 1,
                cv::LINE_AA);
  }
  cv::putText(canvas, title, {100, 32}, font, 0.6, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  return canvas;
}

void write_timing_png(const std::vector<TimingRow>& rows, const std::string& title,
                      const std::string& path) {
  write_png(plot_timing(rows, title), path);
}

Config point_config(Method method) {
  Config c;
  c.method = method;
  c.eccentricity_sigma_px = 20.0;
  return c;
}

PointDisparity disparity_at(const cv::Mat& left, const cv::Mat& right, int x_px, int y_px,
                            Method method) {
  return disparity_at(left, right, x_px, y_px, point_config(method));
}

PointDisparity disparity_at(const cv::Mat& left, const cv::Mat& right, int x_px, int y_px,
                            const Config& config) {
  if (left.size() != right.size() || left.type() != right.type()) {
    throw std::invalid_argument("disparity_at: left and right images differ in size or type");
  }
  if (x_px < 0 || x_px >= left.cols || y_px < 0 || y_px >= left.rows) {
    throw std::invalid_argument("disparity_at: point (" + std::to_string(x_px) + ", " +
                                std::to_string(y_px) + ") is outside the " +
                                std::to_string(left.cols) + " x " + std::to_string(left.rows) +
                                " image");
  }
  Estimator estimator(left.cols, left.rows, config, x_px, y_px);
  const Result& r = estimator.estimate(left, right);
  return {r.valid, r.disparity_px, r.confidence};
}

}  // namespace fovea::disparity
