// The default tracking graph as `fovea run config/sim_tracking.xml` runs it, on the system clock
// (not lockstep). Its own test binary, run alone (RUN_SERIAL): a closed loop on wall-clock time
// depends on the machine's load, and tests beside it on 2 cores made it oscillate.
#include <gtest/gtest.h>

#include "graph_runs.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using test::run_to_end;

// The head renders at 30 Hz of wall time whatever the vision side does, and stamps with the
// system clock. Timing varies from run to run, so the bounds are loose. With an ideal camera
// (issue 5): rms 0.53-0.55 deg, max 2.1-2.8, in fovea 0.99 (before: the head did not move at all,
// its stamps were scenario time; then the Kalman loop oscillated until the tracker waited for each
// frame's joint state and the gain was 20/s).
TEST(RealtimeLoop, TheDefaultGraphTracksOnTheSystemClock) {
#if defined(__SANITIZE_ADDRESS__)
  // ASan makes every step 2-3x slower, so the loop runs with more delay than the graph is tuned
  // for (measured: vergence rms 0.57 deg); the lockstep closed-loop tests cover the sanitizer
  // build.
  GTEST_SKIP() << "a sanitizer build does not run in real time";
#endif
  test::TempDir out;
  const auto r =
      run_to_end(std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml", {}, 143, out.path());
  const auto& m = r["metrics"];
  // ~300 frames at 30 Hz in 10 s. A machine that cannot render and process them in real time (a
  // sanitizer build) runs another loop, at a lower rate: not this test's.
  const double frames = m["evaluated_frames"].get<double>();
  if (frames < 250)
    GTEST_SKIP() << "the head rendered " << frames << " frames in 10 s, not ~300: "
                 << "this machine did not keep up with real time";
  // The first template, and after a loss another from a search of the pair (never the centre).
  EXPECT_GE(m["patch_acquisitions"].get<double>(), 1);
  EXPECT_LE(m["patch_acquisitions"].get<double>(), 3);

  // Issue 10: the simulated camera delivers 40 ms after the exposure (5 ms jitter, 1 % lost), as a
  // real one does. On the system clock the loop is far from lockstep's 0.21 deg (fixation_test):
  // catch-up saccades, and the camera delivers 53-64 ms late (the render shares sim_head's tick).
  // Measured on an idle machine, seven runs: fixated by 1.4-7.4 s (the target moves at 31 deg/s
  // from the start), then rms 0.55-3.0 deg, 3 to 17 saccades, vergence rms 0.11-1.46 deg. The
  // bounds say that the loop closes and does not run away, not how well it tracks: issue 10 keeps
  // the system clock's targets open (bench/scenario_suite measures them).
  EXPECT_GE(m["acquire_s"].get<double>(), 0) << m.dump(2);
  EXPECT_LE(m["acquire_s"].get<double>(), 9.0) << m.dump(2);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 6.0) << m.dump(2);
  // 0.267 once on an idle machine (session 6), within the spread of the runs above.
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.2);
  EXPECT_LE(m["gaze_error_deg_rms"].get<double>(), 10.0);
  EXPECT_LE(m["vergence_error_deg_rms"].get<double>(), 3.0);
}

}  // namespace
}  // namespace fovea
