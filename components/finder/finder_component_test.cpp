// The finder plug-in through the real loader and real Fast DDS: test_shifted_image's photograph
// shifted by a known disparity -> finder -> test_finder_probe, which also plays the tracking
// scheme (its TargetEstimates valid or not).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;
using Args = std::map<std::string, std::string>;

constexpr const char* kGraph = R"xml(<graph name="finder">
  <arg name="search" default="lost" doc="finder's search"/>
  <arg name="every_frames" default="1" doc="finder's every_frames"/>
  <arg name="valid" default="false" doc="the probe's estimates"/>
  <process name="vision">
    <component name="camera" plugin="test_shifted_image">
      <param name="image" value="/usr/share/doc/opencv-doc/examples/data/fruits.jpg"/>
      <param name="shift_px" value="25"/>
      <param name="fps" value="30"/>
      <param name="stamp_base_ns" value="1000"/>
      <output port="stereo" topic="fovea/test/stereo"/>
    </component>
    <component name="finder" plugin="finder">
      <param name="search" value="$(arg search)"/>
      <param name="every_frames" value="$(arg every_frames)"/>
      <!-- The whole photograph is one region at one disparity: not background here. -->
      <param name="max_extent_fraction" value="1"/>
      <input port="stereo" topic="fovea/test/stereo"/>
      <input port="target" topic="fovea/test/target"/>
      <output port="candidate" topic="fovea/test/candidate"/>
    </component>
    <component name="probe" plugin="test_finder_probe">
      <param name="valid" value="$(arg valid)"/>
      <input port="stereo" topic="fovea/test/stereo"/>
      <input port="candidate" topic="fovea/test/candidate"/>
      <output port="target" topic="fovea/test/target"/>
    </component>
  </process>
</graph>
)xml";

class FinderComponent : public ::testing::Test {
 protected:
  void SetUp() override {
    test::load_plugins(registry_);
    graph_file_ = dir_.write("finder.xml", kGraph);
  }

  // Runs the graph until the probe has seen `pairs` pairs; returns the report.
  nlohmann::json run(const Args& args, int domain, int pairs) {
    std::vector<Diagnostic> diagnostics;
    GraphSpec graph = read_graph(graph_file_, args, diagnostics);
    auto rc = validate_graph(graph, registry_, {}, "", diagnostics);
    for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
    RunOptions o;
    o.domain = domain;
    o.output_dir = dir_.path();
    GraphRunner runner(graph, rc, "", o);
    runner.start();
    for (int i = 0; i < 600; ++i) {  // 30 s at most; 30 pairs take 1 s
      if (runner.report()["metrics"].value("probe_pairs", 0.0) >= pairs) break;
      std::this_thread::sleep_for(50ms);
    }
    std::this_thread::sleep_for(200ms);  // the last pairs' candidates
    runner.stop();
    return runner.report();
  }

  static double metric(const nlohmann::json& report, const char* name) {
    const auto& m = report["metrics"];
    return m.contains(name) ? m[name].get<double>() : -1.0;
  }

  PluginRegistry registry_;
  test::TempDir dir_;
  std::string graph_file_;
};

TEST_F(FinderComponent, WhileTheTargetIsLostEachPairIsAnsweredWithACandidateStampedLikeIt) {
  const auto r = run({{"valid", "false"}}, 181, 30);
  const double pairs = metric(r, "probe_pairs");
  ASSERT_GE(pairs, 30) << r.dump(2);
  // Every pair is either searched or, when a newer one came while a search ran, dropped as stale
  // and counted (under ASan a search takes ~50 ms: 28 of 51 pairs searched, 19 dropped).
  const double dropped = r["components"]["finder"]["dropped"].get<double>();
  EXPECT_GE(metric(r, "finder_searches"), 1) << r.dump(2);
  EXPECT_GE(metric(r, "finder_searches") + dropped, 0.8 * pairs) << r.dump(2);

  EXPECT_EQ(metric(r, "probe_candidates"), metric(r, "finder_searches"));
  EXPECT_EQ(metric(r, "probe_candidate_valid"), 1.0) << r.dump(2);
  EXPECT_NEAR(metric(r, "probe_candidate_disparity_px"), 25.0, 1.0) << r.dump(2);
  // The camera stamps pair k with 1000 + k: the candidate carries its pair's stamp.
  const double stamp = metric(r, "probe_candidate_stamp_ns");
  EXPECT_GE(stamp, 1000);
  EXPECT_LT(stamp, 1000 + pairs + 1);
  EXPECT_GT(metric(r, "finder_search_us"), 0);
  EXPECT_EQ(metric(r, "finder_rejected_frames"), 0.0);
  EXPECT_EQ(r["components"]["finder"]["errors"].get<int>(), 0);
}

TEST_F(FinderComponent, SearchLostStaysQuietWhileValidTargetsArrive) {
  const auto r = run({{"valid", "true"}}, 182, 30);
  ASSERT_GE(metric(r, "probe_pairs"), 30) << r.dump(2);
  // Only pairs that came before the first estimate are searched (none had been reported yet).
  EXPECT_LE(metric(r, "probe_candidates"), 2) << r.dump(2);
  // search = always ignores the estimates; every_frames = 3 spaces the searches out.
  const auto a = run({{"valid", "true"}, {"search", "always"}, {"every_frames", "3"}}, 183, 30);
  const double pairs = metric(a, "probe_pairs");
  ASSERT_GE(pairs, 30) << a.dump(2);
  EXPECT_GE(metric(a, "finder_searches"), pairs / 3 - 3) << a.dump(2);
  EXPECT_LE(metric(a, "finder_searches"), pairs / 3 + 2) << a.dump(2);
}

TEST_F(FinderComponent, AConfigureErrorNamesTheParameterAndTheLine) {
  const std::string file = dir_.write("bad.xml", R"xml(<graph name="bad">
  <process name="p">
    <component name="finder" plugin="finder">
      <param name="min_disparity_px" value="10"/>
      <param name="max_disparity_px" value="-10"/>
      <input port="stereo" topic="fovea/test/stereo" external="true"/>
      <input port="target" topic="fovea/test/target" external="true"/>
    </component>
  </process>
</graph>
)xml");
  std::vector<Diagnostic> diagnostics;
  GraphSpec graph = read_graph(file, {}, diagnostics);
  auto rc = validate_graph(graph, registry_, {}, "", diagnostics);
  for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
  RunOptions o;
  o.domain = 184;
  o.output_dir = dir_.path();
  GraphRunner runner(graph, rc, "", o);
  std::string all;
  try {
    runner.start();
    ADD_FAILURE() << "start() should have thrown";
  } catch (const StartError& e) {
    for (const auto& d : e.diagnostics()) all += d.str() + "\n";
  }
  EXPECT_NE(all.find(file + ":3: component 'finder' (plug-in 'finder'): configure failed: finder: "
                            "parameter 'max_disparity_px' = -10 must be greater than "
                            "min_disparity_px = 10"),
            std::string::npos)
      << all;
}

}  // namespace
}  // namespace fovea
