// fovea experiment soak: a graph under `fovea launch` for many minutes on the system clock, watched
// from outside (issue 12 §7): every process's resident memory each second, the components' drop
// counters, and the loop's gaze error from joint states against ground truth, per minute.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <regex>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "fovea/observe.hpp"
#include "plot/plot.hpp"

namespace fovea::cli {
namespace {

namespace fs = std::filesystem;
using Steady = std::chrono::steady_clock;

struct SoakOptions {
  std::string graph = "config/sim_tracking.xml";
  std::vector<std::string> args;
  double minutes = 10;
  std::string out;
  int domain = 91;
  double fovea_radius_deg = 2.0;
};

std::string slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The latest pid of every process in launch's console ("process 'P' started (pid N)"), and how
// many times each was started.
std::map<std::string, std::pair<int, int>> children(const std::string& console) {
  std::map<std::string, std::pair<int, int>> out;
  static const std::regex started("process '([^']+)' started \\(pid ([0-9]+)\\)");
  for (std::sregex_iterator it(console.begin(), console.end(), started), end; it != end; ++it) {
    auto& e = out[(*it)[1]];
    e.first = std::stoi((*it)[2]);
    ++e.second;
  }
  return out;
}

// VmRSS of a process in MB, or NaN when it is gone.
double rss_mb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  }
  return std::nan("");
}

// Least-squares slope of y over x (per unit of x); NaN with fewer than two points.
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (std::isnan(y[i])) continue;
    n += 1;
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  const double d = n * sxx - sx * sx;
  return n < 2 || d == 0 ? std::nan("") : (n * sxy - sx * sy) / d;
}

// Growth of y from each whole minute of t_min to the next, after the first minute: a leak grows in
// every minute, a pool that fills once in one. NaN samples are skipped.
std::vector<double> minute_growth(const std::vector<double>& t_min, const std::vector<double>& y) {
  std::vector<double> at_minute;  // y at the last sample of each whole minute from minute 1 on
  int minute = 1;
  double last = std::nan("");
  for (std::size_t i = 0; i < y.size(); ++i) {
    while (t_min[i] > minute) {
      if (!std::isnan(last)) at_minute.push_back(last);
      ++minute;
    }
    if (!std::isnan(y[i])) last = y[i];
  }
  if (!std::isnan(last) && t_min.back() >= minute - 1e-9) at_minute.push_back(last);
  std::vector<double> growth;
  for (std::size_t m = 1; m < at_minute.size(); ++m)
    growth.push_back(at_minute[m] - at_minute[m - 1]);
  return growth;
}

// Gaze error samples: joint states matched with the ground truth of the same frame (one stamp).
class LoopMeter {
 public:
  LoopMeter(observe::Observer& observer, Steady::time_point t0) : t0_(t0) {
    joint_type_ = observe::describe_fovea_type("fovea::msg::JointState");
    truth_type_ = observe::describe_fovea_type("fovea::msg::HeadGroundTruth");
    status_type_ = observe::describe_fovea_type("fovea::msg::ComponentStatus");
    // Reliable and deep: the meter must not lose what it counts.
    observe::ReaderOptions keep;
    keep.reliable = true;
    keep.depth = 256;
    joints_ = observer.subscribe("fovea/head/joint_state", "fovea::msg::JointState", keep,
                                 [this](const observe::Sample& s) { on_joint(s); });
    truth_ = observer.subscribe("fovea/sim/ground_truth", "fovea::msg::HeadGroundTruth", keep,
                                [this](const observe::Sample& s) { on_truth(s); });
    status_ = observer.subscribe("fovea/status", "fovea::msg::ComponentStatus", keep,
                                 [this](const observe::Sample& s) { on_status(s); });
  }

  struct Error {
    double t_s;
    double deg;
  };
  struct Status {
    std::string process;
    std::uint64_t received = 0, published = 0, dropped = 0, skipped = 0, errors = 0;
  };

  std::vector<Error> errors() const {
    std::lock_guard lock(mutex_);
    return errors_;
  }
  std::size_t frames() const {
    std::lock_guard lock(mutex_);
    return frames_;
  }
  std::map<std::string, Status> status() const {
    std::lock_guard lock(mutex_);
    return status_by_component_;
  }

 private:
  double now_s() const { return std::chrono::duration<double>(Steady::now() - t0_).count(); }

  void on_joint(const observe::Sample& s) {
    const auto j = joint_type_->to_json(s.cdr);
    std::lock_guard lock(mutex_);
    const std::int64_t stamp = j["hdr"]["stamp_ns"].get<std::int64_t>();
    joints_by_stamp_[stamp] = {j["pan_deg"].get<double>(), j["tilt_deg"].get<double>()};
    match(stamp);
    trim(joints_by_stamp_);
  }
  void on_truth(const observe::Sample& s) {
    const auto j = truth_type_->to_json(s.cdr);
    std::lock_guard lock(mutex_);
    ++frames_;
    const std::int64_t stamp = j["hdr"]["stamp_ns"].get<std::int64_t>();
    truth_by_stamp_[stamp] = {j["fixation_pan_deg"].get<double>(),
                              j["fixation_tilt_deg"].get<double>()};
    match(stamp);
    trim(truth_by_stamp_);
  }
  void on_status(const observe::Sample& s) {
    const auto j = status_type_->to_json(s.cdr);
    std::lock_guard lock(mutex_);
    Status& st = status_by_component_[j["component_name"].get<std::string>()];
    st.process = j["process_name"].get<std::string>();
    st.received = j["received"].get<std::uint64_t>();
    st.published = j["published"].get<std::uint64_t>();
    st.dropped = j["dropped"].get<std::uint64_t>();
    st.skipped = j["skipped"].get<std::uint64_t>();
    st.errors = j["errors"].get<std::uint64_t>();
  }

  void match(std::int64_t stamp) {
    const auto j = joints_by_stamp_.find(stamp);
    const auto t = truth_by_stamp_.find(stamp);
    if (j == joints_by_stamp_.end() || t == truth_by_stamp_.end()) return;
    errors_.push_back({now_s(), std::hypot(j->second.first - t->second.first,
                                           j->second.second - t->second.second)});
    joints_by_stamp_.erase(j);
    truth_by_stamp_.erase(t);
  }
  // Joint states come at every servo tick, ground truth once a frame: keep the recent ones only.
  static void trim(std::map<std::int64_t, std::pair<double, double>>& m) {
    while (m.size() > 4096) m.erase(m.begin());
  }

  Steady::time_point t0_;
  std::shared_ptr<const observe::TypeDescription> joint_type_, truth_type_, status_type_;
  mutable std::mutex mutex_;
  std::map<std::int64_t, std::pair<double, double>> joints_by_stamp_, truth_by_stamp_;
  std::vector<Error> errors_;
  std::size_t frames_ = 0;
  std::map<std::string, Status> status_by_component_;
  std::unique_ptr<observe::RawReader> joints_, truth_, status_;
};

struct MinuteRow {
  int minute = 0;
  std::size_t matched = 0;
  double rms_deg = 0, p95_deg = 0, in_fovea = 0;
};

std::vector<MinuteRow> per_minute(const std::vector<LoopMeter::Error>& errors, double radius_deg,
                                  int minutes) {
  std::vector<MinuteRow> rows;
  for (int m = 0; m < minutes; ++m) {
    std::vector<double> e;
    for (const auto& x : errors) {
      if (x.t_s >= 60.0 * m && x.t_s < 60.0 * (m + 1)) e.push_back(x.deg);
    }
    MinuteRow r;
    r.minute = m + 1;
    r.matched = e.size();
    if (!e.empty()) {
      double sq = 0, in = 0;
      for (double v : e) {
        sq += v * v;
        in += v < radius_deg ? 1 : 0;
      }
      r.rms_deg = std::sqrt(sq / static_cast<double>(e.size()));
      r.in_fovea = in / static_cast<double>(e.size());
      std::sort(e.begin(), e.end());
      r.p95_deg =
          e[std::min(e.size() - 1, static_cast<std::size_t>(0.95 * static_cast<double>(e.size())))];
    }
    rows.push_back(r);
  }
  return rows;
}

void plot(const fs::path& png, const std::vector<double>& t_min,
          const std::map<std::string, std::vector<double>>& rss,
          const std::vector<LoopMeter::Error>& errors, double minutes) {
  cv::Mat canvas(720, 1000, CV_8UC3, cv::Scalar(255, 255, 255));
  plot::title(canvas, "fovea soak: resident memory per process, and gaze error (10 s RMS)",
              {60, 30});
  std::vector<const std::vector<double>*> series;
  for (const auto& [name, v] : rss) series.push_back(&v);
  auto [lo, hi] = plot::range_of(series, 0.1);
  plot::Panel top{cv::Rect(90, 60, 860, 270), 0, minutes, lo, hi};
  top.draw(canvas, "time (min)", "RSS (MB)", 10, 5, 0, 1);
  std::vector<std::string> names;
  std::size_t i = 0;
  for (const auto& [name, v] : rss) {
    top.line(canvas, t_min, v, plot::colour(i++), 2);
    names.push_back(name);
  }
  plot::legend(canvas, {800, 75}, names);

  std::vector<double> bx, by;
  for (double b = 0; b < minutes * 60; b += 10) {
    double sq = 0;
    int n = 0;
    for (const auto& e : errors) {
      if (e.t_s >= b && e.t_s < b + 10) {
        sq += e.deg * e.deg;
        ++n;
      }
    }
    bx.push_back((b + 5) / 60.0);
    by.push_back(n > 0 ? std::sqrt(sq / n) : std::nan(""));
  }
  auto [elo, ehi] = plot::range_of({&by}, 0.1);
  plot::Panel bottom{cv::Rect(90, 400, 860, 270), 0, minutes, std::min(0.0, elo),
                     std::max(ehi, 0.5)};
  bottom.draw(canvas, "time (min)", "gaze error RMS (deg)", 10, 5, 0, 2);
  bottom.line(canvas, bx, by, plot::colour(0), 2);
  plot::write_png(canvas, png.string());
}

int soak(const CommonOptions& common, const SoakOptions& o) {
  if (o.out.empty()) {
    std::cerr << "fovea experiment soak: --out is required (a folder for soak.csv, minutes.csv, "
                 "soak.png and the logs)\n";
    return 2;
  }
  const fs::path out(o.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) {
    std::cerr << "fovea experiment soak: --out '" << o.out << "': " << ec.message() << "\n";
    return 2;
  }
  // The graph runs under fovea launch, as a user would run it; the system clock, and no simulated
  // camera drops, so that every drop counted is the system's own.
  std::vector<std::string> argv{fs::read_symlink("/proc/self/exe").string(),
                                "launch",
                                o.graph,
                                "--domain",
                                std::to_string(o.domain),
                                "--log-dir",
                                (out / "logs").string(),
                                "--arg",
                                "clock=realtime",
                                "--arg",
                                "camera_drop_rate=0"};
  for (const auto& a : o.args) {
    argv.push_back("--arg");
    argv.push_back(a);
  }
  for (const auto& d : common.plugin_dirs) {
    argv.push_back("--plugin-path");
    argv.push_back(d);
  }
  const fs::path console = out / "launch.txt";
  std::cout << "soak: " << o.minutes << " min of";
  for (std::size_t i = 1; i < argv.size(); ++i) std::cout << " " << argv[i];
  std::cout << "\n";
  const pid_t launch = fork();
  if (launch == 0) {
    const int fd = open(console.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    std::vector<char*> cargv;
    for (auto& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  auto launch_ended = [&](int& status) { return waitpid(launch, &status, WNOHANG) == launch; };
  int status = 0;
  const auto ready_until = Steady::now() + std::chrono::seconds(120);
  while (slurp(console).find("processes are ready") == std::string::npos) {
    if (launch_ended(status) || Steady::now() > ready_until) {
      std::cerr << "soak: the graph did not start; launch's output (" << console.string() << "):\n"
                << slurp(console);
      if (Steady::now() > ready_until) kill(launch, SIGINT), waitpid(launch, &status, 0);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const auto t0 = Steady::now();
  observe::ObserverOptions observer_options;
  observer_options.domain = o.domain;
  observer_options.name = "fovea/soak";
  observe::Observer observer(observer_options);
  LoopMeter meter(observer, t0);

  std::ofstream csv(out / "soak.csv");
  csv << "t_s,process,pid,rss_mb\n";
  std::vector<double> t_min;
  std::map<std::string, std::vector<double>> rss;  // per process, one per second
  std::map<std::string, double> rss_first;
  const int seconds = static_cast<int>(std::lround(o.minutes * 60));
  bool ended = false;
  for (int s = 0; s <= seconds; ++s) {
    std::this_thread::sleep_until(t0 + std::chrono::seconds(s));
    if (launch_ended(status)) {
      ended = true;
      break;
    }
    const auto kids = children(slurp(console));
    t_min.push_back(s / 60.0);
    for (const auto& [name, info] : kids) {
      const double mb = rss_mb(info.first);
      auto& v = rss[name];
      v.resize(t_min.size() - 1, std::nan(""));
      v.push_back(mb);
      csv << s << "," << name << "," << info.first << "," << std::fixed << std::setprecision(2)
          << mb << "\n";
    }
    if (s % 60 == 0 && s > 0)
      std::cout << "soak: " << s / 60 << " of " << o.minutes << " min\n" << std::flush;
  }
  for (auto& [name, v] : rss) v.resize(t_min.size(), std::nan(""));
  const auto errors = meter.errors();
  const auto statuses = meter.status();
  const std::size_t frames = meter.frames();
  if (!ended) {
    kill(launch, SIGINT);
    waitpid(launch, &status, 0);
  }
  const std::string launch_out = slurp(console);
  const auto kids = children(launch_out);

  // Summary.
  const int minutes = static_cast<int>(std::ceil(static_cast<double>(t_min.size() - 1) / 60.0));
  std::cout << std::fixed << std::setprecision(2);
  std::cout << "\nsoak: " << (t_min.empty() ? 0 : t_min.back()) << " min on the system clock"
            << (ended ? " (launch ended early: see " + console.string() + ")" : "") << "\n";
  std::cout << "memory (VmRSS, MB; slope by least squares after the first minute; minutes that "
               "grew by more than 0.05 MB, and the median growth per minute, after the first):\n";
  for (const auto& [name, v] : rss) {
    std::vector<double> x, y;
    double first = std::nan(""), last = std::nan(""), max = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (std::isnan(v[i])) continue;
      if (std::isnan(first)) first = v[i];
      last = v[i];
      max = std::max(max, v[i]);
      if (t_min[i] >= 1.0 || t_min.back() < 2.0) {
        x.push_back(t_min[i]);
        y.push_back(v[i]);
      }
    }
    std::cout << "  " << std::left << std::setw(8) << name << std::right << " start "
              << std::setw(7) << first << "  end " << std::setw(7) << last << "  max "
              << std::setw(7) << max << "  slope " << std::setw(6) << slope(x, y) << " MB/min";
    std::vector<double> growth = minute_growth(t_min, v);
    if (!growth.empty()) {
      const auto grew =
          std::count_if(growth.begin(), growth.end(), [](double g) { return g > 0.05; });
      std::nth_element(growth.begin(), growth.begin() + growth.size() / 2, growth.end());
      std::cout << "  grew in " << grew << " of " << growth.size() << " min, median "
                << growth[growth.size() / 2] << " MB/min";
    }
    std::cout << "  started " << kids.at(name).second << "x\n";
  }
  std::uint64_t dropped = 0, skipped = 0;
  std::cout << "components (final status: received, published, dropped, of them skipped, "
               "errors):\n";
  for (const auto& [name, st] : statuses) {
    dropped += st.dropped;
    skipped += st.skipped;
    std::cout << "  " << std::left << std::setw(10) << name << std::setw(8) << st.process
              << std::right << std::setw(9) << st.received << std::setw(9) << st.published
              << std::setw(7) << st.dropped << std::setw(7) << st.skipped << std::setw(7)
              << st.errors << "\n";
  }
  // Skipped: an older sample a newest-only read passed over for a newer one (the evaluator's
  // blended images read the stereo stream that way by design; a vision component under load
  // would too). The rest were lost: in transit, overwritten while held, or failed writes.
  std::cout << "dropped (sum of the components' counters): " << dropped << ": skipped by "
            << "newest-only reads " << skipped << ", lost " << dropped - skipped << "\n";
  std::cout << "frames (ground truth samples seen): " << frames << " in " << t_min.back() * 60
            << " s = " << frames / std::max(1.0, t_min.back() * 60) << " Hz\n";
  const auto rows = per_minute(errors, o.fovea_radius_deg, minutes);
  std::ofstream mcsv(out / "minutes.csv");
  mcsv << "minute,matched_frames,gaze_error_rms_deg,gaze_error_p95_deg,in_fovea_fraction\n";
  std::cout
      << "loop per minute (gaze error: |joint pan, tilt - ground truth's fixating pan, tilt|):\n"
      << "  minute  frames  rms_deg  p95_deg  in_fovea(<" << o.fovea_radius_deg << " deg)\n";
  for (const auto& r : rows) {
    mcsv << r.minute << "," << r.matched << "," << r.rms_deg << "," << r.p95_deg << ","
         << r.in_fovea << "\n";
    std::cout << "  " << std::setw(6) << r.minute << std::setw(8) << r.matched << std::setw(9)
              << r.rms_deg << std::setw(9) << r.p95_deg << std::setw(10) << r.in_fovea << "\n";
  }
  // A minute without frames is a failed soak, whatever its memory says (a scenario that ended, a
  // head that stopped).
  std::vector<int> idle;
  for (const auto& r : rows) {
    if (r.matched == 0) idle.push_back(r.minute);
  }
  if (!idle.empty()) {
    std::cout << "soak: FAILED: no frames in " << idle.size() << " of " << rows.size()
              << " minutes (from minute " << idle.front()
              << "): the head stopped producing them (a scenario shorter than the soak? bench/soak "
                 "plays tests/scenarios/endless_circle.xml, which has no end)\n";
  }
  plot(out / "soak.png", t_min, rss, errors, std::max(1.0, t_min.back()));
  std::cout << "wrote " << (out / "soak.csv").string() << ", " << (out / "minutes.csv").string()
            << ", " << (out / "soak.png").string() << "; launch's console in " << console.string()
            << "\n";
  return ended || !idle.empty() ? 1 : 0;
}

}  // namespace

void add_soak_command(CLI::App& experiment, const CommonOptions& common) {
  const auto o = std::make_shared<SoakOptions>();
  auto* s = experiment.add_subcommand(
      "soak",
      "run a graph under fovea launch for minutes (system clock): memory, drops, loop metrics");
  s->add_option("--graph", o->graph, "graph file (default config/sim_tracking.xml)");
  s->add_option("--arg", o->args,
                "name=value for the graph (repeatable; clock=realtime camera_drop_rate=0 are set)");
  s->add_option("--minutes", o->minutes, "how long (default 10)")->check(CLI::PositiveNumber);
  s->add_option("--out", o->out,
                "folder for soak.csv, minutes.csv, soak.png and the logs, required");
  s->add_option("--domain", o->domain, "DDS domain (default 91)")->check(CLI::Range(0, 232));
  s->callback([o, &common] { throw CLI::RuntimeError(soak(common, *o)); });
}

}  // namespace fovea::cli
