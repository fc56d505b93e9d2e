// `fovea experiment ...`: the report's section 3.2 disparity experiments from the command line,
// over the pure library functions of disparity/experiments.hpp. No DDS is involved.
//
// Every option is taken as text and parsed here, so that any bad input (a missing or unreadable
// file, bad syntax, an empty range) gets one line naming the option and its value and exit code 2,
// before any file is written. Results are computed before the output folder is touched, and files
// already written are removed if a later one fails: no partial output is left.
#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "disparity/experiments.hpp"

namespace fovea::cli {
namespace {

namespace fs = std::filesystem;
namespace dsp = fovea::disparity;

constexpr int kExitBadInput = 2;

// A user error: printed as "fovea experiment NAME: MESSAGE", exit code 2.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string quoted(const std::string& option, const std::string& value) {
  return option + " '" + value + "'";
}

template <class T>
std::optional<T> parse_number(const std::string& text) {
  T value{};
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end) return std::nullopt;
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) return std::nullopt;
  }
  return value;
}

double parse_px(const std::string& option, const std::string& text, double limit_px) {
  const auto v = parse_number<double>(text);
  if (!v) throw BadInput(quoted(option, text) + " is not a number");
  if (std::abs(*v) > limit_px) {
    std::ostringstream range;
    range << " is out of range [" << -limit_px << ", " << limit_px << "]";
    throw BadInput(quoted(option, text) + range.str());
  }
  return *v;
}

int parse_int(const std::string& option, const std::string& text, int min, int max) {
  const auto v = parse_number<int>(text);
  if (!v) throw BadInput(quoted(option, text) + " is not an integer");
  if (*v < min || *v > max) {
    throw BadInput(quoted(option, text) + " is out of range [" + std::to_string(min) + ", " +
                   std::to_string(max) + "]");
  }
  return *v;
}

// "A<sep>B" as two integers, e.g. "640x480" or "320,240".
std::optional<std::pair<int, int>> parse_pair(const std::string& text, char sep) {
  const auto at = text.find(sep);
  if (at == std::string::npos) return std::nullopt;
  const auto a = parse_number<int>(text.substr(0, at));
  const auto b = parse_number<int>(text.substr(at + 1));
  if (!a || !b) return std::nullopt;
  return std::pair{*a, *b};
}

cv::Size parse_size(const std::string& text) {
  const auto p = parse_pair(text, 'x');
  if (!p) throw BadInput(quoted("--size", text) + " is not WIDTHxHEIGHT, e.g. 640x480");
  // Below 64 px the default retina (rho_max 246 px) sees almost only replicated border.
  if (p->first < 64 || p->first > 4096 || p->second < 64 || p->second > 4096) {
    throw BadInput(quoted("--size", text) + ": width and height must be in [64, 4096]");
  }
  return {p->first, p->second};
}

dsp::Method parse_method(const std::string& text) {
  if (text == "ncc") return dsp::Method::kNcc;
  if (text == "ssd1") return dsp::Method::kSsd1;
  if (text == "ssd3") return dsp::Method::kSsd3;
  throw BadInput(quoted("--method", text) + " is not one of ncc, ssd1, ssd3");
}

cv::Mat read_image(const std::string& option, const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw BadInput(quoted(option, path) + ": no such file");
  cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  if (image.empty()) throw BadInput(quoted(option, path) + ": not an image OpenCV can read");
  return image;
}

// Creates `dir` if needed and runs `write` with the paths to fill; on failure removes whatever
// was written (and `dir`, if it was created here) and reports the folder as bad input.
void write_outputs(const std::string& dir, const std::vector<std::string>& names,
                   const std::function<void(const std::vector<std::string>&)>& write) {
  std::error_code ec;
  const bool existed = fs::exists(dir, ec);
  if (existed && !fs::is_directory(dir, ec)) {
    throw BadInput(quoted("--out", dir) + " is not a folder");
  }
  if (!existed && !fs::create_directories(dir, ec)) {
    throw BadInput(quoted("--out", dir) + ": cannot create the folder: " + ec.message());
  }
  std::vector<std::string> paths;
  for (const auto& n : names) paths.push_back((fs::path(dir) / n).string());
  try {
    write(paths);
  } catch (const std::exception& e) {
    for (const auto& p : paths) fs::remove(p, ec);
    if (!existed) fs::remove(dir, ec);
    throw BadInput(quoted("--out", dir) + ": " + e.what());
  }
}

struct SweepOptions {
  std::string image, from = "-100", to = "100", step = "1", size = "640x480", out;
};

void require(const std::string& option, const std::string& value) {
  if (value.empty()) throw BadInput(option + " is required");
}

int sweep(const SweepOptions& o) {
  require("--image", o.image);
  require("--out", o.out);
  const double from = parse_px("--from", o.from, 4096);
  const double to = parse_px("--to", o.to, 4096);
  const double step = parse_px("--step", o.step, 4096);
  if (from > to) {
    throw BadInput("--from " + o.from + " is greater than --to " + o.to);
  }
  if (!(step > 0)) throw BadInput(quoted("--step", o.step) + " must be greater than 0");
  if ((to - from) / step > 100000) {
    throw BadInput("--from " + o.from + " --to " + o.to + " --step " + o.step +
                   " makes more than 100000 disparities");
  }
  const cv::Size size = parse_size(o.size);
  const cv::Mat image = read_image("--image", o.image);
  const auto rows = dsp::disparity_sweep(image, from, to, step, size);
  const std::string title = "Disparity sweep: " + fs::path(o.image).filename().string() + ", " +
                            std::to_string(size.width) + "x" + std::to_string(size.height);
  write_outputs(o.out, {"sweep.csv", "sweep.png"}, [&](const std::vector<std::string>& p) {
    dsp::write_sweep_csv(rows, p[0]);
    dsp::write_sweep_png(rows, title, p[1]);
  });
  // Largest error per method; an invalid estimate (NaN) counts as infinite.
  double worst[3] = {0, 0, 0};
  for (const auto& r : rows) {
    const double e[3] = {r.ncc_px, r.ssd1_px, r.ssd3_px};
    for (int k = 0; k < 3; ++k) {
      worst[k] = std::max(worst[k], std::isnan(e[k]) ? INFINITY : std::abs(e[k] - r.true_px));
    }
  }
  std::cout << std::fixed << std::setprecision(3) << "wrote " << o.out << "/sweep.csv and " << o.out
            << "/sweep.png: " << rows.size() << " disparities; max |error| ncc " << worst[0]
            << " px, ssd1 " << worst[1] << " px, ssd3 " << worst[2] << " px\n";
  return 0;
}

struct TimingOptions {
  std::string image, repeat = "100", size = "640x480", out;
};

int timing(const TimingOptions& o) {
  require("--image", o.image);
  require("--out", o.out);
  const int repeat = parse_int("--repeat", o.repeat, 1, 1000000);
  const cv::Size size = parse_size(o.size);
  const cv::Mat image = read_image("--image", o.image);
  const auto rows = dsp::disparity_timing(image, repeat, size);
  const std::string title = "Time per estimate: " + fs::path(o.image).filename().string() + ", " +
                            std::to_string(size.width) + "x" + std::to_string(size.height) + ", " +
                            std::to_string(repeat) + " repeats";
  write_outputs(o.out, {"timing.csv", "timing.png"}, [&](const std::vector<std::string>& p) {
    dsp::write_timing_csv(rows, p[0]);
    dsp::write_timing_png(rows, title, p[1]);
  });
  std::cout << "wrote " << o.out << "/timing.csv and " << o.out << "/timing.png:";
  for (const auto& r : rows) {
    std::cout << " " << r.method << " " << std::fixed << std::setprecision(1) << r.per_estimate_us
              << " us";
  }
  std::cout << " per estimate (both mappings included)\n";
  return 0;
}

struct AtOptions {
  std::string left, right, at, method = "ncc";
};

int at(const AtOptions& o) {
  require("--left", o.left);
  require("--right", o.right);
  require("--at", o.at);
  const auto point = parse_pair(o.at, ',');
  if (!point) throw BadInput(quoted("--at", o.at) + " is not X,Y in pixels, e.g. 320,240");
  const dsp::Method method = parse_method(o.method);
  const cv::Mat left = read_image("--left", o.left);
  const cv::Mat right = read_image("--right", o.right);
  if (left.size() != right.size()) {
    throw BadInput(quoted("--left", o.left) + " is " + std::to_string(left.cols) + "x" +
                   std::to_string(left.rows) + " but " + quoted("--right", o.right) + " is " +
                   std::to_string(right.cols) + "x" + std::to_string(right.rows));
  }
  const auto [x, y] = *point;
  if (x < 0 || y < 0 || x >= left.cols || y >= left.rows) {
    throw BadInput(quoted("--at", o.at) + " is outside the " + std::to_string(left.cols) + "x" +
                   std::to_string(left.rows) + " image");
  }
  const dsp::PointDisparity d = dsp::disparity_at(left, right, x, y, method);
  nlohmann::json j;
  j["x_px"] = x;
  j["y_px"] = y;
  j["method"] = o.method;
  j["valid"] = d.valid;
  j["disparity_px"] = d.valid ? nlohmann::json(d.disparity_px) : nlohmann::json(nullptr);
  j["confidence"] = d.valid ? d.confidence : 0.0;
  std::cout << j.dump() << "\n";
  return d.valid ? 0 : 1;  // 1: a well-formed question without an answer (textureless point)
}

// Runs one experiment and ends the parse with its exit code (CLI11 prints nothing for a
// RuntimeError), so main's dispatch needs no branch for these subcommands.
void finish(const char* name, const std::function<int()>& body) {
  int code = 0;
  try {
    code = body();
  } catch (const BadInput& e) {
    std::cerr << "fovea experiment " << name << ": " << e.what() << "\n";
    code = kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "fovea experiment " << name << ": " << e.what() << "\n";
    code = 1;
  }
  throw CLI::RuntimeError(code);
}

}  // namespace

void add_experiment_commands(CLI::App& app) {
  auto* exp = app.add_subcommand("experiment", "run the report's disparity experiments (no DDS)");
  exp->require_subcommand(1);

  const auto sweep_options = std::make_shared<SweepOptions>();
  auto* s = exp->add_subcommand(
      "disparity-sweep", "true vs estimated disparity of a photograph shifted by known amounts");
  s->add_option("--image", sweep_options->image, "photograph (left view), required");
  s->add_option("--from", sweep_options->from, "first true disparity, px (default -100)");
  s->add_option("--to", sweep_options->to, "last true disparity, px (default 100)");
  s->add_option("--step", sweep_options->step, "disparity step, px (default 1)");
  s->add_option("--size", sweep_options->size, "image size WIDTHxHEIGHT (default 640x480)");
  s->add_option("--out", sweep_options->out, "folder for sweep.csv and sweep.png, required");
  s->callback(
      [sweep_options] { finish("disparity-sweep", [&] { return sweep(*sweep_options); }); });

  const auto timing_options = std::make_shared<TimingOptions>();
  auto* t = exp->add_subcommand("disparity-timing",
                                "time per estimate of each method (both mappings included)");
  t->add_option("--image", timing_options->image, "photograph (left view), required");
  t->add_option("--repeat", timing_options->repeat, "estimates per method (default 100)");
  t->add_option("--size", timing_options->size, "image size WIDTHxHEIGHT (default 640x480)");
  t->add_option("--out", timing_options->out, "folder for timing.csv and timing.png, required");
  t->callback(
      [timing_options] { finish("disparity-timing", [&] { return timing(*timing_options); }); });

  const auto at_options = std::make_shared<AtOptions>();
  auto* a = exp->add_subcommand(
      "disparity-at", "disparity at one point of a stereo pair, as one JSON object on stdout");
  a->add_option("--left", at_options->left, "left image, required");
  a->add_option("--right", at_options->right, "right image, required");
  a->add_option("--at", at_options->at, "retina centre X,Y in left-image pixels, required");
  a->add_option("--method", at_options->method, "ncc, ssd1 or ssd3 (default ncc)");
  a->callback([at_options] { finish("disparity-at", [&] { return at(*at_options); }); });
}

}  // namespace fovea::cli
