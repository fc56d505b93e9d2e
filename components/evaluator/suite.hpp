#pragma once
// The scoreboard of a scenario suite (issue 10 section 4): per-scenario metrics from the
// evaluator, the suite's median, 95th percentile and worst, checks against the targets
// (lockstep or system-clock column) and, per scenario, which targets it missed and why.
// Pure: the runner (`fovea experiment suite-run`) fills the rows from its run reports.

#include <map>
#include <string>
#include <vector>

namespace fovea::evaluator {

/// One scenario's run. Times and angles as the evaluator's Metrics; kNever (-1) where the
/// evaluator measured nothing (never acquired, no jump re-fixated).
struct ScenarioScore {
  int index = 0;
  std::string file, description;
  bool ran = false;  ///< false: the run did not start or did not finish (`error` says why)
  std::string error;
  double acquire_s = -1;
  double jumps = 0, refixations_failed = 0;
  double refixation_s_median = -1, refixation_s_max = -1;
  double gaze_error_deg_rms_tracking = -1, gaze_error_deg_max_tracking = -1;
  double target_in_fovea_fraction_tracking = -1;
  double vergence_error_deg_rms_tracking = -1;
  double losses = 0, occluded_frames = 0;
  double gaze_error_deg_rms = -1;  ///< the whole run, transients included
  double evaluated_frames = 0;
};

/// A row from a run report's "metrics" (the evaluator's names); a missing metric stays unmeasured.
ScenarioScore score_from_metrics(int index, const std::string& file, const std::string& description,
                                 const std::map<std::string, double>& metrics);

enum class SuiteClock { lockstep, realtime };

/// Median, 95th percentile (nearest rank) and worst of one measure over the scenarios. An
/// unmeasured value counts as the worst possible (infinite time or error, zero fraction).
struct Statistic {
  double median = 0, p95 = 0, worst = 0;
  int worst_index = -1;  ///< the scenario with the worst value
  std::size_t count = 0;
};

/// One line of issue 10's targets table.
struct TargetCheck {
  std::string measure;  ///< e.g. "acquisition <= 1.0 s"
  std::string target;   ///< e.g. "in >= 95 % of scenarios"
  double value = 0;     ///< what the suite achieved, in the target's terms
  std::string value_text;
  bool met = false;
};

/// The bounds of issue 10's targets table for one clock.
struct SuiteTargets {
  double acquire_s, acquire_fraction;
  double refixation_median_s, refixation_p95_s;  ///< p95 < 0: not a target on this clock
  double gaze_rms_median_deg, gaze_rms_p95_deg;
  double fovea_fraction, fovea_scenarios_fraction;
  double vergence_rms_median_deg;
};
SuiteTargets targets_for(SuiteClock clock);

struct SuiteSummary {
  SuiteClock clock = SuiteClock::lockstep;
  std::size_t scenarios = 0, ran = 0, with_jumps = 0, losses = 0;
  Statistic acquire_s, refixation_s_median, refixation_s_max, gaze_rms_tracking, gaze_max_tracking,
      fovea_fraction_tracking, vergence_rms_tracking;
  std::vector<TargetCheck> checks;
  /// Per scenario, the targets it missed and why ("012.xml: never acquired; ...").
  std::vector<std::string> failures;
};

SuiteSummary summarise(const std::vector<ScenarioScore>& scores, SuiteClock clock);
/// The summary as the runner prints it: the statistics, each check, the failures.
std::string format_summary(const SuiteSummary& summary);

/// scoreboard.csv (one row per scenario), scoreboard.json (rows, statistics, checks, failures) and
/// scoreboard.png (per-scenario marks of each measure with its target line) in `dir`. Throws
/// std::runtime_error naming a file it cannot write.
void write_scoreboard(const std::string& dir, const std::vector<ScenarioScore>& scores,
                      const SuiteSummary& summary);

}  // namespace fovea::evaluator
