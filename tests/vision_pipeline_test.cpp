// The vision plug-ins through the real loader and real Fast DDS: a photograph with a known
// disparity -> logpolar -> disparity -> a sink recording the estimate (tests/graphs/vision.xml).
#include <gtest/gtest.h>

#include <thread>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

class VisionPipeline : public ::testing::Test {
 public:
  void SetUp() override { test::load_plugins(registry_); }

  std::vector<ResolvedComponent> resolve(const std::string& file,
                                         const std::map<std::string, std::string>& args,
                                         GraphSpec& graph) {
    std::vector<Diagnostic> diagnostics;
    graph = read_graph(file, args, diagnostics);
    auto rc = validate_graph(graph, registry_, {}, "", diagnostics);
    for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
    return rc;
  }

  // Runs tests/graphs/vision.xml until the sink has seen `frames` estimates; returns the report.
  nlohmann::json run(const std::map<std::string, std::string>& args, int domain, int frames = 3) {
    GraphSpec graph;
    auto rc = resolve(test::graphs_dir() + "/vision.xml", args, graph);
    test::TempDir out;
    RunOptions o;
    o.domain = domain;
    o.output_dir = out.path();
    GraphRunner runner(graph, rc, "", o);
    runner.start();
    // 20 fps; the first frame also builds the retina and the estimator's tables (~0.1 s, several
    // times that under ASan). 20 s is far beyond either.
    for (int i = 0; i < 400; ++i) {
      if (runner.report()["metrics"].value("disparity_frames", 0.0) >= frames) break;
      std::this_thread::sleep_for(50ms);
    }
    runner.stop();
    return runner.report();
  }

  PluginRegistry registry_;
};

TEST_F(VisionPipeline, EstimatesTheKnownShiftWithinOnePixel) {
  int domain = 64;
  for (const double shift_px : {-40.0, 0.0, 25.0}) {
    SCOPED_TRACE("shift_px " + std::to_string(shift_px));
    const auto report = run({{"shift_px", format_param(ParamValue(shift_px))}}, domain++);
    const auto& m = report["metrics"];
    ASSERT_GE(m.value("disparity_frames", 0.0), 3) << report.dump(2);
    EXPECT_NEAR(m["disparity_px"].get<double>(), shift_px, 1.0) << report.dump(2);
    EXPECT_NEAR(m["disparity_normalized"].get<double>(), shift_px / 640, 1.0 / 640);
    EXPECT_GT(m["disparity_confidence"].get<double>(), 0.5);
    EXPECT_EQ(m["disparity_method"].get<double>(), msg::METHOD_NCC);
    // The whole curve travels: 60 channels over [-100, 100] px, nearly all scored, peaking high.
    EXPECT_EQ(m["disparity_channel_count"].get<double>(), 60);
    EXPECT_EQ(m["disparity_channel_first_px"].get<double>(), -100);
    EXPECT_EQ(m["disparity_channel_last_px"].get<double>(), 100);
    EXPECT_GE(m["disparity_curve_finite"].get<double>(), 50);
    EXPECT_GT(m["disparity_curve_max"].get<double>(), 0.9);
    // The camera stamps frame k with 1000 + k: both components kept the source stamp.
    EXPECT_GE(m["disparity_stamp_ns"].get<double>(), 1000);
    EXPECT_LT(m["disparity_stamp_ns"].get<double>(), 1000 + 1000);
    EXPECT_EQ(m["retina_rejected_frames"].get<double>(), 0);
    EXPECT_EQ(m["disparity_rejected_frames"].get<double>(), 0);
    for (const char* c : {"camera", "retina", "disparity", "sink"}) {
      EXPECT_EQ(report["components"][c]["errors"].get<int>(), 0) << c << "\n" << report.dump(2);
    }
  }
}

// logpolar's parallel_eyes maps the right eye on a second thread: the same cells, so the same
// estimate to the last bit, for colour and for grey cells.
TEST_F(VisionPipeline, TheRightEyeMappedOnASecondThreadGivesTheSameEstimate) {
  int domain = 171;
  for (const std::string encoding : {"bgr8", "mono8"}) {
    SCOPED_TRACE(encoding);
    const auto serial = run({{"shift_px", "25"}, {"encoding", encoding}}, domain++);
    const auto parallel =
        run({{"shift_px", "25"}, {"encoding", encoding}, {"parallel_eyes", "true"}}, domain++);
    ASSERT_GE(parallel["metrics"].value("disparity_frames", 0.0), 3) << parallel.dump(2);
    EXPECT_NEAR(parallel["metrics"]["disparity_px"].get<double>(), 25.0, 1.0);
    EXPECT_EQ(parallel["metrics"]["disparity_px"], serial["metrics"]["disparity_px"]);
    EXPECT_EQ(parallel["metrics"]["disparity_confidence"],
              serial["metrics"]["disparity_confidence"]);
    EXPECT_EQ(parallel["components"]["retina"]["errors"].get<int>(), 0);
  }
}

TEST_F(VisionPipeline, Mono8CellsRunSsd3AsSsd1AndSaySo) {
  const auto report = run({{"shift_px", "12.5"}, {"encoding", "mono8"}, {"method", "ssd3"}}, 67);
  const auto& m = report["metrics"];
  ASSERT_GE(m.value("disparity_frames", 0.0), 3) << report.dump(2);
  EXPECT_NEAR(m["disparity_px"].get<double>(), 12.5, 1.0) << report.dump(2);
  EXPECT_EQ(m["disparity_method"].get<double>(), msg::METHOD_SSD1);
}

// Starts a one-process graph made of `components` and returns the start error's diagnostics.
std::string start_errors(VisionPipeline& t, const std::string& components, int domain,
                         std::string& file) {
  test::TempDir dir;
  file = dir.write("g.xml", "<graph name=\"bad\">\n  <process name=\"p\">\n" + components +
                                "  </process>\n</graph>\n");
  GraphSpec graph;
  auto rc = t.resolve(file, {}, graph);
  RunOptions o;
  o.domain = domain;
  o.output_dir = dir.path();
  GraphRunner runner(graph, rc, "", o);
  std::string all;
  try {
    runner.start();
    ADD_FAILURE() << "start() should have thrown";
  } catch (const StartError& e) {
    for (const auto& d : e.diagnostics()) all += d.str() + "\n";
  }
  return all;
}

TEST_F(VisionPipeline, ConfigureErrorsNameTheParameters) {
  std::string file;
  // Valid one by one, too large together: 256 x (41 + 150) x 3 floats do not fit the message.
  std::string errors = start_errors(*this, R"(    <component name="retina" plugin="logpolar">
      <param name="sectors" value="256"/>
      <param name="rings" value="150"/>
      <input port="stereo" topic="fovea/t/stereo" external="true"/>
    </component>
)",
                                    68, file);
  EXPECT_NE(errors.find(file + ":3: component 'retina' (plug-in 'logpolar'): configure failed: "
                               "sectors x rings = 256 x 191 (41 foveal + 150 logarithmic) needs "
                               "146688 floats per eye, LogPolarStereoImage holds 122880"),
            std::string::npos)
      << errors;
  errors = start_errors(*this, R"(    <component name="disparity" plugin="disparity">
      <param name="min_disparity_px" value="10"/>
      <param name="max_disparity_px" value="-10"/>
      <input port="logpolar" topic="fovea/t/logpolar" external="true"/>
    </component>
)",
                        69, file);
  EXPECT_NE(errors.find(file + ":3: component 'disparity' (plug-in 'disparity'): configure failed: "
                               "max_disparity_px = -10 must be greater than min_disparity_px = 10"),
            std::string::npos)
      << errors;
}

}  // namespace
}  // namespace fovea
