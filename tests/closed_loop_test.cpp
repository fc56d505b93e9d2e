// Closed loops on the simulated head, in lockstep with fixed seeds: the controllers see images and
// joint states only; the evaluator alone reads the ground truth and scores the run. These are
// issue 5's figures, kept with an ideal camera (no exposure-to-delivery latency, jitter or dropped
// frames: test::ideal_camera); fixation_test holds the same loops to a real camera's timing.
#include <gtest/gtest.h>

#include <cmath>

#include "graph_runs.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using test::run_to_end;

TEST(ClosedLoop, VergenceSettlesADepthStepFromOneMetreToHalfAMetre) {
  test::TempDir out;
  const auto r = run_to_end(std::string(FOVEA_SOURCE_DIR) + "/config/sim_vergence.xml",
                            test::ideal_camera({{"clock", "lockstep"}}), 64, out.path());
  const auto& m = r["metrics"];
  std::cout << "vergence: settle " << m["vergence_settle_s"] << " s, final error "
            << m["vergence_error_deg_final"] << " deg, overshoot " << m["vergence_overshoot_pct"]
            << " %, rms " << m["vergence_error_deg_rms"] << " deg, target in fovea "
            << m["target_in_fovea_fraction"] << "\n";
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
// [--arg mode=reactive] [--arg target=centroid]` runs it: the whole 10 s, no transient left out.
struct Pursuit {
  double rms_deg, max_deg, in_fovea;
};

Pursuit run_pursuit(const std::string& target, const std::string& mode, int domain) {
  test::TempDir out;
  const auto r =
      run_to_end(std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml",
                 test::ideal_camera({{"clock", "lockstep"}, {"mode", mode}, {"target", target}}),
                 domain, out.path());
  const auto& m = r["metrics"];
  const std::string what = target + ", " + mode;
  EXPECT_EQ(m["lockstep_timeouts"].get<double>(), 0) << what;
  EXPECT_EQ(m["evaluated_frames"].get<double>(), 301) << what;  // 10 s at 30 Hz
  // Every target was answered with the velocity (if any) and joint state of its own frame.
  EXPECT_EQ(m["tracker_unpaired_targets"].get<double>(), 0) << what;
  if (target == "centroid") {
    EXPECT_EQ(m["flow_stale_masks"].get<double>(), 0) << what;
  } else {
    // One template, taken from the first pair, matched in every pair after it.
    EXPECT_EQ(m["patch_acquisitions"].get<double>(), 1) << what;
    EXPECT_EQ(m["patch_valid_frames"].get<double>(), 301) << what;
  }
  EXPECT_TRUE(std::filesystem::exists(out.path() + "/gaze.png")) << what;
  const Pursuit p{m["gaze_error_deg_rms"].get<double>(), m["gaze_error_deg_max"].get<double>(),
                  m["target_in_fovea_fraction"].get<double>()};
  std::cout << "pursuit, " << what << ": gaze error rms " << p.rms_deg << " deg, max " << p.max_deg
            << " deg, target in fovea " << p.in_fovea << "\n";
  return p;
}

// Issue 5 section 4's pursuit targets, with the default graph (pan and tilt follow the patch
// fixated at the start): rms <= 0.5 deg, max <= 2 deg, and prediction at least halving the
// purely reactive tracker's rms (reactive: the same estimate low-passed to a proportional pull,
// no Kalman; same gain). Lockstep runs repeat exactly (measured: predictive rms 0.155, max 1.58,
// the start, when the target already moves at 31 deg/s and the head does not; in fovea 1.0;
// reactive rms 2.08, max 2.62, in fovea 0.09. Before the tracker's parallax correction, whose
// image offsets no longer count the cameras' 0.07 m in front of the axes as extra gain: 0.152
// and 1.93).
TEST(ClosedLoop, PursuitKeepsTheSinusoidalTargetInTheFovea) {
  const Pursuit predictive = run_pursuit("patch", "predictive", 65);
  const Pursuit reactive = run_pursuit("patch", "reactive", 66);
  EXPECT_LE(predictive.rms_deg, 0.3);
  EXPECT_LE(predictive.max_deg, 2.0);
  EXPECT_GE(predictive.in_fovea, 0.99);
  EXPECT_LE(reactive.rms_deg, 2.5);
  EXPECT_LE(predictive.rms_deg, 0.5 * reactive.rms_deg);
  // A lockstep run depends on nothing but its seed: the controllers pair each frame's inputs by
  // stamp, whichever thread delivers first (before: gaze max 3.08, 3.32, 3.14 deg on one command).
  const Pursuit again = run_pursuit("patch", "predictive", 67);
  EXPECT_EQ(again.rms_deg, predictive.rms_deg);
  EXPECT_EQ(again.max_deg, predictive.max_deg);
  EXPECT_EQ(again.in_fovea, predictive.in_fovea);
}

// hal/sim/scenarios/pursuit.xml: a sinusoid of +-15 deg in azimuth, then the target comes from
// 1 m to 0.5 m (it grows 2x in the image) and walks randomly in elevation. The patch tracker
// resizes its template as the target grows (measured: rms 0.298, max 1.64, in fovea 1.0, 31
// resizings, no new template; with a template of fixed size it was taken again at the end of
// the approach, 2 deg off the target: rms 1.55 at gain 30/s; the centroid scheme loses the target
// in the approach: rms 29.9).
TEST(ClosedLoop, APatchComingNearerStaysFixated) {
  test::TempDir out;
  const auto r = run_to_end(
      std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml",
      test::ideal_camera(
          {{"clock", "lockstep"},
           {"scenario", std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/pursuit.xml"}}),
      142, out.path());
  const auto& m = r["metrics"];
  EXPECT_EQ(m["evaluated_frames"].get<double>(), 601) << m.dump(2);  // 20 s at 30 Hz
  EXPECT_EQ(m["patch_acquisitions"].get<double>(), 1);
  EXPECT_GT(m["patch_rescalings"].get<double>(), 10);
  EXPECT_LE(m["gaze_error_deg_rms"].get<double>(), 0.8);
  EXPECT_GE(m["target_in_fovea_fraction"].get<double>(), 0.95);
  EXPECT_LE(std::abs(m["vergence_error_deg_final"].get<double>()), 0.25);
}

// The report's scheme (--arg target=centroid): the ZDF mask's centroid, guided by the patch
// tracker (centroid README: guide), the tracker's measurement noise 2 deg, no flow. It keeps the
// target in the fovea and prediction halves the reactive error, but its rms is above 0.5 deg
// (tracker README: the extent centroid reads this target ~0.4 deg high). Measured: predictive rms
// 0.597, max 1.90, in fovea 1.0; reactive rms 1.79, max 2.55, in fovea 0.74. (Unguided, with the
// flow in the Kalman filter and 0.4 deg of noise: predictive 0.674 / 1.19, reactive 1.76 / 3.55.)
TEST(ClosedLoop, TheReportsCentroidSchemeTracksTheSinusoidToo) {
  const Pursuit predictive = run_pursuit("centroid", "predictive", 140);
  const Pursuit reactive = run_pursuit("centroid", "reactive", 141);
  EXPECT_LE(predictive.rms_deg, 0.8);
  EXPECT_LE(predictive.max_deg, 2.0);
  EXPECT_GE(predictive.in_fovea, 0.97);
  EXPECT_LE(reactive.rms_deg, 2.2);
  EXPECT_LE(reactive.max_deg, 6.5);
  EXPECT_GE(reactive.in_fovea, 0.6);
  EXPECT_LE(predictive.rms_deg, 0.5 * reactive.rms_deg);
}

}  // namespace
}  // namespace fovea
