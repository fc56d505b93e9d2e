// `fovea experiment ...`: the report's section 3.2 disparity experiments from the command line,
// over the pure library functions of disparity/experiments.hpp (no DDS is involved), and issue
// 10's scenario suite: `scenario-suite` writes one (hal/sim/scenario_suite.hpp), `suite-run` plays
// it through a graph, in this process with the real loader and DDS, and writes the scoreboard
// (evaluator/suite.hpp).
//
// Every option is taken as text and parsed here, so that any bad input (a missing or unreadable
// file, bad syntax, an empty range) gets one line naming the option and its value and exit code 2,
// before any file is written. Results are computed before the output folder is touched, and files
// already written are removed if a later one fails: no partial output is left.
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "disparity/experiments.hpp"
#include "evaluator/suite.hpp"
#include "fovea/graph.hpp"
#include "fovea/loader.hpp"
#include "fovea/runtime.hpp"
#include "fovea/validate.hpp"
#include "hal/sim/scenario_suite.hpp"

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

struct ScenarioSuiteOptions {
  std::string seed, count = "40", out;
  bool plain = false;
};

int scenario_suite(const ScenarioSuiteOptions& o) {
  require("--seed", o.seed);
  require("--out", o.out);
  const auto seed = parse_number<std::uint64_t>(o.seed);
  if (!seed) throw BadInput(quoted("--seed", o.seed) + " is not a non-negative integer");
  const int count = parse_int("--count", o.count, 1, 1000);
  hal::sim::SuiteOptions options;
  if (o.plain) {
    // For simulators without issue 10's scene elements: the target and background only.
    options.start_pose = false;
    options.max_distractors = 0;
    options.occluder_probability = 0;
  }
  try {
    hal::sim::write_suite(o.out, *seed, count, options);
  } catch (const std::exception& e) {
    throw BadInput(quoted("--out", o.out) + ": " + e.what());
  }
  std::cout << "wrote " << count << " scenarios (seed " << *seed << ") and " << o.out
            << "/suite.csv\n";
  return 0;
}

struct SuiteRunOptions {
  std::string suite, out, clock = "lockstep", graph = "config/sim_tracking.xml", only, domain = "0";
  std::vector<std::string> args;
  std::vector<std::string> suite_args{"start_fixated=false"};
  bool busy_core = false;
};

// A child process that keeps one core busy until killed (the system-clock column of issue 10's
// targets: "the second core busy"). It dies with its parent, should the parent be killed first.
class BusyCore {
 public:
  BusyCore() {
    pid_ = fork();
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      volatile std::uint64_t spin = 0;
      for (;;) spin = spin + 1;
    }
    if (pid_ < 0) throw std::runtime_error("--busy-core: fork failed");
  }
  ~BusyCore() {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
  BusyCore(const BusyCore&) = delete;
  BusyCore& operator=(const BusyCore&) = delete;

 private:
  pid_t pid_ = -1;
};

std::set<int> parse_only(const std::string& text,
                         const std::vector<hal::sim::SuiteEntry>& entries) {
  std::set<int> only;
  std::stringstream list(text);
  for (std::string item; std::getline(list, item, ',');) {
    const auto v = parse_number<int>(item);
    const bool listed = v && std::any_of(entries.begin(), entries.end(),
                                         [&](const auto& e) { return e.index == *v; });
    if (!listed) {
      throw BadInput(quoted("--only", text) + ": '" + item +
                     "' is not the index of a scenario in the suite (0 to " +
                     std::to_string(entries.back().index) + ")");
    }
    only.insert(*v);
  }
  return only;
}

// One scenario through the graph, to the scenario's end; the report and plots go to `dir`.
// Returns false (and says why in the score) when the graph did not start or did not end.
evaluator::ScenarioScore run_scenario(const PluginRegistry& registry, const std::string& graph_file,
                                      const std::map<std::string, std::string>& args, int domain,
                                      const std::string& dir, const hal::sim::SuiteEntry& entry,
                                      const sigset_t& signals, bool& interrupted) {
  evaluator::ScenarioScore score;
  score.index = entry.index;
  score.file = entry.file;
  score.description = entry.description;
  std::vector<Diagnostic> diagnostics;
  GraphSpec graph = read_graph(graph_file, args, diagnostics);
  std::vector<ResolvedComponent> components;
  if (diagnostics.empty()) {
    const QosCatalog qos = read_qos_catalog(graph.dds.profiles_file, diagnostics);
    components = validate_graph(graph, registry, qos, "", diagnostics);
  }
  if (!diagnostics.empty()) {
    score.error = diagnostics.front().str();
    return score;
  }
  RunOptions options;
  options.domain = domain;
  options.output_dir = dir;
  GraphRunner runner(graph, std::move(components), "", options);
  try {
    runner.start();
  } catch (const StartError& e) {
    score.error =
        e.diagnostics().empty() ? "the graph did not start" : e.diagnostics().front().str();
    return score;
  }
  // Lockstep may run slower than real time on a loaded machine: a generous bound, then give up.
  const double limit_s = std::max(120.0, 20 * entry.duration_s);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
  bool ended = false;
  while (!(ended = !runner.shutdown_requested().empty()) &&
         std::chrono::steady_clock::now() < deadline) {
    const timespec wait{0, 50'000'000};
    if (sigtimedwait(&signals, nullptr, &wait) > 0) {
      interrupted = true;
      break;
    }
  }
  runner.stop();
  const nlohmann::json report = runner.report();
  std::ofstream(dir + "/report.json") << std::setw(2) << report << "\n";
  if (!ended) {
    score.error =
        interrupted ? "interrupted" : "did not end within " + std::to_string(int(limit_s)) + " s";
    return score;
  }
  std::map<std::string, double> metrics;
  if (report.contains("metrics")) {
    for (const auto& [name, value] : report["metrics"].items()) {
      if (value.is_number()) metrics[name] = value.get<double>();
    }
  }
  return evaluator::score_from_metrics(entry.index, entry.file, entry.description, metrics);
}

std::string score_line(const evaluator::ScenarioScore& s) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(2);
  char index[16];
  std::snprintf(index, sizeof index, "%03d", s.index);
  o << index << "  ";
  if (!s.ran) {
    o << "did not run: " << s.error;
    return o.str();
  }
  auto v = [](double x, const char* unit) {
    std::ostringstream t;
    t << std::fixed << std::setprecision(2);
    if (x < 0)
      t << "none";
    else
      t << x << unit;
    return t.str();
  };
  o << "acquire " << v(s.acquire_s, " s") << ", jumps " << int(s.jumps);
  if (s.jumps > 0) {
    o << " (re-fixation median " << v(s.refixation_s_median, " s") << ", max "
      << v(s.refixation_s_max, " s") << ", failed " << int(s.refixations_failed) << ")";
  }
  o << ", gaze RMS " << v(s.gaze_error_deg_rms_tracking, " deg") << ", in fovea "
    << (s.target_in_fovea_fraction_tracking < 0
            ? std::string("none")
            : v(100 * s.target_in_fovea_fraction_tracking, " %"))
    << ", vergence RMS " << v(s.vergence_error_deg_rms_tracking, " deg") << ", losses "
    << int(s.losses) << "  [" << s.description << "]";
  return o.str();
}

int suite_run(const CommonOptions& common, const SuiteRunOptions& o) {
  require("--suite", o.suite);
  require("--out", o.out);
  if (o.clock != "lockstep" && o.clock != "realtime") {
    throw BadInput(quoted("--clock", o.clock) + " is not one of lockstep, realtime");
  }
  const int domain = parse_int("--domain", o.domain, 0, 232);
  std::map<std::string, std::string> user_args, suite_args;
  if (!parse_args(o.args, user_args)) throw BadInput("--arg: expected name=value");
  if (!parse_args(o.suite_args, suite_args)) throw BadInput("--suite-arg: expected name=value");
  std::vector<hal::sim::SuiteEntry> entries;
  try {
    entries = hal::sim::read_suite(o.suite);
  } catch (const std::exception& e) {
    throw BadInput(std::string("--suite: ") + e.what());
  }
  const std::set<int> only = o.only.empty() ? std::set<int>{} : parse_only(o.only, entries);
  std::error_code ec;
  if (!fs::is_regular_file(o.graph, ec))
    throw BadInput(quoted("--graph", o.graph) + ": no such file");
  // The args the graph declares: scenario and clock are needed, the suite's own (start_fixated)
  // are passed where the graph has them.
  std::set<std::string> declared;
  {
    std::vector<Diagnostic> diagnostics;
    for (const ArgSpec& a : read_graph(o.graph, {}, diagnostics).args) declared.insert(a.name);
  }
  for (const char* needed : {"scenario", "clock"}) {
    if (!declared.count(needed)) {
      throw BadInput(quoted("--graph", o.graph) + " declares no arg '" + needed +
                     "' (the runner sets scenario=FILE and clock=" + o.clock + ")");
    }
  }
  std::map<std::string, std::string> fixed_args;
  for (const auto& [name, value] : suite_args) {
    if (declared.count(name)) {
      fixed_args[name] = value;
    } else {
      std::cerr << "fovea experiment suite-run: note: " << o.graph << " declares no arg '" << name
                << "'; not passed\n";
    }
  }
  if (fs::exists(o.out, ec) && !fs::is_directory(o.out, ec))
    throw BadInput(quoted("--out", o.out) + " is not a folder");
  fs::create_directories(o.out, ec);
  if (!fs::is_directory(o.out, ec))
    throw BadInput(quoted("--out", o.out) + ": cannot create the folder");

  // The busy child is forked before any DDS or component thread exists. SIGINT and SIGTERM are
  // then taken by this thread only (as `fovea run` does), ending the current run in order.
  std::optional<BusyCore> busy;
  if (o.busy_core) busy.emplace();
  const sigset_t signals = block_shutdown_signals();

  PluginRegistry registry;
  load_plugins(common, registry);
  std::vector<evaluator::ScenarioScore> scores;
  bool interrupted = false;
  for (const hal::sim::SuiteEntry& e : entries) {
    if (!only.empty() && !only.count(e.index)) continue;
    char name[16];
    std::snprintf(name, sizeof name, "%03d", e.index);
    const std::string dir = (fs::path(o.out) / name).string();
    fs::create_directories(dir, ec);
    std::map<std::string, std::string> args = user_args;
    for (const auto& [k, v] : fixed_args) args.emplace(k, v);  // the user's --arg wins
    args["scenario"] = fs::absolute(fs::path(o.suite) / e.file).string();
    args["clock"] = o.clock;
    scores.push_back(run_scenario(registry, o.graph, args, domain, dir, e, signals, interrupted));
    std::cout << score_line(scores.back()) << std::endl;
    if (interrupted) break;
  }
  busy.reset();
  const evaluator::SuiteSummary summary =
      evaluator::summarise(scores, o.clock == "lockstep" ? evaluator::SuiteClock::lockstep
                                                         : evaluator::SuiteClock::realtime);
  evaluator::write_scoreboard(o.out, scores, summary);
  std::cout << evaluator::format_summary(summary) << "wrote " << o.out
            << "/scoreboard.csv, .json and .png\n";
  // Targets missed are results; a run that did not start or end is an error.
  return summary.ran == scores.size() && !interrupted ? 0 : 1;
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

void add_experiment_commands(CLI::App& app, const CommonOptions& common) {
  auto* exp = app.add_subcommand(
      "experiment", "the report's disparity experiments (no DDS); issue 10's scenario suite");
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
  const auto suite_options = std::make_shared<ScenarioSuiteOptions>();
  auto* g = exp->add_subcommand(
      "scenario-suite", "write a suite of randomised scenarios (issue 10): NNN.xml and suite.csv");
  g->add_option("--seed", suite_options->seed, "the suite's seed, required");
  g->add_option("--count", suite_options->count, "scenarios, 1 to 1000 (default 40)");
  g->add_option("--out", suite_options->out, "folder for the scenarios and suite.csv, required");
  g->add_flag("--plain", suite_options->plain,
              "target and background only: no <head> start pose, distractors or occluder");
  g->callback([suite_options] {
    finish("scenario-suite", [&] { return scenario_suite(*suite_options); });
  });

  const auto run_options = std::make_shared<SuiteRunOptions>();
  auto* r = exp->add_subcommand(
      "suite-run", "play a scenario suite through a graph (real loader and DDS) and score it");
  r->add_option("--suite", run_options->suite, "folder written by scenario-suite, required");
  r->add_option("--out", run_options->out,
                "folder for NNN/ (report, plots) and the scoreboard, required");
  r->add_option("--clock", run_options->clock, "lockstep or realtime (default lockstep)");
  r->add_option("--graph", run_options->graph, "graph file (default config/sim_tracking.xml)");
  r->add_option("--arg", run_options->args, "name=value for the graph (repeatable)");
  r->add_option(
      "--suite-arg", run_options->suite_args,
      "name=value the runner passes where the graph declares it (default start_fixated=false)");
  r->add_option("--only", run_options->only, "comma-separated scenario indices");
  r->add_flag("--busy-core", run_options->busy_core, "keep one core busy during the runs");
  r->add_option("--domain", run_options->domain, "DDS domain (default 0)");
  r->callback([run_options, &common] { finish("suite-run", [&] { return suite_run(common, *run_options); }); });
}

}  // namespace fovea::cli
