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

}  // namespace
}  // namespace fovea::evaluator
