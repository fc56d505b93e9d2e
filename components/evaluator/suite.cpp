#include "evaluator/suite.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "plot/plot.hpp"

namespace fovea::evaluator {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Unmeasured (< 0) as the worst: an infinite time or error.
double or_inf(double v) { return v >= 0 ? v : kInf; }

Statistic statistic(const std::vector<std::pair<double, int>>& values, bool higher_is_better) {
  Statistic s;
  s.count = values.size();
  if (values.empty()) return s;
  std::vector<std::pair<double, int>> v = values;
  // Best first: the median and the 95th percentile (nearest rank) are then read off in order.
  std::stable_sort(v.begin(), v.end(), [&](const auto& a, const auto& b) {
    return higher_is_better ? a.first > b.first : a.first < b.first;
  });
  const std::size_t n = v.size();
  s.median = n % 2 ? v[n / 2].first : 0.5 * (v[n / 2 - 1].first + v[n / 2].first);
  s.p95 = v[static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(n))) - 1].first;
  s.worst = v.back().first;
  s.worst_index = v.back().second;
  return s;
}

std::string fixed(double v, int decimals) {
  if (std::isinf(v)) return "none";
  std::ostringstream o;
  o << std::fixed << std::setprecision(decimals) << v;
  return o.str();
}

std::string percent(double fraction) { return fixed(100 * fraction, 1) + " %"; }

TargetCheck check(std::string measure, std::string target, double value, std::string text,
                  bool met) {
  return {std::move(measure), std::move(target), value, std::move(text), met};
}

nlohmann::json json_number(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

nlohmann::json json_statistic(const Statistic& s) {
  return {{"median", json_number(s.median)},
          {"p95", json_number(s.p95)},
          {"worst", json_number(s.worst)},
          {"worst_index", s.worst_index},
          {"count", s.count}};
}

// One panel of the scoreboard: a mark per scenario, the target lines, unmeasured or off-scale
// values as red triangles on the top (or, for a fraction, bottom) edge.
struct Series {
  std::vector<double> values;  // < 0: unmeasured; NaN: not applicable (no mark)
  cv::Scalar colour;
  int marker;  // cv::MarkerTypes
};

void draw_panel(cv::Mat& canvas, cv::Rect box, const std::string& title, const std::string& y_label,
                const std::vector<Series>& series,
                const std::vector<std::pair<double, std::string>>& lines, std::size_t count,
                bool fraction, const std::vector<std::string>& legend) {
  double y0 = 0, y1 = 0;
  for (const auto& [bound, name] : lines) y1 = std::max(y1, 1.6 * bound);
  double finite_max = 0, finite_min = 1;
  for (const Series& s : series) {
    for (double v : s.values) {
      if (v >= 0 && std::isfinite(v)) {
        finite_max = std::max(finite_max, v);
        finite_min = std::min(finite_min, v);
      }
    }
  }
  if (fraction) {
    y0 = std::min(0.8, std::floor(finite_min * 20) / 20 - 0.05);
    y1 = 1.02;
  } else {
    // Up to 5 times the largest target: beyond that a mark says only "far off".
    y1 = std::max(y1, std::min(1.1 * finite_max, 5 * (lines.empty() ? 1.0 : lines.front().first)));
    if (!(y1 > 0)) y1 = 1;
  }
  const plot::Panel p{box, -0.5, static_cast<double>(count) - 0.5, y0, y1};
  p.draw(canvas, "scenario", y_label, static_cast<int>(std::min<std::size_t>(count, 20)), 4, 0,
         y1 - y0 < 0.5 ? 2 : 1);
  for (const auto& [bound, name] : lines) {
    const cv::Point a = p.at(p.x0, bound), b = p.at(p.x1, bound);
    cv::line(canvas, a, b, cv::Scalar(60, 60, 220), 1, cv::LINE_AA);
    cv::putText(canvas, name, {b.x - 8 - 7 * static_cast<int>(name.size()), a.y - 4},
                cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(60, 60, 220), 1, cv::LINE_AA);
  }
  for (const Series& s : series) {
    for (std::size_t i = 0; i < s.values.size(); ++i) {
      const double v = s.values[i];
      if (std::isnan(v)) continue;
      const double x = static_cast<double>(i);
      if (fraction ? v < y0 : (v < 0 || v > y1)) {
        cv::drawMarker(canvas, p.at(x, fraction ? y0 : y1), cv::Scalar(0, 0, 230),
                       fraction ? cv::MARKER_TRIANGLE_DOWN : cv::MARKER_TRIANGLE_UP, 10, 2,
                       cv::LINE_AA);
        // Off the scale but measured: its value beside the mark.
        if (v >= 0 && std::isfinite(v)) {
          const cv::Point at = p.at(x, fraction ? y0 : y1);
          cv::putText(canvas, plot::number(v, fraction ? 2 : 1),
                      {at.x + 7, at.y + (fraction ? -6 : 14)}, cv::FONT_HERSHEY_SIMPLEX, 0.35,
                      cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
        }
        continue;
      }
      cv::drawMarker(canvas, p.at(x, v), s.colour, s.marker, 9, 2, cv::LINE_AA);
    }
  }
  plot::title(canvas, title, {box.x, box.y - 10});
  if (!legend.empty()) plot::legend(canvas, {box.x + 12, box.y + 8}, legend, {2, 2});
}

}  // namespace

ScenarioScore score_from_metrics(int index, const std::string& file, const std::string& description,
                                 const std::map<std::string, double>& m) {
  ScenarioScore s;
  s.index = index;
  s.file = file;
  s.description = description;
  s.ran = true;
  auto get = [&](const char* name, double& into) {
    if (const auto it = m.find(name); it != m.end() && std::isfinite(it->second)) into = it->second;
  };
  get("acquire_s", s.acquire_s);
  get("jumps", s.jumps);
  get("refixations_failed", s.refixations_failed);
  get("refixation_s_median", s.refixation_s_median);
  get("refixation_s_max", s.refixation_s_max);
  get("gaze_error_deg_rms_tracking", s.gaze_error_deg_rms_tracking);
  get("gaze_error_deg_max_tracking", s.gaze_error_deg_max_tracking);
  get("target_in_fovea_fraction_tracking", s.target_in_fovea_fraction_tracking);
  get("vergence_error_deg_rms_tracking", s.vergence_error_deg_rms_tracking);
  get("losses", s.losses);
  get("occluded_frames", s.occluded_frames);
  get("gaze_error_deg_rms", s.gaze_error_deg_rms);
  get("evaluated_frames", s.evaluated_frames);
  return s;
}

SuiteTargets targets_for(SuiteClock clock) {
  // Issue 10 section 4; the system-clock column gives no 95th percentiles (-1).
  if (clock == SuiteClock::lockstep) return {1.0, 0.95, 0.4, 0.8, 0.3, 1.0, 0.95, 0.95, 0.2};
  return {1.5, 0.95, 0.6, -1, 0.5, -1, 0.90, 0.95, 0.3};
}

SuiteSummary summarise(const std::vector<ScenarioScore>& scores, SuiteClock clock) {
  const SuiteTargets t = targets_for(clock);
  SuiteSummary s;
  s.clock = clock;
  s.scenarios = scores.size();
  std::vector<std::pair<double, int>> acquire, refix_median, refix_max, gaze, gaze_max, fovea,
      vergence;
  std::size_t acquired_in_time = 0, fovea_met = 0;
  for (const ScenarioScore& r : scores) {
    if (!r.ran) {
      s.failures.push_back(r.file + ": did not run: " + r.error);
      continue;
    }
    ++s.ran;
    s.losses += static_cast<std::size_t>(r.losses);
    acquire.emplace_back(or_inf(r.acquire_s), r.index);
    gaze.emplace_back(or_inf(r.gaze_error_deg_rms_tracking), r.index);
    gaze_max.emplace_back(or_inf(r.gaze_error_deg_max_tracking), r.index);
    fovea.emplace_back(std::max(0.0, r.target_in_fovea_fraction_tracking), r.index);
    vergence.emplace_back(or_inf(r.vergence_error_deg_rms_tracking), r.index);
    if (r.jumps > 0) {
      ++s.with_jumps;
      refix_median.emplace_back(or_inf(r.refixation_s_median), r.index);
      // A jump never re-fixated is slower than any that was.
      refix_max.emplace_back(r.refixations_failed > 0 ? kInf : or_inf(r.refixation_s_max), r.index);
    }
    acquired_in_time += r.acquire_s >= 0 && r.acquire_s <= t.acquire_s;
    fovea_met += r.target_in_fovea_fraction_tracking >= t.fovea_fraction;

    std::vector<std::string> why;
    if (r.acquire_s < 0) {
      why.push_back("never acquired");
    } else if (r.acquire_s > t.acquire_s) {
      why.push_back("acquired after " + fixed(r.acquire_s, 2) +
                    " s (target <= " + fixed(t.acquire_s, 1) + " s)");
    }
    if (r.refixations_failed > 0) {
      why.push_back(fixed(r.refixations_failed, 0) + " of " + fixed(r.jumps, 0) +
                    " jumps not re-fixated");
    }
    const double refix_bound = t.refixation_p95_s > 0 ? t.refixation_p95_s : t.refixation_median_s;
    if (r.refixation_s_max > refix_bound) {
      why.push_back("re-fixation up to " + fixed(r.refixation_s_max, 2) +
                    " s (target <= " + fixed(refix_bound, 1) + " s)");
    }
    const double gaze_bound = t.gaze_rms_p95_deg > 0 ? t.gaze_rms_p95_deg : t.gaze_rms_median_deg;
    if (r.gaze_error_deg_rms_tracking > gaze_bound) {
      why.push_back("gaze RMS " + fixed(r.gaze_error_deg_rms_tracking, 2) +
                    " deg (target <= " + fixed(gaze_bound, 1) + " deg)");
    }
    if (r.acquire_s >= 0 && r.target_in_fovea_fraction_tracking < t.fovea_fraction) {
      why.push_back("in the fovea " + percent(std::max(0.0, r.target_in_fovea_fraction_tracking)) +
                    " of tracking (target >= " + percent(t.fovea_fraction) + ")");
    }
    if (r.vergence_error_deg_rms_tracking > t.vergence_rms_median_deg) {
      why.push_back("vergence RMS " + fixed(r.vergence_error_deg_rms_tracking, 2) +
                    " deg (target median <= " + fixed(t.vergence_rms_median_deg, 1) + " deg)");
    }
    if (r.losses > 0) why.push_back(fixed(r.losses, 0) + (r.losses == 1 ? " loss" : " losses"));
    if (!why.empty()) {
      std::string line = r.file + ":";
      for (std::size_t i = 0; i < why.size(); ++i) line += (i ? "; " : " ") + why[i];
      s.failures.push_back(line);
    }
  }
  s.acquire_s = statistic(acquire, false);
  s.refixation_s_median = statistic(refix_median, false);
  s.refixation_s_max = statistic(refix_max, false);
  s.gaze_rms_tracking = statistic(gaze, false);
  s.gaze_max_tracking = statistic(gaze_max, false);
  s.fovea_fraction_tracking = statistic(fovea, true);
  s.vergence_rms_tracking = statistic(vergence, false);

  const double ran = std::max<double>(1, static_cast<double>(s.ran));
  const double acquired = static_cast<double>(acquired_in_time) / ran;
  s.checks.push_back(check("acquisition <= " + fixed(t.acquire_s, 1) + " s",
                           "in >= " + percent(t.acquire_fraction) + " of scenarios", acquired,
                           percent(acquired), s.ran > 0 && acquired >= t.acquire_fraction));
  // No jump in the suite: nothing to miss.
  const bool jumps = s.with_jumps > 0;
  s.checks.push_back(check("re-fixation after a jump, median",
                           "<= " + fixed(t.refixation_median_s, 1) + " s",
                           s.refixation_s_median.median,
                           jumps ? fixed(s.refixation_s_median.median, 3) + " s" : "no jumps",
                           !jumps || s.refixation_s_median.median <= t.refixation_median_s));
  if (t.refixation_p95_s > 0) {
    s.checks.push_back(check("re-fixation after a jump, 95th pct. (of each scenario's slowest)",
                             "<= " + fixed(t.refixation_p95_s, 1) + " s", s.refixation_s_max.p95,
                             jumps ? fixed(s.refixation_s_max.p95, 3) + " s" : "no jumps",
                             !jumps || s.refixation_s_max.p95 <= t.refixation_p95_s));
  }
  s.checks.push_back(
      check("gaze RMS (tracking), median", "<= " + fixed(t.gaze_rms_median_deg, 1) + " deg",
            s.gaze_rms_tracking.median, fixed(s.gaze_rms_tracking.median, 3) + " deg",
            s.ran > 0 && s.gaze_rms_tracking.median <= t.gaze_rms_median_deg));
  if (t.gaze_rms_p95_deg > 0) {
    s.checks.push_back(check("gaze RMS (tracking), 95th pct.",
                             "<= " + fixed(t.gaze_rms_p95_deg, 1) + " deg", s.gaze_rms_tracking.p95,
                             fixed(s.gaze_rms_tracking.p95, 3) + " deg",
                             s.ran > 0 && s.gaze_rms_tracking.p95 <= t.gaze_rms_p95_deg));
  }
  const double fovea_fraction = static_cast<double>(fovea_met) / ran;
  s.checks.push_back(check("target in the fovea >= " + percent(t.fovea_fraction) + " of tracking",
                           "in >= " + percent(t.fovea_scenarios_fraction) + " of scenarios",
                           fovea_fraction, percent(fovea_fraction),
                           s.ran > 0 && fovea_fraction >= t.fovea_scenarios_fraction));
  s.checks.push_back(
      check("vergence RMS (tracking), median", "<= " + fixed(t.vergence_rms_median_deg, 1) + " deg",
            s.vergence_rms_tracking.median, fixed(s.vergence_rms_tracking.median, 3) + " deg",
            s.ran > 0 && s.vergence_rms_tracking.median <= t.vergence_rms_median_deg));
  return s;
}

std::string format_summary(const SuiteSummary& s) {
  std::ostringstream o;
  o << "suite: " << s.ran << " of " << s.scenarios << " scenarios ran ("
    << (s.clock == SuiteClock::lockstep ? "lockstep" : "system clock") << "), " << s.with_jumps
    << " with jumps, " << s.losses << " losses\n";
  auto line = [&](const char* name, const Statistic& st, int decimals, const char* unit, bool pct) {
    auto v = [&](double x) {
      return pct ? percent(x) : std::isinf(x) ? std::string("none") : fixed(x, decimals) + unit;
    };
    o << "  " << std::left << std::setw(36) << name << "median " << std::setw(10) << v(st.median)
      << " 95th " << std::setw(10) << v(st.p95) << " worst " << v(st.worst);
    if (st.worst_index >= 0) o << " (#" << st.worst_index << ")";
    o << "\n";
  };
  line("acquire_s", s.acquire_s, 3, " s", false);
  if (s.with_jumps > 0) {
    line("refixation_s (per-scenario median)", s.refixation_s_median, 3, " s", false);
    line("refixation_s (per-scenario max)", s.refixation_s_max, 3, " s", false);
  }
  line("gaze_error_deg_rms_tracking", s.gaze_rms_tracking, 3, " deg", false);
  line("gaze_error_deg_max_tracking", s.gaze_max_tracking, 3, " deg", false);
  line("target_in_fovea_fraction_tracking", s.fovea_fraction_tracking, 3, "", true);
  line("vergence_error_deg_rms_tracking", s.vergence_rms_tracking, 3, " deg", false);
  o << "targets (issue 10, " << (s.clock == SuiteClock::lockstep ? "lockstep" : "system clock")
    << "):\n";
  for (const TargetCheck& c : s.checks) {
    o << "  " << (c.met ? "met    " : "MISSED ") << c.measure << " " << c.target << ": "
      << c.value_text << "\n";
  }
  if (!s.failures.empty()) {
    o << "scenarios missing a target (" << s.failures.size() << "):\n";
    for (const std::string& f : s.failures) o << "  " << f << "\n";
  }
  return o.str();
}

void write_scoreboard(const std::string& dir, const std::vector<ScenarioScore>& scores,
                      const SuiteSummary& s) {
  // Per-scenario reasons, by file, for the CSV's last column but one.
  auto reasons = [&](const std::string& file) {
    for (const std::string& f : s.failures) {
      if (f.rfind(file + ":", 0) == 0) return f.substr(file.size() + 2);
    }
    return std::string();
  };
  {
    const std::string path = dir + "/scoreboard.csv";
    std::ofstream csv(path);
    csv << "index,file,ran,acquire_s,jumps,refixation_s_median,refixation_s_max,refixations_failed,"
           "gaze_error_deg_rms_tracking,gaze_error_deg_max_tracking,target_in_fovea_fraction_"
           "tracking,"
           "vergence_error_deg_rms_tracking,losses,occluded_frames,gaze_error_deg_rms,evaluated_"
           "frames,"
           "missed,description\n";
    for (const ScenarioScore& r : scores) {
      csv << r.index << ',' << r.file << ',' << int(r.ran) << ',' << r.acquire_s << ',' << r.jumps
          << ',' << r.refixation_s_median << ',' << r.refixation_s_max << ','
          << r.refixations_failed << ',' << r.gaze_error_deg_rms_tracking << ','
          << r.gaze_error_deg_max_tracking << ',' << r.target_in_fovea_fraction_tracking << ','
          << r.vergence_error_deg_rms_tracking << ',' << r.losses << ',' << r.occluded_frames << ','
          << r.gaze_error_deg_rms << ',' << r.evaluated_frames << ",\"" << reasons(r.file)
          << "\",\"" << r.description << "\"\n";
    }
    if (!csv) throw std::runtime_error("cannot write '" + path + "'");
  }
  {
    nlohmann::json j;
    j["clock"] = s.clock == SuiteClock::lockstep ? "lockstep" : "realtime";
    j["scenarios"] = s.scenarios;
    j["ran"] = s.ran;
    j["with_jumps"] = s.with_jumps;
    j["losses"] = s.losses;
    j["statistics"] = {
        {"acquire_s", json_statistic(s.acquire_s)},
        {"refixation_s_median", json_statistic(s.refixation_s_median)},
        {"refixation_s_max", json_statistic(s.refixation_s_max)},
        {"gaze_error_deg_rms_tracking", json_statistic(s.gaze_rms_tracking)},
        {"gaze_error_deg_max_tracking", json_statistic(s.gaze_max_tracking)},
        {"target_in_fovea_fraction_tracking", json_statistic(s.fovea_fraction_tracking)},
        {"vergence_error_deg_rms_tracking", json_statistic(s.vergence_rms_tracking)}};
    for (const TargetCheck& c : s.checks) {
      j["checks"].push_back({{"measure", c.measure},
                             {"target", c.target},
                             {"value", json_number(c.value)},
                             {"value_text", c.value_text},
                             {"met", c.met}});
    }
    j["failures"] = s.failures;
    for (const ScenarioScore& r : scores) {
      j["rows"].push_back(
          {{"index", r.index},
           {"file", r.file},
           {"description", r.description},
           {"ran", r.ran},
           {"error", r.error},
           {"acquire_s", r.acquire_s},
           {"jumps", r.jumps},
           {"refixation_s_median", r.refixation_s_median},
           {"refixation_s_max", r.refixation_s_max},
           {"refixations_failed", r.refixations_failed},
           {"gaze_error_deg_rms_tracking", r.gaze_error_deg_rms_tracking},
           {"gaze_error_deg_max_tracking", r.gaze_error_deg_max_tracking},
           {"target_in_fovea_fraction_tracking", r.target_in_fovea_fraction_tracking},
           {"vergence_error_deg_rms_tracking", r.vergence_error_deg_rms_tracking},
           {"losses", r.losses},
           {"occluded_frames", r.occluded_frames},
           {"gaze_error_deg_rms", r.gaze_error_deg_rms},
           {"evaluated_frames", r.evaluated_frames}});
    }
    const std::string path = dir + "/scoreboard.json";
    std::ofstream out(path);
    out << std::setw(2) << j << "\n";
    if (!out) throw std::runtime_error("cannot write '" + path + "'");
  }
  {
    const SuiteTargets t = targets_for(s.clock);
    const std::size_t n = std::max<std::size_t>(1, scores.size());
    auto column = [&](auto member) {
      std::vector<double> v;
      for (const ScenarioScore& r : scores) v.push_back(r.ran ? member(r) : -1.0);
      return v;
    };
    auto when_jumps = [&](auto member) {
      return column([&](const ScenarioScore& r) {
        return r.jumps > 0 ? member(r) : std::numeric_limits<double>::quiet_NaN();
      });
    };
    const int w = 1100, panel_h = 170, gap = 80, top = 70;
    cv::Mat canvas(top + 5 * (panel_h + gap), w, CV_8UC3, cv::Scalar(255, 255, 255));
    const std::string clock = s.clock == SuiteClock::lockstep ? "lockstep" : "system clock";
    plot::title(canvas,
                "Scenario suite, " + clock + ": " + std::to_string(s.ran) + " of " +
                    std::to_string(s.scenarios) + " scenarios ran",
                {90, 30});
    cv::putText(canvas,
                "red lines: issue 10's targets; red triangles: not measured (never acquired, jump "
                "not re-fixated) or off the scale",
                {90, 56}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    auto box = [&](int k) {
      return cv::Rect(90, top + 30 + k * (panel_h + gap), w - 130, panel_h);
    };
    std::vector<std::pair<double, std::string>> gaze_lines{
        {t.gaze_rms_median_deg, "median target"}};
    if (t.gaze_rms_p95_deg > 0)
      gaze_lines.insert(gaze_lines.begin(), {t.gaze_rms_p95_deg, "95th pct. target"});
    draw_panel(canvas, box(0),
               "Gaze RMS outside 0.5 s after each jump or depth step (median " +
                   fixed(s.gaze_rms_tracking.median, 3) + " deg)",
               "deg",
               {{column([](const ScenarioScore& r) { return r.gaze_error_deg_rms_tracking; }),
                 plot::colour(0), cv::MARKER_CROSS}},
               gaze_lines, n, false, {});
    draw_panel(
        canvas, box(1),
        "Time to acquire from a non-fixated start (median " + fixed(s.acquire_s.median, 2) + " s)",
        "s",
        {{column([](const ScenarioScore& r) { return r.acquire_s; }), plot::colour(2),
          cv::MARKER_CROSS}},
        {{t.acquire_s, "target"}}, n, false, {});
    std::vector<std::pair<double, std::string>> refix_lines{
        {t.refixation_median_s, "median target"}};
    if (t.refixation_p95_s > 0)
      refix_lines.insert(refix_lines.begin(), {t.refixation_p95_s, "95th pct. target"});
    draw_panel(
        canvas, box(2),
        "Re-fixation after each jump (scenarios with jumps: " + std::to_string(s.with_jumps) + ")",
        "s",
        {{when_jumps([](const ScenarioScore& r) { return r.refixation_s_median; }), plot::colour(0),
          cv::MARKER_CROSS},
         {when_jumps([](const ScenarioScore& r) {
            return r.refixations_failed > 0 ? -1 : r.refixation_s_max;
          }),
          plot::colour(1), cv::MARKER_SQUARE}},
        refix_lines, n, false, {"per-scenario median", "slowest jump"});
    draw_panel(canvas, box(3), "Target in the fovea after acquisition, outside those transients",
               "fraction",
               {{column([](const ScenarioScore& r) { return r.target_in_fovea_fraction_tracking; }),
                 plot::colour(4), cv::MARKER_CROSS}},
               {{t.fovea_fraction, "target"}}, n, true, {});
    draw_panel(canvas, box(4),
               "Vergence RMS outside transients (median " +
                   fixed(s.vergence_rms_tracking.median, 3) + " deg)",
               "deg",
               {{column([](const ScenarioScore& r) { return r.vergence_error_deg_rms_tracking; }),
                 plot::colour(5), cv::MARKER_CROSS}},
               {{t.vergence_rms_median_deg, "median target"}}, n, false, {});
    plot::write_png(canvas, dir + "/scoreboard.png");
  }
}

}  // namespace fovea::evaluator
