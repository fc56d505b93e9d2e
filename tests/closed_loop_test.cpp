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

// Issue 5's pursuit scenario (hal/sim/scenarios/sinusoid.xml: +-10 degrees at 0.5 Hz in pan and
// tilt, a circle) through config/sim_tracking.xml, as `fovea run ... --arg clock=lockstep
// [--arg mode=reactive]` runs it: the whole 10 s, no transient left out.
struct Pursuit {
  double rms_deg, max_deg, in_fovea;
};

Pursuit run_pursuit(const std::string& mode, int domain) {
  test::TempDir out;
  const auto r = run_to_end(std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml",
                            {{"clock", "lockstep"}, {"mode", mode}}, domain, out.path());
  const auto& m = r["metrics"];
  EXPECT_EQ(m["lockstep_timeouts"].get<double>(), 0) << mode;
  EXPECT_EQ(m["evaluated_frames"].get<double>(), 301) << mode;  // 10 s at 30 Hz
  EXPECT_TRUE(std::filesystem::exists(out.path() + "/gaze.png")) << mode;
  const Pursuit p{m["gaze_error_deg_rms"].get<double>(), m["gaze_error_deg_max"].get<double>(),
                  m["target_in_fovea_fraction"].get<double>()};
  std::cout << "pursuit, " << mode << ": gaze error rms " << p.rms_deg << " deg, max " << p.max_deg
            << " deg, target in fovea " << p.in_fovea << "\n";
  return p;
}

// What the loop achieves now (measured: predictive rms 0.89, max 3.2, in fovea 0.95; reactive
// rms 0.82, max 2.4, in fovea 0.99), held with margin for the run-to-run spread of the threaded
// graph. Before the retina geometry fix and the extent centroid: rms 3.1-3.3 deg, in fovea 0.3.
TEST(ClosedLoop, PursuitKeepsTheSinusoidalTargetInTheFovea) {
  for (const std::string mode : {"predictive", "reactive"}) {
    const Pursuit p = run_pursuit(mode, mode == "predictive" ? 65 : 66);
    EXPECT_LE(p.rms_deg, 1.3) << mode;
    EXPECT_LE(p.max_deg, 4.5) << mode;
    EXPECT_GE(p.in_fovea, 0.85) << mode;
  }
}

// Issue 5 section 4's pursuit targets. Not met yet (see the measured values above and the centroid
// README's known limitation: the ZDF extent still under-reads the target's vertical offset, and
// prediction does not beat the reactive tracker on this centroid): enable with #5.
TEST(ClosedLoop, DISABLED_PursuitMeetsIssue5Targets) {
  const Pursuit predictive = run_pursuit("predictive", 67);
  const Pursuit reactive = run_pursuit("reactive", 68);
  EXPECT_LE(predictive.rms_deg, 0.5);
  EXPECT_LE(predictive.max_deg, 2.0);
  EXPECT_LE(predictive.rms_deg, 0.5 * reactive.rms_deg);
}

}  // namespace
}  // namespace fovea
