// Closed loops on the simulated head, in lockstep with fixed seeds: the controllers see images and
// joint states only; the evaluator alone reads the ground truth and scores the run.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

nlohmann::json run_to_end(const std::string& file, const std::map<std::string, std::string>& args, int domain,
                          const std::string& output_dir) {
  PluginRegistry registry;
  registry.load_dir(test::plugin_dir());
  std::vector<Diagnostic> diagnostics;
  GraphSpec graph = read_graph(file, args, diagnostics);
  auto rc = validate_graph(graph, registry, {}, "", diagnostics);
  for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
  if (!diagnostics.empty()) return {};
  RunOptions o;
  o.domain = domain;
  o.output_dir = output_dir;
  GraphRunner runner(graph, rc, "", o);
  runner.start();
  const auto t0 = std::chrono::steady_clock::now();
  while (runner.shutdown_requested().empty() && std::chrono::steady_clock::now() - t0 < 300s) {
    std::this_thread::sleep_for(20ms);
  }
  runner.stop();
  return runner.report();
}

TEST(ClosedLoop, VergenceSettlesADepthStepFromOneMetreToHalfAMetre) {
  test::TempDir out;
  const auto r = run_to_end(std::string(FOVEA_SOURCE_DIR) + "/config/sim_vergence.xml", {{"clock", "lockstep"}}, 64,
                            out.path());
  const auto& m = r["metrics"];
  std::cout << "vergence: settle " << m["vergence_settle_s"] << " s, final error " << m["vergence_error_deg_final"]
            << " deg, overshoot " << m["vergence_overshoot_pct"] << " %, rms " << m["vergence_error_deg_rms"]
            << " deg, target in fovea " << m["target_in_fovea_fraction"] << "\n";
  EXPECT_EQ(m["lockstep_timeouts"].get<double>(), 0);
  EXPECT_EQ(m["evaluated_frames"].get<double>(), 91);  // 3 s at 30 Hz
  // Issue 5: settled within 0.5 s of simulated time, final error at most 0.1 degree, overshoot at
  // most 10 %.
  EXPECT_GE(m["vergence_settle_s"].get<double>(), 0);
  EXPECT_LE(m["vergence_settle_s"].get<double>(), 0.5);
  EXPECT_LE(std::abs(m["vergence_error_deg_final"].get<double>()), 0.1);
  EXPECT_LE(m["vergence_overshoot_pct"].get<double>(), 10);
  EXPECT_TRUE(std::filesystem::exists(out.path() + "/vergence_error.png"));
}

}  // namespace
}  // namespace fovea
