#include "evaluator/evaluator.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace fovea::evaluator {
namespace {

using hal::Joint;
using hal::index;

// A target straight ahead and eyes that fixate it exactly (the kinematics' own fixation).
Sample fixated(double t_s, double depth_m, double vergence_offset_deg, const hal::sim::HeadKinematics& k) {
  Sample s;
  s.t_s = t_s;
  s.target_m = {0, 0, depth_m};
  const hal::sim::Fixation f = k.fixation(s.target_m);
  s.fixation_vergence_deg = f.vergence_deg;
  s.joints_deg = f.joints_deg;
  s.joints_deg[index(Joint::left_eye)] += vergence_offset_deg / 2;
  s.joints_deg[index(Joint::right_eye)] -= vergence_offset_deg / 2;
  return s;
}

TEST(Evaluator, ExactFixationScoresZeroErrorAndFullFoveaTime) {
  Config c;
  Evaluator e(c);
  hal::sim::HeadKinematics k(c.geometry);
  for (int i = 0; i < 30; ++i) e.add(fixated(i / 30.0, 1.0, 0.0, k));
  const Metrics m = e.metrics();
  EXPECT_EQ(m.samples, 30u);
  EXPECT_NEAR(m.vergence_error_deg_rms, 0, 1e-9);
  EXPECT_NEAR(m.gaze_error_deg_max, 0, 1e-6);
  EXPECT_DOUBLE_EQ(m.target_in_fovea_fraction, 1.0);
  EXPECT_DOUBLE_EQ(m.vergence_settle_s, 0.0);
}

TEST(Evaluator, SettlingAndOvershootAreMeasuredFromTheLastDepthStep) {
  Config c;
  Evaluator e(c);
  hal::sim::HeadKinematics k(c.geometry);
  const double v1 = k.fixation({0, 0, 1.0}).vergence_deg, v05 = k.fixation({0, 0, 0.5}).vergence_deg;
  const double step = v05 - v1;
  // 1 s at 1 m, then a step to 0.5 m at t = 1: the error starts at -step, overshoots by 10 % at
  // 1.2 s and is inside the band from 1.4 s on.
  for (int i = 0; i <= 60; ++i) {
    const double t = i / 30.0;
    if (t < 1.0) {
      e.add(fixated(t, 1.0, 0.0, k));
      continue;
    }
    double offset = 0;
    if (t < 1.1) offset = -step;
    else if (t < 1.2) offset = -0.5 * step;
    else if (t < 1.25) offset = 0.1 * step;
    else if (t < 1.4) offset = 0.02 * step + 0.3;
    e.add(fixated(t, 0.5, offset, k));
  }
  const Metrics m = e.metrics();
  ASSERT_GT(step, 5.0);  // so the late 0.3 degree offset stays below the 10 % overshoot
  EXPECT_NEAR(m.vergence_overshoot_pct, 10, 1e-6);
  // First frame at or after 1.4 s is 42/30 s: 0.4 s after the step.
  EXPECT_NEAR(m.vergence_settle_s, 42 / 30.0 - 1.0, 1e-9);
  EXPECT_NEAR(m.vergence_error_deg_final, 0, 1e-9);
  EXPECT_LT(m.target_in_fovea_fraction, 1.0);
}

TEST(Evaluator, GazeErrorIsTheAngleBetweenOpticalAxisAndTarget) {
  Config c;
  Evaluator e(c);
  hal::sim::HeadKinematics k(c.geometry);
  Sample s = fixated(0, 2.0, 0, k);
  s.joints_deg[index(Joint::pan)] += 3.0;  // the whole head turned 3 degrees away
  e.add(s);
  const Metrics m = e.metrics();
  EXPECT_NEAR(m.gaze_error_deg_max, 3.0, 0.2);
  EXPECT_DOUBLE_EQ(m.target_in_fovea_fraction, 0.0);  // beyond the 2 degree fovea
  EXPECT_THROW(Evaluator(Config{{}, 0.0, 2.0, 0.5}), std::invalid_argument);
}

// Fixation metrics (README "Metrics"), on synthetic runs at 30 Hz: `off` turns pan away from the
// target by that many degrees (both eyes then miss it by about as much), `jumps` is the ground
// truth's jump count.
class FixationMetrics : public ::testing::Test {
 protected:
  void add(double t_s, double off_deg, unsigned jumps = 0, double vergence_offset_deg = 0,
           double depth_m = 1.0, bool occluded = false) {
    Sample s = fixated(t_s, depth_m, vergence_offset_deg, kinematics_);
    s.joints_deg[index(Joint::pan)] += off_deg;
    s.target_jumps = jumps;
    s.target_occluded = occluded;
    evaluator_.add(s);
  }
  // Frames i0 .. i1 - 1 at 30 Hz.
  template <class F>
  void frames(int i0, int i1, F&& f) {
    for (int i = i0; i < i1; ++i) f(i / 30.0);
  }
  Config config_;
  Evaluator evaluator_{config_};
  hal::sim::HeadKinematics kinematics_{config_.geometry};
};

TEST_F(FixationMetrics, AcquiredWhenTheTargetStaysInTheFoveaForTheHoldTime) {
  // Off by 5 deg, in the fovea for 0.2 s (shorter than hold_s: not acquired), off, then fixated
  // from t = 1 s.
  frames(0, 6, [&](double t) { add(t, 5); });
  frames(6, 12, [&](double t) { add(t, 0); });
  frames(12, 30, [&](double t) { add(t, 5); });
  frames(30, 90, [&](double t) { add(t, 0); });
  const Metrics m = evaluator_.metrics();
  EXPECT_NEAR(m.acquire_s, 1.0, 1e-9);
  EXPECT_EQ(m.jumps, 0u);
  EXPECT_EQ(m.refixation_s_median, Metrics::kNever);
  EXPECT_EQ(m.tracking_samples, 60u);  // only after acquisition
  EXPECT_NEAR(m.gaze_error_deg_rms_tracking, 0, 1e-6);
  EXPECT_DOUBLE_EQ(m.target_in_fovea_fraction_tracking, 1.0);
  EXPECT_NEAR(m.target_in_fovea_fraction, 66.0 / 90, 1e-12);  // the whole run, as before
  EXPECT_EQ(m.losses, 0u);
}

TEST_F(FixationMetrics, NeverAcquiredLeavesTheTrackingMetricsUnmeasured) {
  frames(0, 90, [&](double t) { add(t, 5); });
  // In the fovea for less than hold_s at the very end: not acquired either.
  frames(90, 97, [&](double t) { add(t, 0); });
  const Metrics m = evaluator_.metrics();
  EXPECT_EQ(m.acquire_s, Metrics::kNever);
  EXPECT_EQ(m.tracking_samples, 0u);
  EXPECT_EQ(m.gaze_error_deg_rms_tracking, Metrics::kNever);
  EXPECT_EQ(m.target_in_fovea_fraction_tracking, Metrics::kNever);
  EXPECT_EQ(m.vergence_error_deg_rms_tracking, Metrics::kNever);
}

TEST_F(FixationMetrics, AJumpRefixatedAndOneNot) {
  frames(0, 30, [&](double t) { add(t, 0); });
  // Jump 1 at t = 1 s: off until 1.4 s, then fixated (re-fixation 0.4 s).
  frames(30, 42, [&](double t) { add(t, 8, 1); });
  frames(42, 60, [&](double t) { add(t, 0, 1); });
  // Jump 2 at t = 2 s: never fixated again (a failure), and after its 0.5 s transient the
  // tracking samples out of the fovea for 0.67 s are a loss.
  frames(60, 96, [&](double t) { add(t, 8, 2); });
  const Metrics m = evaluator_.metrics();
  EXPECT_NEAR(m.acquire_s, 0, 1e-12);
  EXPECT_EQ(m.jumps, 2u);
  ASSERT_EQ(m.refixations_s.size(), 2u);
  EXPECT_NEAR(m.refixations_s[0], 0.4, 1e-9);
  EXPECT_EQ(m.refixations_s[1], Metrics::kNever);
  EXPECT_NEAR(m.refixation_s_median, 0.4, 1e-9);
  EXPECT_NEAR(m.refixation_s_max, 0.4, 1e-9);
  EXPECT_EQ(m.refixations_failed, 1u);
  // Tracking: 0-1 s, 1.5-2 s (fixated), 2.5-3.2 s (off): 30 + 15 + 21 samples.
  EXPECT_EQ(m.tracking_samples, 66u);
  EXPECT_NEAR(m.target_in_fovea_fraction_tracking, 45.0 / 66, 1e-12);
  EXPECT_GT(m.gaze_error_deg_max_tracking, 7);
  EXPECT_EQ(m.losses, 1u);
}

TEST_F(FixationMetrics, ALossIsAStretchOutOfTheFoveaLongerThanHalfASecond) {
  frames(0, 30, [&](double t) { add(t, 0); });
  frames(30, 42, [&](double t) { add(t, 4); });  // 0.37 s from first to last: not a loss
  frames(42, 60, [&](double t) { add(t, 0); });
  frames(60, 84, [&](double t) { add(t, 4); });  // 0.77 s: a loss
  frames(84, 120, [&](double t) { add(t, 0); });
  const Metrics m = evaluator_.metrics();
  EXPECT_EQ(m.losses, 1u);
  EXPECT_EQ(m.tracking_samples, 120u);
  EXPECT_NEAR(m.target_in_fovea_fraction_tracking, 84.0 / 120, 1e-12);
  EXPECT_NEAR(m.gaze_error_deg_rms_tracking, m.gaze_error_deg_rms, 1e-12);
}

TEST_F(FixationMetrics, VergenceTrackingLeavesOutDepthStepTransientsAndOcclusionsAreCounted) {
  // A depth step from 1 m to 0.6 m at t = 1 s, the vergence 1.5 deg behind for 0.3 s (each eye
  // 0.75 deg off: still in the fovea), occluded for 0.2 s at t = 2 s.
  frames(0, 30, [&](double t) { add(t, 0); });
  frames(30, 39, [&](double t) { add(t, 0, 0, -1.5, 0.6); });
  frames(39, 60, [&](double t) { add(t, 0, 0, 0, 0.6); });
  frames(60, 66, [&](double t) { add(t, 0, 0, 0, 0.6, true); });
  frames(66, 90, [&](double t) { add(t, 0, 0, 0, 0.6); });
  const Metrics m = evaluator_.metrics();
  EXPECT_GT(m.vergence_error_deg_rms, 0.4);
  EXPECT_NEAR(m.vergence_error_deg_rms_tracking, 0, 1e-9);
  EXPECT_DOUBLE_EQ(m.target_in_fovea_fraction_tracking, 1.0);
  EXPECT_EQ(m.occluded_frames, 6u);
}

TEST_F(FixationMetrics, TheGazeLeavesOutADepthStepsTransientButNotARampsOrWhatFollows) {
  // 1 m -> 2 m in one frame at t = 1 s, the gaze 3 deg off for 0.3 s (the eyes' direction to the
  // target jumped); then a ramp 2 m -> 0.8 m over 1 s from t = 2 s (1.2 m/s), the gaze 1 deg off
  // during it; 3 deg off again from t = 3.8 s (0.1 s: no loss).
  frames(0, 30, [&](double t) { add(t, 0); });
  frames(30, 39, [&](double t) { add(t, 3, 0, 0, 2.0); });
  frames(39, 60, [&](double t) { add(t, 0, 0, 0, 2.0); });
  frames(60, 90, [&](double t) { add(t, 1, 0, 0, 2.0 - 1.2 * (t - 2.0)); });
  frames(90, 114, [&](double t) { add(t, 0, 0, 0, 0.8); });
  frames(114, 117, [&](double t) { add(t, 3, 0, 0, 0.8); });
  frames(117, 120, [&](double t) { add(t, 0, 0, 0, 0.8); });
  const Metrics m = evaluator_.metrics();
  EXPECT_EQ(m.depth_steps, 1u);
  EXPECT_EQ(m.jumps, 0u);
  EXPECT_EQ(m.tracking_samples, 120u - 15u);  // the step's 0.5 s
  // What is left: the ramp's 30 frames about 1 deg off and the 3 frames 3 deg off at 3.8 s.
  const double expected = std::sqrt((30 * 1.0 + 3 * 9.0) / 105.0);
  EXPECT_NEAR(m.gaze_error_deg_rms_tracking, expected, 0.05);
  EXPECT_NEAR(m.target_in_fovea_fraction_tracking, 102.0 / 105, 1e-12);
  Config slow = config_;
  slow.depth_step_m_s = 1.0;  // now the ramp is steps too
  Evaluator e(slow);
  for (int i = 0; i < 90; ++i) {
    const double t = i / 30.0;
    e.add(fixated(t, i < 30 ? 1.0 : (i < 60 ? 2.0 : 2.0 - 1.2 * (t - 2.0)), 0, kinematics_));
  }
  EXPECT_EQ(e.metrics().depth_steps,
            1u + 29u);  // the step and each frame of the ramp after its first
}

}  // namespace
}  // namespace fovea::evaluator
