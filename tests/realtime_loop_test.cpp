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
// system clock. Timing varies from run to run; the bounds are about twice the measured figures
// (below). With an ideal camera (issue 5): rms 0.53-0.55 deg, max 2.1-2.8, in fovea 0.99 (before:
// the head did not move at all, its stamps were scenario time; then the Kalman loop oscillated
// until the tracker waited for each frame's joint state and the gain was 20/s).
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
  // real one does, and the head starts off the target. Until session 10 the head rendered on its
  // step thread and every delivery waited behind the next render (53-79 ms late, 216-290 frames
  // in 10 s): acquired by 1.4-7.4 s or never, rms 0.55-28.6 deg, up to 41 saccades. With the
  // render on its own thread (hal/README.md, camera timing), measured on an idle machine in seven
  // runs: acquired in 0.20-0.46 s, tracking rms 0.25-0.78 deg, whole-run rms 0.48-0.90 deg, in
  // the fovea 0.96-0.99 of the frames, 0-1 saccades, vergence rms 0.05-0.18 deg; with the second
  // core kept busy (three runs): 0.20-0.46 s, 0.31-0.38 deg, 0.55-0.79 deg, 1.00 of the tracking
  // frames. The bounds are the acquisition target and about twice those figures.
  EXPECT_GE(m["acquire_s"].get<double>(), 0) << m.dump(2);
  EXPECT_LE(m["acquire_s"].get<double>(), 1.5) << m.dump(2);
  EXPECT_LE(m["gaze_error_deg_rms_tracking"].get<double>(), 1.5) << m.dump(2);
  EXPECT_GE(m["target_in_fovea_fraction_tracking"].get<double>(), 0.85) << m.dump(2);
  EXPECT_LE(m["gaze_error_deg_rms"].get<double>(), 2.0) << m.dump(2);
  EXPECT_LE(m["vergence_error_deg_rms"].get<double>(), 0.5) << m.dump(2);
}

}  // namespace
}  // namespace fovea
