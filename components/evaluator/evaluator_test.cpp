#include "evaluator/evaluator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

namespace fovea::evaluator {
namespace {

using hal::Joint;
using hal::index;

// --- The definitions, over a whole run held in memory ---------------------------------------
// The evaluator computes its metrics as frames come (Score); this is each metric as README
// "Metrics" defines it, over all the records at once (the evaluator's own code until it streamed),
// for the streaming score to be checked against.

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void fixation_metrics(const Config& config, const std::vector<Record>& records,
                      const std::vector<double>& range,
                      const std::vector<double>& fixation_vergence, Metrics& m) {
  const std::size_t n = records.size();
  // held_until[i]: the last time of the stretch of in-fovea samples that starts at i (or -inf), so
  // "stays in the fovea for hold_s from sample i" is held_until[i] - t_i >= hold_s.
  std::vector<double> held_until(n, -INFINITY);
  for (std::size_t i = n; i-- > 0;) {
    if (!records[i].in_fovea) continue;
    held_until[i] = i + 1 < n && records[i + 1].in_fovea ? held_until[i + 1] : records[i].t_s;
  }
  // A small tolerance: frame stamps in whole nanoseconds make 9 frames at 30 Hz 0.29999... s.
  auto held = [&](std::size_t i) { return held_until[i] - records[i].t_s >= config.hold_s - 1e-6; };

  std::size_t acquired = n;
  for (std::size_t i = 0; i < n && acquired == n; ++i) {
    if (held(i)) acquired = i;
  }
  if (acquired < n) m.acquire_s = records[acquired].t_s - records.front().t_s;

  // Jumps: where the ground truth's count goes up. Each is re-fixated at the first sample after it,
  // before the next jump, from which the target stays in the fovea for hold_s.
  std::vector<std::size_t> jump_at;
  for (std::size_t i = 1; i < n; ++i) {
    if (records[i].target_jumps > records[i - 1].target_jumps) jump_at.push_back(i);
  }
  m.jumps = jump_at.size();
  std::vector<double> refixated;
  for (std::size_t k = 0; k < jump_at.size(); ++k) {
    const std::size_t end = k + 1 < jump_at.size() ? jump_at[k + 1] : n;
    double r = Metrics::kNever;
    for (std::size_t i = jump_at[k]; i < end && r < 0; ++i) {
      if (held(i)) r = records[i].t_s - records[jump_at[k]].t_s;
    }
    m.refixations_s.push_back(r);
    if (r < 0)
      ++m.refixations_failed;
    else
      refixated.push_back(r);
  }
  if (!refixated.empty()) {
    m.refixation_s_median = median_of(refixated);
    m.refixation_s_max = *std::max_element(refixated.begin(), refixated.end());
  }

  // Transients: [t, t + transient_s) after each jump and each step of the target's distance (the
  // eyes' direction to it jumps too); for vergence also after each step of the fixation vergence.
  std::vector<std::size_t> gaze_steps = jump_at;
  for (std::size_t i = 1; i < n; ++i) {
    const double dt = records[i].t_s - records[i - 1].t_s;
    if (dt > 0 && std::abs(range[i] - range[i - 1]) > config.depth_step_m_s * dt) {
      gaze_steps.push_back(i);
      ++m.depth_steps;
    }
  }
  auto within = [&](const std::vector<std::size_t>& starts, double t) {
    for (std::size_t i : starts) {
      const double t0 = records[i].t_s;
      if (t >= t0 && t < t0 + config.transient_s) return true;
    }
    return false;
  };
  // The vergence's: each step of the fixation vergence, and the acquisition (the vergence's
  // approach to the depth of the target it has just fixated).
  std::vector<std::size_t> depth_steps;
  if (acquired < n) depth_steps.push_back(acquired);
  for (std::size_t i = 1; i < n; ++i) {
    if (std::abs(fixation_vergence[i] - fixation_vergence[i - 1]) > config.step_threshold_deg) {
      depth_steps.push_back(i);
    }
  }
  double sum_g = 0, max_g = 0, sum_v = 0;
  std::size_t in_fovea = 0, vergence_samples = 0;
  bool out = false;  // in a stretch of tracking samples out of the fovea
  double out_since = 0, out_last = 0;
  auto end_stretch = [&] {
    if (out && out_last - out_since > config.loss_s) ++m.losses;
    out = false;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const Record& r = records[i];
    m.occluded_frames += r.target_occluded;
    if (i < acquired || within(gaze_steps, r.t_s)) {
      end_stretch();  // a jump's transient breaks a stretch: the jump is scored by re-fixation
      continue;
    }
    ++m.tracking_samples;
    sum_g += r.gaze_error_deg * r.gaze_error_deg;
    max_g = std::max(max_g, r.gaze_error_deg);
    if (r.in_fovea) {
      ++in_fovea;
      end_stretch();
    } else {
      if (!out) out_since = r.t_s;
      out = true;
      out_last = r.t_s;
    }
    if (!within(depth_steps, r.t_s)) {
      sum_v += r.vergence_error_deg * r.vergence_error_deg;
      ++vergence_samples;
    }
  }
  end_stretch();
  if (m.tracking_samples > 0) {
    const auto t = static_cast<double>(m.tracking_samples);
    m.gaze_error_deg_rms_tracking = std::sqrt(sum_g / t);
    m.gaze_error_deg_max_tracking = max_g;
    m.target_in_fovea_fraction_tracking = static_cast<double>(in_fovea) / t;
  }
  if (vergence_samples > 0) {
    m.vergence_error_deg_rms_tracking = std::sqrt(sum_v / static_cast<double>(vergence_samples));
  }
}

Metrics reference_metrics(const Config& config, const std::vector<Record>& records) {
  std::vector<double> fixation_vergence, range;
  for (const Record& r : records) {
    fixation_vergence.push_back(r.fixation_vergence_deg);
    range.push_back(r.target_range_m);
  }
  Metrics m;
  m.samples = records.size();
  if (records.empty()) return m;
  double sum_v = 0, sum_g = 0;
  std::size_t in_fovea = 0;
  for (const Record& r : records) {
    sum_v += r.vergence_error_deg * r.vergence_error_deg;
    sum_g += r.gaze_error_deg * r.gaze_error_deg;
    m.gaze_error_deg_max = std::max(m.gaze_error_deg_max, r.gaze_error_deg);
    // In the fovea: both eyes, not their mean, have the target within the radius.
    if (r.in_fovea) ++in_fovea;
  }
  const auto n = static_cast<double>(records.size());
  m.vergence_error_deg_rms = std::sqrt(sum_v / n);
  m.gaze_error_deg_rms = std::sqrt(sum_g / n);
  m.vergence_error_deg_final = records.back().vergence_error_deg;
  m.target_in_fovea_fraction = static_cast<double>(in_fovea) / n;

  // The last step of the fixation vergence (a target jump in depth), or the start.
  std::size_t step = 0;
  for (std::size_t i = 1; i < fixation_vergence.size(); ++i) {
    if (std::abs(fixation_vergence[i] - fixation_vergence[i - 1]) > config.step_threshold_deg)
      step = i;
  }
  const double t_step = records[step].t_s;
  std::size_t last_outside = records.size();  // none
  for (std::size_t i = step; i < records.size(); ++i) {
    if (std::abs(records[i].vergence_error_deg) >= config.settle_band_deg) last_outside = i;
  }
  if (last_outside == records.size()) {
    m.vergence_settle_s = 0;
  } else if (last_outside + 1 < records.size()) {
    m.vergence_settle_s = records[last_outside + 1].t_s - t_step;
  }
  if (step > 0) {
    const double before = fixation_vergence[step - 1], after = fixation_vergence[step];
    const double size = after - before, sign = size > 0 ? 1.0 : -1.0;
    double worst = 0;
    for (std::size_t i = step; i < records.size(); ++i) {
      worst = std::max(worst, (records[i].vergence_deg - fixation_vergence[i]) * sign);
    }
    m.vergence_overshoot_pct = 100.0 * worst / std::abs(size);
  }
  fixation_metrics(config, records, range, fixation_vergence, m);
  return m;
}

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

TEST_F(FixationMetrics, VergenceTrackingLeavesOutTheApproachAfterAcquisition) {
  // The head starts verged 3 deg off the target's depth, and fixates it (each eye within the
  // fovea) from t = 0.2 s; the vergence closes the rest of its error over the next 0.3 s
  // (1.2 deg, then 0.4), and holds 0.1 deg from 0.5 s on. Counted from the acquisition, the
  // approach would make the vergence RMS 0.34 deg; it is a transient, as after a depth step.
  frames(0, 6, [&](double t) { add(t, 5, 0, -3.0); });
  frames(6, 12, [&](double t) { add(t, 0, 0, -1.2); });
  frames(12, 15, [&](double t) { add(t, 0, 0, -0.4); });
  frames(15, 90, [&](double t) { add(t, 0, 0, 0.1); });
  const Metrics m = evaluator_.metrics();
  EXPECT_NEAR(m.acquire_s, 0.2, 1e-9);
  EXPECT_EQ(m.tracking_samples, 84u);
  // [0.2, 0.7) s left out: 0.1 deg over the frames from 0.7 s.
  EXPECT_NEAR(m.vergence_error_deg_rms_tracking, 0.1, 1e-9);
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

// --- Streaming: the same metrics in constant memory ------------------------------------------

// A random run of records at about 30 Hz: stretches in and out of the fovea of random lengths,
// jumps, steps and ramps of the target's distance and of the fixation vergence, vergence errors
// about the settling band, occlusions.
std::vector<Record> random_run(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int frames = 1 + static_cast<int>(u(rng) * 600);
  const double p_switch = 0.02 + 0.3 * u(rng);  // in or out of the fovea
  std::vector<Record> run;
  double t = u(rng), range = 0.5 + 2.5 * u(rng), fixation_vergence = 3 + 10 * u(rng);
  double ramp = 0;
  unsigned jumps = 0;
  bool in = u(rng) < 0.5;
  for (int i = 0; i < frames; ++i) {
    t += (0.8 + 0.4 * u(rng)) / 30.0;
    if (u(rng) < p_switch) in = !in;
    if (u(rng) < 0.02) ++jumps;
    if (u(rng) < 0.02) range = 0.5 + 2.5 * u(rng);  // a step
    if (u(rng) < 0.02) ramp = u(rng) < 0.5 ? 0.0 : 6.0 * (u(rng) - 0.5) / 30.0;
    range = std::clamp(range + ramp, 0.5, 3.0);
    if (u(rng) < 0.02) fixation_vergence += 4.0 * (u(rng) - 0.5);
    const double gaze = in ? 1.9 * u(rng) : 2.0 + 10 * u(rng);
    const double verr = (u(rng) < 0.7 ? 0.3 : 3.0) * (u(rng) - 0.5);
    run.push_back({t, fixation_vergence + verr, verr, gaze, gaze + 0.1 * u(rng), 0, 0, 10 * u(rng),
                   5 * u(rng), 10 * u(rng), 5 * u(rng), in, jumps, u(rng) < 0.05, fixation_vergence,
                   range});
  }
  return run;
}

void expect_same(const Metrics& a, const Metrics& b) {
  EXPECT_EQ(a.samples, b.samples);
  EXPECT_EQ(a.vergence_error_deg_final, b.vergence_error_deg_final);
  EXPECT_EQ(a.vergence_error_deg_rms, b.vergence_error_deg_rms);
  EXPECT_EQ(a.vergence_settle_s, b.vergence_settle_s);
  EXPECT_EQ(a.vergence_overshoot_pct, b.vergence_overshoot_pct);
  EXPECT_EQ(a.gaze_error_deg_rms, b.gaze_error_deg_rms);
  EXPECT_EQ(a.gaze_error_deg_max, b.gaze_error_deg_max);
  EXPECT_EQ(a.target_in_fovea_fraction, b.target_in_fovea_fraction);
  EXPECT_EQ(a.acquire_s, b.acquire_s);
  EXPECT_EQ(a.jumps, b.jumps);
  EXPECT_EQ(a.depth_steps, b.depth_steps);
  EXPECT_EQ(a.refixation_s_median, b.refixation_s_median);
  EXPECT_EQ(a.refixation_s_max, b.refixation_s_max);
  EXPECT_EQ(a.refixations_failed, b.refixations_failed);
  EXPECT_EQ(a.refixations_s, b.refixations_s);
  EXPECT_EQ(a.tracking_samples, b.tracking_samples);
  EXPECT_EQ(a.gaze_error_deg_rms_tracking, b.gaze_error_deg_rms_tracking);
  EXPECT_EQ(a.gaze_error_deg_max_tracking, b.gaze_error_deg_max_tracking);
  EXPECT_EQ(a.target_in_fovea_fraction_tracking, b.target_in_fovea_fraction_tracking);
  EXPECT_EQ(a.vergence_error_deg_rms_tracking, b.vergence_error_deg_rms_tracking);
  EXPECT_EQ(a.losses, b.losses);
  EXPECT_EQ(a.occluded_frames, b.occluded_frames);
}

TEST(Score, AsFramesComeEqualsTheDefinitionsOverTheWholeRun) {
  std::mt19937 rng(20261222);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int acquired = 0, refixated = 0, failed = 0, lost = 0;
  for (int run = 0; run < 400; ++run) {
    SCOPED_TRACE("run " + std::to_string(run));
    Config c;
    c.hold_s = 0.6 * u(rng);
    c.transient_s = u(rng);
    c.loss_s = u(rng);
    c.depth_step_m_s = 0.5 + 5 * u(rng);
    const std::vector<Record> records = random_run(rng);
    Score score(c);
    for (std::size_t i = 0; i < records.size(); ++i) {
      score.add(records[i]);
      // At any point the metrics are those of the run so far.
      if (i % 97 == 0) {
        expect_same(score.finish(),
                    reference_metrics(c, {records.begin(), records.begin() + i + 1}));
      }
    }
    const Metrics m = score.finish();
    expect_same(m, reference_metrics(c, records));
    acquired += m.acquire_s >= 0;
    refixated += static_cast<int>(m.jumps - m.refixations_failed);
    failed += static_cast<int>(m.refixations_failed);
    lost += m.losses > 0;
  }
  // The random runs reach every case the definitions have.
  EXPECT_GT(acquired, 100);
  EXPECT_GT(refixated, 100);
  EXPECT_GT(failed, 50);
  EXPECT_GT(lost, 50);
}

TEST(Series, ARunOfAnyLengthIsPlottedInAtMostItsPointsAndKeepsItsSpikes) {
  Series series;
  Record r{};
  const int frames = 1'000'000;  // 9 h 16 min at 30 Hz
  for (int i = 0; i < frames; ++i) {
    r.t_s = i / 30.0;
    r.gaze_error_deg = i == 777'777 ? 30.0 : 0.1;
    r.vergence_error_deg = i == 123'456 ? -4.0 : 0.05;
    r.gaze_azimuth_deg = std::sin(r.t_s);
    series.add(r);
    if (i % 1000 == 0) {
      ASSERT_LE(series.points().size(), Series::kMaxPoints);
    }
  }
  const auto points = series.points();
  EXPECT_GT(points.size(), Series::kMaxPoints / 2);
  EXPECT_EQ(points.front().t_s, 0.0);
  double gaze = 0, vergence = 0;
  for (const auto& p : points) {
    gaze = std::max(gaze, p.gaze_error_deg);
    vergence = std::min(vergence, p.vergence_error_deg);
  }
  EXPECT_EQ(gaze, 30.0);  // one frame in a million, still in the plot
  EXPECT_EQ(vergence, -4.0);
  // Each point is its first frame's angles: a point every `stride` frames.
  EXPECT_EQ(points[1].t_s, series.stride() / 30.0);
  // Short runs, frame by frame.
  Series short_run;
  for (int i = 0; i < 300; ++i) short_run.add(r);
  EXPECT_EQ(short_run.points().size(), 300u);
  EXPECT_EQ(short_run.stride(), 1u);
}

TEST(Evaluator, RunCsvIsWrittenAsTheFramesComeAndABadPathIsNamed) {
  const std::string dir = ::testing::TempDir() + "/evaluator_csv";
  std::filesystem::create_directories(dir);
  Config c;
  Evaluator e(c);
  e.stream_csv(dir + "/run.csv");
  hal::sim::HeadKinematics k(c.geometry);
  for (int i = 0; i < 100; ++i) e.add(fixated(i / 30.0, 1.0, i < 10 ? 1.0 : 0.0, k));
  auto lines = [&] {
    std::ifstream in(dir + "/run.csv");
    std::string line;
    int n = 0;
    while (std::getline(in, line)) ++n;
    return n;
  };
  e.write_outputs(dir);
  EXPECT_EQ(lines(), 101);  // the header and a line per frame
  EXPECT_TRUE(std::filesystem::exists(dir + "/gaze.png"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/vergence_error.png"));
  try {
    e.stream_csv("/nonexistent-dir/run.csv");
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& err) {
    EXPECT_NE(std::string(err.what()).find("/nonexistent-dir/run.csv"), std::string::npos);
  }
}

}  // namespace
}  // namespace fovea::evaluator
