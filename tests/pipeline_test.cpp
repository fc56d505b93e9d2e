// Components over real Fast DDS in one process: data flow, zero-copy integrity, errors, lifecycle.
#include <gtest/gtest.h>

#include <thread>

#include <sys/resource.h>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

class Pipeline : public ::testing::Test {
 protected:
  void SetUp() override { test::load_plugins(registry_); }

  // Validates `file` (from tests/graphs or a path) and returns its components, failing on errors.
  std::vector<ResolvedComponent> resolve(const std::string& file,
                                         const std::map<std::string, std::string>& args,
                                         GraphSpec& graph) {
    std::vector<Diagnostic> diagnostics;
    graph = read_graph(file, args, diagnostics);
    auto rc = validate_graph(graph, registry_, {}, "", diagnostics);
    for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
    return rc;
  }

  // Domain ids are unique per test so concurrent ctest runs do not see each other.
  static RunOptions options(int domain, const std::string& out) {
    RunOptions o;
    o.domain = domain;
    o.output_dir = out;
    o.status_period_s = 0.2;
    return o;
  }

  PluginRegistry registry_;
};

TEST_F(Pipeline, ImagesFlowWholeBetweenTwoComponentsOfOneProcess) {
  GraphSpec graph;
  auto rc =
      resolve(test::graphs_dir() + "/pipeline.xml", {{"fps", "100"}, {"frames", "60"}}, graph);
  test::TempDir out;
  GraphRunner runner(graph, rc, "", options(41, out.path()));
  runner.start();
  // 60 frames at 100 Hz take 0.6 s; allow a loaded machine several times that.
  for (int i = 0; i < 100; ++i) {
    if (runner.report()["metrics"].value("sink_frames", 0.0) >= 60) break;
    std::this_thread::sleep_for(50ms);
  }
  runner.stop();
  const auto report = runner.report();
  EXPECT_EQ(report["metrics"]["sink_frames"].get<double>(), 60) << report.dump(2);
  EXPECT_EQ(report["metrics"]["sink_corrupt"].get<double>(), 0);
  // The sink read the image in place, inside the camera's data-sharing pool: no copy.
  EXPECT_EQ(report["metrics"]["sink_zero_copy"].get<double>(), 1);
  EXPECT_EQ(report["components"]["camera"]["published"].get<int>(), 60) << report.dump(2);
  EXPECT_EQ(report["components"]["sink"]["received"].get<int>(), 60);
  EXPECT_EQ(report["components"]["sink"]["dropped"].get<int>(), 0);
  EXPECT_EQ(report["components"]["sink"]["errors"].get<int>(), 0);
  EXPECT_GT(report["components"]["sink"]["latency_us"]["median"].get<double>(), 0);
  // The camera's steps render an image: CPU time, measured on every 8th step, which no step can
  // spend more of than its wall time.
  const auto& camera = report["components"]["camera"];
  EXPECT_GE(camera["cpu_us"]["steps"].get<long>(), 60 / 8) << camera.dump(2);
  EXPECT_GT(camera["cpu_us"]["median"].get<double>(), 0.0);
  EXPECT_LE(camera["cpu_us"]["median"].get<double>(),
            camera["latency_us"]["p99"].get<double>() + 5.0)
      << camera.dump(2);
  // The sink's steps are short: once it has shown that, they run on the DDS thread (no hand-off).
  // A sanitizer build can make them too long for that; then the check does not apply.
  if (report["components"]["sink"]["latency_us"]["median"].get<double>() < 100) {
    EXPECT_GT(report["components"]["sink"]["steps_on_dds_thread"].get<int>(), 20) << report.dump(2);
  }
}

TEST_F(Pipeline, AnExceptionInAStepIsCountedAndTheGraphKeepsRunning) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="faulty">
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="100"/>
      <param name="frames" value="20"/>
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="faulty" plugin="test_faulty">
      <param name="throw_every" value="2"/>
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
</graph>
)");
  GraphSpec graph;
  auto rc = resolve(file, {}, graph);
  GraphRunner runner(graph, rc, "", options(42, dir.path()));
  runner.start();
  for (int i = 0; i < 100 && runner.report()["metrics"].value("faulty_steps", 0.0) < 20; ++i) {
    std::this_thread::sleep_for(50ms);
  }
  runner.stop();
  const auto report = runner.report();
  EXPECT_EQ(report["metrics"]["faulty_steps"].get<double>(), 20);
  EXPECT_EQ(report["components"]["faulty"]["errors"].get<int>(), 10);
  EXPECT_EQ(report["components"]["faulty"]["last_error"].get<std::string>(),
            "step: step 20 failed on purpose");
  EXPECT_EQ(report["metrics"]["sink_frames"].get<double>(), 20);  // the neighbour is unaffected
}

TEST_F(Pipeline, AConfigureFailureStartsNothing) {
  test::TempDir dir;
  // A camera, and a component that fails to configure (line 6).
  const std::string file = test::graphs_dir() + "/configure_fails.xml";
  GraphSpec graph;
  auto rc = resolve(file, {}, graph);
  GraphRunner runner(graph, rc, "", options(43, dir.path()));
  try {
    runner.start();
    FAIL() << "start() should have thrown";
  } catch (const StartError& e) {
    ASSERT_EQ(e.diagnostics().size(), 1u);
    EXPECT_EQ(
        e.diagnostics()[0].str(),
        file +
            ":6: component 'faulty' (plug-in 'test_faulty'): configure failed: configured to fail");
  }
  // That nothing is left in /dev/shm after a failed start is checked by cli_test, in a /dev/shm of
  // its own.
}

// <component nice="N">: the component's own thread runs at that nice value, its neighbour's at the
// process's.
TEST_F(Pipeline, AComponentsThreadsRunAtItsNiceValue) {
  test::TempDir dir;
  const std::string file = dir.write("nice.xml", R"xml(<graph name="nice">
  <process name="p">
    <component name="low" plugin="test_periodic_probe" nice="7"><param name="rate_hz" value="50"/></component>
  </process>
</graph>)xml");
  GraphSpec graph;
  auto rc = resolve(file, {}, graph);
  ASSERT_EQ(rc.size(), 1u);
  EXPECT_EQ(rc[0].nice, 7);
  const int process_nice = ::getpriority(PRIO_PROCESS, 0);
  GraphRunner runner(graph, rc, "", options(45, dir.path()));
  runner.start();
  for (int i = 0; i < 100 && runner.report()["metrics"].value("probe_steps", 0.0) < 3; ++i) {
    std::this_thread::sleep_for(20ms);
  }
  runner.stop();
  const auto report = runner.report();
  ASSERT_GE(report["metrics"].value("probe_steps", 0.0), 3) << report.dump(2);
  EXPECT_EQ(report["metrics"]["probe_thread_nice"].get<double>(), 7);
  EXPECT_EQ(::getpriority(PRIO_PROCESS, 0), process_nice);  // this thread is untouched
}

TEST_F(Pipeline, ASimulatedClockPacesPeriodicComponents) {
  GraphSpec graph;
  auto rc = resolve(test::graphs_dir() + "/sim_clock.xml", {}, graph);
  test::TempDir out;
  GraphRunner runner(graph, rc, "", options(44, out.path()));
  runner.start();
  // 200 ticks per wall second of 50 ms each: graph time runs 10x faster than wall time, so the
  // 2 Hz probe steps about 20 times per wall second.
  std::this_thread::sleep_for(1500ms);
  runner.stop();
  const auto report = runner.report();
  const double steps = report["metrics"]["probe_steps"].get<double>();
  const double graph_s = report["metrics"]["probe_last_graph_time_s"].get<double>();
  EXPECT_GT(steps, 6);  // at least 2x faster than real time even on a loaded machine
  // Each step ran at a period boundary of graph time (0.5 s apart), whatever the wall time.
  EXPECT_NEAR(graph_s / steps, 0.5, 0.5 / steps + 0.05)
      << "steps " << steps << ", graph time " << graph_s;
  EXPECT_EQ(report["clock"], "topic");
}

TEST_F(Pipeline, ASlowReaderNeverSeesAnOverwrittenSample) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="slow">
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="200"/>
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="sink" plugin="test_image_sink">
      <param name="work_ms" value="40"/>
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="newest" plugin="test_image_sink">
      <param name="work_ms" value="40"/>
      <param name="newest_only" value="true"/>
      <param name="prefix" value="newest"/>
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
</graph>
)");
  GraphSpec graph;
  auto rc = resolve(file, {}, graph);
  GraphRunner runner(graph, rc, "", options(49, dir.path()));
  runner.start();
  std::this_thread::sleep_for(1500ms);
  runner.stop();
  const auto report = runner.report();
  // The reader keeps up with a fifth of the frames; the rest are dropped (and counted) while it
  // works, but the frames it holds are never reused by the writer under it.
  EXPECT_GT(report["metrics"]["sink_frames"].get<double>(), 10);
  EXPECT_EQ(report["metrics"]["sink_corrupt"].get<double>(), 0) << report.dump(2);
  EXPECT_GT(report["components"]["sink"]["dropped"].get<int>(), 0);
  // Those were lost (overwritten in its history while it worked), not skipped: it reads every
  // sample it has. A newest-only reader skips the older ones it has, and says so apart.
  EXPECT_EQ(report["components"]["sink"]["skipped"].get<int>(), 0);
  const auto& newest = report["components"]["newest"];
  EXPECT_GT(newest["skipped"].get<int>(), 0) << newest.dump(2);
  EXPECT_GE(newest["dropped"].get<int>(), newest["skipped"].get<int>());
  EXPECT_EQ(newest["inputs"]["stereo"]["skipped"], newest["skipped"]);
  EXPECT_EQ(report["metrics"]["newest_corrupt"].get<double>(), 0);
  // A slow step never runs on (and blocks) the DDS thread.
  EXPECT_EQ(report["components"]["sink"]["steps_on_dds_thread"].get<int>(), 0);
  // Its steps mostly sleep (40 ms per frame): a tenth of their wall time at most is CPU time
  // (every 8th step is measured).
  const auto& sink = report["components"]["sink"];
  const auto steps = sink["steps"].get<long>();
  EXPECT_EQ(sink["cpu_us"]["steps"].get<long>(), (steps + 7) / 8) << sink.dump(2);
  EXPECT_GT(sink["latency_us"]["median"].get<double>(), 39000.0);
  EXPECT_LT(sink["cpu_us"]["median"].get<double>(),
            0.1 * sink["latency_us"]["median"].get<double>())
      << sink.dump(2);
}

// A component holding a loaned image when the writer's process ends reads it to the end: Fast DDS
// unmaps the departed writer's pool at once, and the runtime's own mapping of it keeps the held
// sample readable (runtime/src/pool_pins.hpp). Before, the sink died of SIGSEGV here, and in CI the
// vision process did when `fovea replay` exited.
TEST_F(Pipeline, AHeldSampleStaysReadableWhenItsWritersProcessEnds) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="held">
  <process name="camera">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="5"/>
      <output port="stereo" topic="fovea/t/held"/>
    </component>
  </process>
  <process name="sink">
    <component name="sink" plugin="test_image_sink">
      <param name="work_ms" value="700"/>
      <input port="stereo" topic="fovea/t/held"/>
    </component>
  </process>
</graph>
)");
  const std::string report_file = dir.path() + "/sink.json";
  test::FoveaProcess sink({"--plugin-path", test::test_plugin_dir(), "run", file, "--process", "sink",
                           "--domain", "36", "--for", "7", "--report", report_file});
  std::this_thread::sleep_for(1500ms);
  {
    // 2 s of frames; the sink works 700 ms on each, so it holds one nearly all the time, also
    // when the camera's process ends and deletes its writer.
    test::FoveaProcess camera({"--plugin-path", test::test_plugin_dir(), "run", file, "--process",
                               "camera", "--domain", "36", "--for", "2"});
    ASSERT_EQ(camera.wait(30s), 0);
  }
  ASSERT_EQ(sink.wait(30s), 0) << "the sink did not end by itself (a signal, or hung)";
  const auto report = test::read_json(report_file);
  ASSERT_TRUE(report.contains("metrics")) << "no report at " << report_file;
  const auto& m = report["metrics"];
  EXPECT_GE(m["sink_frames"].get<double>(), 2) << report.dump(2);
  EXPECT_EQ(m["sink_zero_copy"].get<double>(), 1) << "the sink read in the camera's pool";
  // 5 frames a second against 1.4 taken: the pool never wraps under a held sample, so each one
  // read after 700 ms, the last one after its writer was gone, is the whole pattern.
  EXPECT_EQ(m["sink_corrupt"].get<double>(), 0) << report.dump(2);
}

// Fast DDS maps a writer's pool once for each reader matched with it; the runtime maps each of
// those once too, not once per sample. (Keyed by writer alone, two sinks of one image made it look
// the pool up in /proc/self/maps and map 20 MB again on nearly every frame: 6629 lookups in one
// heads_test run, whose lockstep answers came late enough to change its metrics.)
TEST_F(Pipeline, TwoReadersOfOneWriterPinItsPoolOnceEach) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="two_readers">
  <process name="all">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="100"/>
      <param name="frames" value="60"/>
      <output port="stereo" topic="fovea/t/two_readers"/>
    </component>
    <component name="a" plugin="test_image_sink">
      <param name="prefix" value="a"/>
      <input port="stereo" topic="fovea/t/two_readers"/>
    </component>
    <component name="b" plugin="test_image_sink">
      <param name="prefix" value="b"/>
      <input port="stereo" topic="fovea/t/two_readers"/>
    </component>
  </process>
</graph>
)");
  GraphSpec graph;
  auto rc = resolve(file, {}, graph);
  test::TempDir out;
  GraphRunner runner(graph, rc, "", options(28, out.path()));
  runner.start();
  for (int i = 0; i < 100; ++i) {
    const auto m = runner.report()["metrics"];
    if (m.value("a_frames", 0.0) >= 60 && m.value("b_frames", 0.0) >= 60) break;
    std::this_thread::sleep_for(50ms);
  }
  const auto report = runner.report();
  runner.stop();
  for (const char* sink : {"a", "b"}) {
    const std::string p = sink;
    EXPECT_EQ(report["metrics"][p + "_frames"].get<double>(), 60) << report.dump(2);
    EXPECT_EQ(report["metrics"][p + "_corrupt"].get<double>(), 0);
    EXPECT_EQ(report["metrics"][p + "_zero_copy"].get<double>(), 1);
  }
  EXPECT_EQ(report["held_sample_pools"]["lookups"].get<int>(), 2) << report.dump(2);
  EXPECT_EQ(report["held_sample_pools"]["mapped"].get<int>(), 2);
}

// Readers of a graph on the system clock are best effort, of a graph on a simulator's clock
// reliable (lockstep needs every sample); writers always offer reliability, so a reliable reader,
// here the lockstep graph's (a DDS tool's would be the same), matches them and gets the images.
TEST_F(Pipeline, WritersOfferReliabilitySoAReliableReaderMatches) {
  GraphSpec camera_graph;
  auto camera = resolve(test::graphs_dir() + "/pipeline.xml", {{"fps", "100"}}, camera_graph);
  test::TempDir dir;
  const std::string file = dir.write("lockstep_sink.xml", R"(<graph name="lockstep_sink">
  <clock source="topic" topic="fovea/t/clock"/>
  <process name="p">
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/test/stereo" external="true"/>
    </component>
  </process>
</graph>
)");
  GraphSpec sink_graph;
  auto sink = resolve(file, {}, sink_graph);
  GraphRunner sink_runner(sink_graph, sink, "", options(50, dir.path()));
  GraphRunner camera_runner(camera_graph, camera, "cam", options(50, dir.path()));
  sink_runner.start();
  camera_runner.start();
  for (int i = 0; i < 100 && sink_runner.report()["metrics"].value("sink_frames", 0.0) < 20; ++i) {
    std::this_thread::sleep_for(50ms);
  }
  camera_runner.stop();
  sink_runner.stop();
  const auto report = sink_runner.report();
  EXPECT_GE(report["metrics"]["sink_frames"].get<double>(), 20) << report.dump(2);
  EXPECT_EQ(report["metrics"]["sink_corrupt"].get<double>(), 0);
}

TEST_F(Pipeline, ProfilesSetTransportsAndQosAndStatusIsPublished) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", std::string(R"(<graph name="profiles">
  <dds profiles=")") + FOVEA_SOURCE_DIR + R"(/config/dds/profiles.xml" participant="loopback"/>
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="50"/>
      <output port="stereo" topic="fovea/t/stereo" qos="image_best_effort"/>
    </component>
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/t/stereo" qos="image_best_effort"/>
    </component>
    <component name="monitor" plugin="test_status_monitor">
      <input port="status" topic="fovea/status" external="true"/>
    </component>
  </process>
</graph>
)");
  GraphSpec graph;
  std::vector<Diagnostic> diagnostics;
  graph = read_graph(file, {}, diagnostics);
  const QosCatalog qos = read_qos_catalog(graph.dds.profiles_file, diagnostics);
  auto rc = validate_graph(graph, registry_, qos, "", diagnostics);
  for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
  GraphRunner runner(graph, rc, "", options(48, dir.path()));
  runner.start();
  std::this_thread::sleep_for(1500ms);
  runner.stop();
  const auto report = runner.report();
  EXPECT_GT(report["metrics"]["sink_frames"].get<double>(), 20);
  EXPECT_EQ(report["metrics"]["sink_corrupt"].get<double>(), 0);
  // The runtime published the status of all three components, at 5 Hz in this test.
  EXPECT_GE(report["metrics"]["monitor_samples"].get<double>(), 9);
  EXPECT_EQ(report["metrics"]["monitor_components"].get<double>(), 3);
  EXPECT_GT(report["metrics"]["monitor_camera_published"].get<double>(), 0);
}

}  // namespace
}  // namespace fovea
