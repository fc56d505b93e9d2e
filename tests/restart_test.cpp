// A component whose steps keep throwing is isolated and, with restart_after_errors, re-created and
// configured again in its process, its ports kept: the rest of the process never stops.
#include <gtest/gtest.h>

#include <thread>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

class ComponentRestart : public ::testing::Test {
 protected:
  void SetUp() override { test::load_plugins(registry_); }

  std::vector<ResolvedComponent> resolve(const std::map<std::string, std::string>& args,
                                         GraphSpec& graph) {
    std::vector<Diagnostic> diagnostics;
    graph = read_graph(test::graphs_dir() + "/faulty_restart.xml", args, diagnostics);
    auto rc = validate_graph(graph, registry_, {}, "", diagnostics);
    for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
    return rc;
  }

  static RunOptions options(int domain, const std::string& out) {
    RunOptions o;
    o.domain = domain;
    o.output_dir = out;
    o.status_period_s = 0;
    return o;
  }

  // Polls the running graph's report until `done` holds (generous: 2 busy cores, sanitizers).
  template <class Pred>
  static nlohmann::json wait_for(GraphRunner& runner, Pred done) {
    nlohmann::json r;
    for (int i = 0; i < 600; ++i) {
      r = runner.report();
      if (done(r)) break;
      std::this_thread::sleep_for(50ms);
    }
    return r;
  }

  PluginRegistry registry_;
};

TEST_F(ComponentRestart, ReCreatedAfterErrorsInARowWhileTheProcessRunsOn) {
  GraphSpec graph;
  auto rc = resolve({{"throw_every", "1"}, {"restart_after_errors", "3"}}, graph);
  test::TempDir out;
  GraphRunner runner(graph, rc, "", options(100, out.path()));
  runner.start();
  const double sink_before = runner.report()["metrics"].value("sink_frames", 0.0);
  auto r = wait_for(runner, [](const nlohmann::json& j) {
    return j["components"]["faulty"]["restarts"].get<int>() >= 3 &&
           j["metrics"].value("sink_frames", 0.0) >= 20;
  });
  runner.stop();
  r = runner.report();
  const auto& faulty = r["components"]["faulty"];
  ASSERT_GE(faulty["restarts"].get<int>(), 3) << r.dump(2);
  // Every step throws: three errors per instance, then a fresh one.
  EXPECT_GE(faulty["errors"].get<int>(), 3 * faulty["restarts"].get<int>());
  EXPECT_LE(faulty["errors"].get<int>(), 3 * faulty["restarts"].get<int>() + 2);
  // faulty_steps counts the steps of the current instance: a fresh one starts again from 1.
  EXPECT_LE(r["metrics"]["faulty_steps"].get<double>(), 3) << r.dump(2);
  EXPECT_GE(r["metrics"]["faulty_steps"].get<double>(), 1);
  // The re-created component kept its input: it received every frame the camera sent.
  EXPECT_GE(faulty["received"].get<int>(), faulty["errors"].get<int>());
  // The rest of the process ran on: the sink got frames, intact, and never failed.
  EXPECT_GE(r["metrics"]["sink_frames"].get<double>(), sink_before + 20);
  EXPECT_EQ(r["metrics"]["sink_corrupt"].get<double>(), 0);
  EXPECT_EQ(r["components"]["sink"]["errors"].get<int>(), 0);
  EXPECT_EQ(r["components"]["camera"]["restarts"].get<int>(), 0);
}

TEST_F(ComponentRestart, ErrorsNotInARowOrNoPolicyKeepTheSameInstance) {
  GraphSpec graph;
  // Every second step throws: never two errors in a row.
  auto rc = resolve({{"throw_every", "2"}, {"restart_after_errors", "2"}}, graph);
  test::TempDir out;
  {
    GraphRunner runner(graph, rc, "", options(101, out.path()));
    runner.start();
    wait_for(runner,
             [](const nlohmann::json& j) { return j["metrics"].value("faulty_steps", 0.0) >= 20; });
    runner.stop();
    const auto r = runner.report();
    EXPECT_GE(r["metrics"]["faulty_steps"].get<double>(), 20)
        << r.dump(2);  // one instance throughout
    EXPECT_GE(r["components"]["faulty"]["errors"].get<int>(), 9);
    EXPECT_EQ(r["components"]["faulty"]["restarts"].get<int>(), 0);
  }
  // restart_after_errors 0 (the default): isolated, never re-created.
  rc = resolve({{"throw_every", "1"}, {"restart_after_errors", "0"}}, graph);
  GraphRunner runner(graph, rc, "", options(101, out.path()));
  runner.start();
  wait_for(runner,
           [](const nlohmann::json& j) { return j["metrics"].value("faulty_steps", 0.0) >= 20; });
  runner.stop();
  const auto r = runner.report();
  EXPECT_GE(r["metrics"]["faulty_steps"].get<double>(), 20) << r.dump(2);
  EXPECT_EQ(r["components"]["faulty"]["restarts"].get<int>(), 0);
  EXPECT_EQ(r["components"]["faulty"]["errors"].get<double>(),
            r["metrics"]["faulty_steps"].get<double>());
}

}  // namespace
}  // namespace fovea
