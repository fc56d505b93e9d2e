// The suite's scoreboard on synthetic rows: statistics, checks against issue 10's targets, the
// failures and why, and the files.
#include "evaluator/suite.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

namespace fovea::evaluator {
namespace {

// A scenario that meets every lockstep target.
ScenarioScore good(int index) {
  ScenarioScore s;
  s.index = index;
  s.file = "0" + std::to_string(10 + index) + ".xml";
  s.ran = true;
  s.acquire_s = 0.5;
  s.jumps = 1;
  s.refixation_s_median = s.refixation_s_max = 0.3;
  s.gaze_error_deg_rms_tracking = 0.2;
  s.gaze_error_deg_max_tracking = 0.9;
  s.target_in_fovea_fraction_tracking = 0.99;
  s.vergence_error_deg_rms_tracking = 0.1;
  s.evaluated_frames = 240;
  return s;
}

bool all_met(const SuiteSummary& s) {
  for (const TargetCheck& c : s.checks) {
    if (!c.met) return false;
  }
  return true;
}

TEST(Suite, MedianPercentileAndWorst) {
  std::vector<ScenarioScore> rows;
  for (int i = 0; i < 20; ++i) {
    rows.push_back(good(i));
    rows.back().gaze_error_deg_rms_tracking = 0.1 * i;
    rows.back().target_in_fovea_fraction_tracking = 1.0 - 0.01 * i;
  }
  const SuiteSummary s = summarise(rows, SuiteClock::lockstep);
  EXPECT_NEAR(s.gaze_rms_tracking.median, 0.95, 1e-12);
  EXPECT_NEAR(s.gaze_rms_tracking.p95, 1.8, 1e-12);  // nearest rank: the 19th of 20
  EXPECT_NEAR(s.gaze_rms_tracking.worst, 1.9, 1e-12);
  EXPECT_EQ(s.gaze_rms_tracking.worst_index, 19);
  // A fraction: higher is better, its "95th percentile" is the value 95 % of scenarios reach.
  EXPECT_NEAR(s.fovea_fraction_tracking.median, 0.905, 1e-12);
  EXPECT_NEAR(s.fovea_fraction_tracking.p95, 0.82, 1e-12);
  EXPECT_NEAR(s.fovea_fraction_tracking.worst, 0.81, 1e-12);
}

TEST(Suite, AGoodSuiteMeetsEveryTarget) {
  std::vector<ScenarioScore> rows;
  for (int i = 0; i < 40; ++i) rows.push_back(good(i));
  const SuiteSummary s = summarise(rows, SuiteClock::lockstep);
  EXPECT_EQ(s.ran, 40u);
  EXPECT_EQ(s.checks.size(), 7u);
  EXPECT_TRUE(all_met(s)) << format_summary(s);
  EXPECT_TRUE(s.failures.empty());
  // The system-clock column has no 95th percentiles.
  EXPECT_EQ(summarise(rows, SuiteClock::realtime).checks.size(), 5u);
}

TEST(Suite, FailuresSayWhichTargetAndWhy) {
  std::vector<ScenarioScore> rows;
  for (int i = 0; i < 10; ++i) rows.push_back(good(i));
  rows[2].acquire_s = -1;  // never acquired: tracking unmeasured
  rows[2].gaze_error_deg_rms_tracking = rows[2].target_in_fovea_fraction_tracking = -1;
  rows[2].vergence_error_deg_rms_tracking = -1;
  rows[4].jumps = 2;
  rows[4].refixations_failed = 1;
  rows[4].losses = 1;
  rows[5].gaze_error_deg_rms_tracking = 1.4;
  rows[6].ran = false;
  rows[6].error = "graph did not start";
  const SuiteSummary s = summarise(rows, SuiteClock::lockstep);
  EXPECT_EQ(s.ran, 9u);
  EXPECT_EQ(s.losses, 1u);
  EXPECT_TRUE(std::isinf(s.acquire_s.worst));
  EXPECT_EQ(s.acquire_s.worst_index, 2);
  EXPECT_TRUE(std::isinf(s.refixation_s_max.worst));  // a failed re-fixation is the slowest
  EXPECT_EQ(s.refixation_s_max.worst_index, 4);
  ASSERT_EQ(s.failures.size(), 4u) << format_summary(s);
  EXPECT_EQ(s.failures[0], "012.xml: never acquired");
  EXPECT_EQ(s.failures[1], "014.xml: 1 of 2 jumps not re-fixated; 1 loss");
  EXPECT_EQ(s.failures[2], "015.xml: gaze RMS 1.40 deg (target <= 1.0 deg)");
  EXPECT_EQ(s.failures[3], "016.xml: did not run: graph did not start");
  // 8 of 9 acquired within 1 s: below 95 %.
  EXPECT_FALSE(s.checks[0].met);
  EXPECT_NEAR(s.checks[0].value, 8.0 / 9, 1e-12);
  EXPECT_NE(format_summary(s).find("MISSED acquisition <= 1.0 s"), std::string::npos);
}

TEST(Suite, RowsFromRunReportMetrics) {
  const ScenarioScore r = score_from_metrics(
      3, "003.xml", "no jumps",
      {{"acquire_s", 0.7}, {"jumps", 0}, {"gaze_error_deg_rms_tracking", 0.25}, {"losses", 2}});
  EXPECT_TRUE(r.ran);
  EXPECT_EQ(r.index, 3);
  EXPECT_DOUBLE_EQ(r.acquire_s, 0.7);
  EXPECT_DOUBLE_EQ(r.gaze_error_deg_rms_tracking, 0.25);
  EXPECT_DOUBLE_EQ(r.losses, 2);
  EXPECT_DOUBLE_EQ(r.vergence_error_deg_rms_tracking, -1);  // not in the report: unmeasured
}

TEST(Suite, WritesCsvJsonAndPng) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / "fovea-scoreboard-test").string();
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::vector<ScenarioScore> rows;
  for (int i = 0; i < 12; ++i) {
    rows.push_back(good(i));
    rows.back().gaze_error_deg_rms_tracking = 0.05 * (i + 1);
  }
  rows[3].acquire_s = -1;
  rows[7].jumps = 0;
  const SuiteSummary s = summarise(rows, SuiteClock::lockstep);
  write_scoreboard(dir, rows, s);
  std::ifstream csv(dir + "/scoreboard.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 13);
  std::ifstream in(dir + "/scoreboard.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["rows"].size(), 12u);
  EXPECT_EQ(j["checks"].size(), 7u);
  EXPECT_EQ(j["failures"].size(), 1u);
  EXPECT_TRUE(j["statistics"]["acquire_s"]["worst"].is_null());  // never acquired: infinite
  const cv::Mat png = cv::imread(dir + "/scoreboard.png");
  EXPECT_EQ(png.cols, 1100);
  EXPECT_GT(png.rows, 1000);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fovea::evaluator
