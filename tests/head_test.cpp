// The head plug-ins (sim_head, real_head) through the real loader and real DDS.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "fovea/runtime.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

class Head : public ::testing::Test {
 protected:
  void SetUp() override { test::load_plugins(registry_); }

  std::vector<ResolvedComponent> resolve(const std::string& file,
                                         const std::map<std::string, std::string>& args,
                                         GraphSpec& graph, std::vector<Diagnostic>& diagnostics) {
    graph = read_graph(file, args, diagnostics);
    if (!diagnostics.empty()) return {};
    return validate_graph(graph, registry_, {}, "", diagnostics);
  }

  // Runs until a component asks the run to end (or `limit`); returns the report.
  nlohmann::json run(const std::string& file, const std::map<std::string, std::string>& args,
                     int domain, std::chrono::milliseconds limit, double* wall_s = nullptr,
                     const std::string& output_dir = "") {
    GraphSpec graph;
    std::vector<Diagnostic> diagnostics;
    auto rc = resolve(file, args, graph, diagnostics);
    for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
    test::TempDir out;
    RunOptions o;
    o.domain = domain;
    o.output_dir = output_dir.empty() ? out.path() : output_dir;
    GraphRunner runner(graph, rc, "", o);
    const auto t0 = std::chrono::steady_clock::now();
    runner.start();
    while (runner.shutdown_requested().empty() && std::chrono::steady_clock::now() - t0 < limit) {
      std::this_thread::sleep_for(20ms);
    }
    if (wall_s)
      *wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    runner.stop();
    return runner.report();
  }

  PluginRegistry registry_;
};

TEST_F(Head, LockstepRunsAScenarioFasterThanRealTimeAndRepeatsExactly) {
  const std::string graph = test::graphs_dir() + "/sim_head_lockstep.xml";
  double wall_s = 0;
  const auto a = run(graph, {}, 51, 60s, &wall_s);
  // static.xml lasts 5 s at 30 Hz: exposures at t = 0, 1/30, ..., 5 s; the camera's defaults
  // (40 ms, 5 ms jitter, 1 % dropped) deliver all but the dropped ones, each answered.
  const auto& m = a["metrics"];
  EXPECT_EQ(m["sim_frames"].get<double>(), 151) << a.dump(2);
  EXPECT_EQ(m["sim_frames_delivered"].get<double>() + m["sim_frames_dropped"].get<double>(), 151);
  EXPECT_LE(m["sim_frames_dropped"].get<double>(), 6);
  EXPECT_EQ(m["commander_frames"].get<double>(), m["sim_frames_delivered"].get<double>());
  EXPECT_EQ(m["lockstep_timeouts"].get<double>(), 0);
  EXPECT_NEAR(m["sim_delivery_latency_ms_median"].get<double>(), 40.0, 2.0);
  // Stamps are exposure times: graph time 1 s (lockstep's epoch) plus a whole number of frames.
  const double last_frame = (m["commander_last_stamp_s"].get<double>() - 1.0) * 30.0;
  EXPECT_NEAR(last_frame, std::round(last_frame), 1e-4);
  EXPECT_GT(last_frame, 140);
  EXPECT_NEAR(m["commander_pan_deg"].get<double>(), 5.0, 0.01);  // the head went where told
  EXPECT_NEAR(m["commander_vergence_deg"].get<double>(), 4.0, 0.01);
  EXPECT_EQ(a["clock"], "topic");
  // How fast lockstep runs is a figure for bench/, not a timed test; it is printed for the log.
  std::cout << "lockstep: 5 s of simulated time in " << wall_s << " s of wall time\n";

  const auto b = run(graph, {}, 52, 60s);
  EXPECT_EQ(a["metrics"]["commander_image_checksum"], b["metrics"]["commander_image_checksum"]);
  const auto c = run(graph, {{"seed", "2"}}, 53, 60s);
  EXPECT_NE(a["metrics"]["commander_image_checksum"], c["metrics"]["commander_image_checksum"]);
  // Radial distortion changes what the eyes see (and nothing else).
  const auto d = run(graph, {{"k1", "-0.2"}}, 60, 60s);
  EXPECT_NE(a["metrics"]["commander_image_checksum"], d["metrics"]["commander_image_checksum"]);
  EXPECT_EQ(d["metrics"]["sim_frames"].get<double>(), 151);
}

// The camera's timing in lockstep: each frame is delivered when graph time has reached its
// exposure plus the latency, dropped frames are not waited for, and a run repeats exactly.
TEST_F(Head, LockstepDeliversEachFrameAtItsLatencyAndDoesNotWaitForDroppedOnes) {
  const std::string graph = test::graphs_dir() + "/sim_head_lockstep.xml";
  // No jitter: every frame is 70 ms late, more than two frame periods (33 ms).
  const auto fixed = run(
      graph, {{"camera_latency_ms", "70"}, {"camera_jitter_ms", "0"}, {"camera_drop_rate", "0"}},
      61, 60s);
  const auto& f = fixed["metrics"];
  EXPECT_EQ(f["sim_frames_delivered"].get<double>(), 151) << fixed.dump(2);
  EXPECT_EQ(f["commander_frames"].get<double>(), 151);
  EXPECT_NEAR(f["sim_delivery_latency_ms_median"].get<double>(), 70.0, 0.1);
  // The last event of the run is the delivery of the frame exposed at 5 s: the graph clock (the
  // runtime's, fed by sim_head's ClockTicks) ends at the epoch (1 s) + 5 s + 70 ms exactly (5 s is
  // 150 periods of 33,333,333 ns).
  EXPECT_EQ(fixed["graph_time_ns"].get<std::int64_t>(),
            1'000'000'000 + std::int64_t{150} * 33'333'333 + 70'000'000);
  EXPECT_NEAR(f["commander_last_stamp_s"].get<double>(), 6.0, 1e-6);  // stamped at its exposure
  EXPECT_EQ(f["lockstep_timeouts"].get<double>(), 0);

  // A fifth of the frames dropped: none of them is waited for (a wait would time out after
  // answer_timeout_s, 2 s, and be counted), the others are all answered.
  const std::map<std::string, std::string> lossy{{"camera_drop_rate", "0.2"},
                                                 {"camera_jitter_ms", "10"}};
  const auto a = run(graph, lossy, 62, 60s);
  const auto& m = a["metrics"];
  EXPECT_GT(m["sim_frames_dropped"].get<double>(), 15) << a.dump(2);
  EXPECT_LT(m["sim_frames_dropped"].get<double>(), 50);
  EXPECT_EQ(m["sim_frames_delivered"].get<double>() + m["sim_frames_dropped"].get<double>(), 151);
  EXPECT_EQ(m["commander_frames"].get<double>(), m["sim_frames_delivered"].get<double>());
  EXPECT_EQ(m["lockstep_timeouts"].get<double>(), 0);
  EXPECT_NEAR(m["sim_delivery_latency_ms_median"].get<double>(), 40.0, 3.0);
  const auto b = run(graph, lossy, 63, 60s);
  for (const char* k :
       {"sim_frames_dropped", "sim_frames_delivered", "sim_delivery_latency_ms_median",
        "commander_image_checksum", "commander_last_stamp_s", "commander_pan_deg"}) {
    EXPECT_EQ(a["metrics"][k], b["metrics"][k]) << k;
  }
  EXPECT_EQ(a["graph_time_ns"], b["graph_time_ns"]);
}

TEST_F(Head, OneArgumentSwapsTheSimulatedHeadForTheRealOne) {
  const std::string graph = test::graphs_dir() + "/head_swap.xml";
  // Simulated, real time: about 30 frames a second.
  auto sim = run(graph, {{"hal", "sim"}}, 54, 1500ms);
  EXPECT_GT(sim["metrics"]["sink_frames"].get<double>(), 15) << sim.dump(2);
  EXPECT_NEAR(sim["metrics"]["commander_pan_deg"].get<double>(), 3.0, 0.5);
  // Real, from the opencv-doc image sequences, without a motor board.
  auto real = run(graph, {{"hal", "real"}, {"motors", "none"}}, 55, 1500ms);
  EXPECT_GT(real["metrics"]["camera_frames"].get<double>(), 15) << real.dump(2);
  EXPECT_GT(real["metrics"]["sink_frames"].get<double>(), 15);
}

TEST_F(Head, TheRealMotorBoardWithoutAGpioChipFailsToStartAndSaysWhy) {
  GraphSpec graph;
  std::vector<Diagnostic> diagnostics;
  auto rc = resolve(test::graphs_dir() + "/head_swap.xml", {{"hal", "real"}}, graph, diagnostics);
  ASSERT_TRUE(diagnostics.empty());
  RunOptions o;
  o.domain = 56;
  test::TempDir out;
  o.output_dir = out.path();
  GraphRunner runner(graph, rc, "", o);
  if (std::filesystem::exists("/dev/gpiochip0")) GTEST_SKIP() << "this machine has a GPIO chip";
  try {
    runner.start();
    FAIL() << "started without a GPIO chip";
  } catch (const StartError& e) {
    ASSERT_EQ(e.diagnostics().size(), 1u);
    const std::string m = e.diagnostics()[0].str();
    EXPECT_NE(m.find("component 'head' (plug-in 'real_head'): configure failed"), std::string::npos)
        << m;
    EXPECT_NE(m.find("gpiochip0"), std::string::npos) << m;
    EXPECT_NE(m.find("motors = none"), std::string::npos) << m;
  }
}

TEST_F(Head, BadScenarioFilesAreReportedWithTheirLine) {
  test::TempDir dir;
  const std::string scenario = dir.write("bad.xml", R"(<scenario name="bad" duration_s="2">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3" depth_m="-1"/>
</scenario>
)");
  GraphSpec graph;
  std::vector<Diagnostic> diagnostics;
  auto rc = resolve(test::graphs_dir() + "/sim_head_lockstep.xml", {{"scenario", scenario}}, graph,
                    diagnostics);
  ASSERT_TRUE(diagnostics.empty());
  RunOptions o;
  o.domain = 57;
  o.output_dir = dir.path();
  GraphRunner runner(graph, rc, "", o);
  try {
    runner.start();
    FAIL() << "started with a bad scenario";
  } catch (const StartError& e) {
    const std::string m = e.diagnostics().at(0).str();
    EXPECT_NE(m.find(scenario + ":3:"), std::string::npos) << m;
  }
}

TEST_F(Head, TheEvaluatorScoresARunAgainstGroundTruthAndPlotsIt) {
  // The target of static.xml is 1 m straight ahead: the exact fixation vergence from the
  // kinematics sim_head uses (default geometry, baseline 0.2 m).
  const auto fix = hal::sim::HeadKinematics(hal::sim::HeadGeometry{}).fixation({0, 0, 1.0});
  const double fixation = fix.vergence_deg;
  const std::string tilt =
      std::to_string(fix.joints_deg[hal::index(hal::Joint::tilt)]);  // the eyes sit above the base
  const std::string graph = test::graphs_dir() + "/sim_eval_lockstep.xml";
  test::TempDir out;
  auto good = run(
      graph,
      {{"vergence_deg", std::to_string(fixation)}, {"tilt_deg", tilt}, {"blend_every_s", "0.2"}},
      58, 60s, nullptr, out.path());
  const auto& m = good["metrics"];
  EXPECT_EQ(m["evaluated_frames"].get<double>(), 151) << good.dump(2);
  EXPECT_NEAR(m["vergence_error_deg_final"].get<double>(), 0, 0.05);
  EXPECT_GT(m["target_in_fovea_fraction"].get<double>(), 0.9);  // all but the first frames
  EXPECT_GE(m["vergence_settle_s"].get<double>(), 0);
  EXPECT_LT(m["vergence_settle_s"].get<double>(), 0.5);
  // The head starts at zero, about 9 degrees from the target, and gets there within a few frames.
  EXPECT_LT(m["gaze_error_deg_rms"].get<double>(), 2.0);
  EXPECT_GT(m["gaze_error_deg_max"].get<double>(), 5.0);
  for (const char* f :
       {"gaze.png", "vergence_error.png", "run.csv", "blended_sequence.png", "blend_000.png"}) {
    EXPECT_TRUE(std::filesystem::exists(out.path() + "/" + f)) << f;
  }
  // A blended image every 0.2 s of the 5 s run (at the first frame 0.2 s after the last: every
  // 7th), each in its own file; the sheet holds at most 12 of them (4 columns, 3 rows of half-size
  // images), spread over the run.
  std::size_t blends = 0;
  for (const auto& e : std::filesystem::directory_iterator(out.path())) {
    blends += e.path().filename().string().starts_with("blend_");
  }
  EXPECT_GE(blends, 20u);
  for (std::size_t i = 0; i < blends; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/blend_%03zu.png", i);
    EXPECT_TRUE(std::filesystem::exists(out.path() + name)) << name;
  }
  const cv::Mat first = cv::imread(out.path() + "/blend_000.png");
  const cv::Mat sheet = cv::imread(out.path() + "/blended_sequence.png");
  ASSERT_FALSE(first.empty() || sheet.empty());
  EXPECT_EQ(sheet.cols, 4 * (first.cols / 2));
  EXPECT_GT(sheet.rows, first.rows);  // more than 8 images: the first 13 thinned to 7, then more
  EXPECT_LE(sheet.rows, 3 * (first.rows / 2));

  // Two degrees too converged: the error stays, and never settles.
  auto bad = run(
      graph,
      {{"vergence_deg", std::to_string(fixation + 2)}, {"tilt_deg", tilt}, {"blend_every_s", "0"}},
      59, 60s);
  EXPECT_NEAR(bad["metrics"]["vergence_error_deg_final"].get<double>(), 2.0, 0.05);
  EXPECT_EQ(bad["metrics"]["vergence_settle_s"].get<double>(), -1);
}

TEST_F(Head, NoControllerMayReadTheGroundTruth) {
  GraphSpec graph;
  std::vector<Diagnostic> diagnostics;
  resolve(test::graphs_dir() + "/sim_eval_lockstep.xml", {{"evaluator", "test_truth_peeker"}},
          graph, diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_NE(diagnostics[0].str().find(
                "plug-in 'test_truth_peeker' reads ground truth (fovea::msg::HeadGroundTruth) "
                "but is not an evaluation component"),
            std::string::npos)
      << diagnostics[0].str();
}

}  // namespace
}  // namespace fovea
