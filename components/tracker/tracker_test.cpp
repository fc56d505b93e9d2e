#include "tracker/tracker.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <new>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

#include "allocation_counter.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/sim_head_motors.hpp"

// Allocations are counted by tests/support/allocation_counter (linked into this test).

namespace fovea::tracker {
namespace {

using hal::index;
using hal::Joint;
constexpr double kRad = std::numbers::pi / 180.0;
constexpr double kFocalPx = 534.0;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kFrameNs = 33'333'333;

TEST(TrackerConfig, RejectsOutOfRangeParametersByName) {
  Config c;
  c.saccade_threshold_deg = -1.0;
  try {
    Tracker t(c);
    FAIL() << "accepted saccade_threshold_deg = -1";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'saccade_threshold_deg' = -1 is out of range [0, 180]"),
              std::string::npos)
        << e.what();
  }
  c = Config{};
  c.tilt_max_deg = -40.0;
  EXPECT_THROW(Tracker{c}, std::invalid_argument);
  c = Config{};
  c.mode = static_cast<Mode>(7);
  EXPECT_THROW(Tracker{c}, std::invalid_argument);
  c = Config{};
  c.camera_offset_m = 1.5;
  EXPECT_THROW(Tracker{c}, std::invalid_argument);
  c = Config{};
  c.baseline_m = 0.0;
  EXPECT_THROW(Tracker{c}, std::invalid_argument);
}

// Target direction over time, deg and deg/s.
struct TargetMotion {
  double az_amplitude_deg = 10.0, el_amplitude_deg = 0.0, frequency_hz = 0.5;
  double az_offset_deg = 0.0, el_offset_deg = 0.0;
  double step_s = 1e9, az_step_deg = 0.0;  // a jump in azimuth at step_s
  double az(double t) const {
    return az_offset_deg + (t >= step_s ? az_step_deg : 0.0) +
           az_amplitude_deg * std::sin(2 * std::numbers::pi * frequency_hz * t);
  }
  double el(double t) const {
    return el_offset_deg + el_amplitude_deg * std::cos(2 * std::numbers::pi * frequency_hz * t);
  }
  double az_rate(double t) const {
    const double w = 2 * std::numbers::pi * frequency_hz;
    return az_amplitude_deg * w * std::cos(w * t);
  }
  double el_rate(double t) const {
    const double w = 2 * std::numbers::pi * frequency_hz;
    return -el_amplitude_deg * w * std::sin(w * t);
  }
};

struct LoopResult {
  double rms_deg = 0.0;
  double max_deg = 0.0;
  int saccades = 0;
  double first_saccade_s = -1.0;
  double last_error_deg = 0.0;
  Phase last_phase = Phase::idle;
};

// Where the target is in the cyclopean image (the mean of both eyes' projections, px from the
// image centre, x right, y down) for joints q, by the simulated head's exact kinematics.
Eigen::Vector2d project(const hal::sim::HeadKinematics& kin, const hal::PerJoint<double>& q,
                        const Eigen::Vector3d& point_m) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (bool left : {true, false}) {
    const Eigen::Vector3d pc = kin.camera_pose(q, left).inverse() * point_m;
    sum += kFocalPx * Eigen::Vector2d(pc.x() / pc.z(), pc.y() / pc.z());
  }
  return sum / 2.0;
}

// Closed loop on the simulated servo (200 deg/s, 2000 deg/s², 10 ms latency) and the simulated
// head's kinematics (eyes 0.15 m above and 0.07 m ahead of the pan axis, verged on the target at
// 1 m). The centroid and the flow are the target's projection and its rate of change for the
// joints at the image time (1 px, 5 px/s noise), delivered `latency_frames` after the image.
// Images at 30 Hz, commands at 100 Hz and on each observation; pursuit commands velocities,
// saccades positions. Gaze error: the target's angle off the cyclopean optical axis, sampled
// every ms in [from_s, to_s].
LoopResult run_loop(const Config& config, const TargetMotion& motion, double latency_frames,
                    double from_s, double to_s) {
  const hal::sim::HeadKinematics kin{hal::sim::HeadGeometry{}};
  const auto target_at = [&](double t) {
    return hal::sim::point_from_direction({motion.az(t), motion.el(t), 1.0});
  };
  // Start fixating the target's first position; the eyes stay verged at 1 m.
  hal::sim::ServoConfig servo;
  servo.initial_position_deg = kin.fixation(target_at(0.0)).joints_deg;
  hal::sim::SimHeadMotors motors(servo);
  Tracker tracker(config);
  std::mt19937 rng(11);
  std::normal_distribution<double> centroid_noise(0.0, 1.0), flow_noise(0.0, 5.0);
  const auto latency_ns = static_cast<std::int64_t>(latency_frames * kFrameNs);
  std::deque<std::pair<std::int64_t, Observation>> in_flight;
  LoopResult r;
  double sum2 = 0.0;
  int n = 0;
  std::int64_t next_frame = 0;
  const auto end_ns = static_cast<std::int64_t>(to_s * 1e9);
  for (std::int64_t t = 0; t <= end_ns; t += kMs) {
    motors.update(t);
    const double ts = t * 1e-9;
    const hal::HeadState state = motors.state();
    hal::PerJoint<double> q, q_rate;
    for (Joint j : hal::kAllJoints) {
      q[index(j)] = state.joints[index(j)].position_deg;
      q_rate[index(j)] = state.joints[index(j)].velocity_deg_s;
    }
    Gaze now;
    now.pan_deg = q[index(Joint::pan)];
    now.tilt_deg = q[index(Joint::tilt)];
    now.version_deg = (q[index(Joint::left_eye)] + q[index(Joint::right_eye)]) / 2.0;
    now.pan_velocity_deg_s = q_rate[index(Joint::pan)];
    now.tilt_velocity_deg_s = q_rate[index(Joint::tilt)];
    const Eigen::Vector2d seen = project(kin, q, target_at(ts));
    if (t >= next_frame) {  // an image: what the centroid and flow will say about it
      constexpr double kDt = 1e-3;
      hal::PerJoint<double> q_next = q;
      for (std::size_t j = 0; j < q.size(); ++j) q_next[j] += q_rate[j] * kDt;
      const Eigen::Vector2d slip = (project(kin, q_next, target_at(ts + kDt)) - seen) / kDt;
      Observation o;
      o.image_stamp_ns = t;
      o.gaze = now;
      o.target_valid = true;
      o.centroid_x_px = seen.x() + centroid_noise(rng);
      o.centroid_y_px = seen.y() + centroid_noise(rng);
      o.flow_valid = true;
      o.flow_x_px_s = slip.x() + flow_noise(rng);
      o.flow_y_px_s = slip.y() + flow_noise(rng);
      in_flight.emplace_back(t + latency_ns, o);
      next_frame += kFrameNs;
    }
    bool fresh = false;
    while (!in_flight.empty() && in_flight.front().first <= t) {
      tracker.observe(in_flight.front().second);
      in_flight.pop_front();
      fresh = true;
    }
    if (fresh || t % (10 * kMs) == 0) {
      const Command c = tracker.command(now, t);
      r.last_phase = c.phase;
      if (c.saccade_started) {
        if (r.saccades++ == 0) r.first_saccade_s = ts;
      }
      if (c.phase == Phase::saccade) {
        motors.command_position(Joint::pan, c.pan_deg, t);
        motors.command_position(Joint::tilt, c.tilt_deg, t);
      } else if (c.phase == Phase::pursuit) {
        motors.command_velocity(Joint::pan, c.pan_velocity_deg_s, t);
        motors.command_velocity(Joint::tilt, c.tilt_velocity_deg_s, t);
      }
    }
    if (ts >= from_s) {
      const double e =
          std::hypot(std::atan(seen.x() / kFocalPx), std::atan(seen.y() / kFocalPx)) / kRad;
      sum2 += e * e;
      ++n;
      r.max_deg = std::max(r.max_deg, e);
      r.last_error_deg = e;
    }
  }
  r.rms_deg = std::sqrt(sum2 / n);
  return r;
}

TEST(Tracker, PredictionHalvesThePursuitErrorOnASinusoid) {
  const TargetMotion motion;  // ±10° at 0.5 Hz in azimuth: up to 31 deg/s, 99 deg/s²
  // Error over three periods after a 2 s start-up.
  for (const double latency_frames : {1.0, 2.0}) {
    for (const Model model : {Model::constant_acceleration, Model::constant_velocity}) {
      Config predictive;
      predictive.model = model;
      Config reactive = predictive;
      reactive.mode = Mode::reactive;
      const LoopResult p = run_loop(predictive, motion, latency_frames, 2.0, 8.0);
      const LoopResult q = run_loop(reactive, motion, latency_frames, 2.0, 8.0);
      const char* name =
          model == Model::constant_velocity ? "constant velocity" : "constant acceleration";
      std::printf(
          "latency %.0f frame(s), %s: predictive RMS %.3f deg max %.3f deg; reactive RMS "
          "%.3f deg max %.3f deg; saccades %d / %d\n",
          latency_frames, name, p.rms_deg, p.max_deg, q.rms_deg, q.max_deg, p.saccades, q.saccades);
      EXPECT_LE(p.rms_deg, 0.5 * q.rms_deg) << latency_frames << " " << name;
      EXPECT_EQ(p.saccades, 0) << latency_frames << " " << name;
      // The constant-velocity model cannot extrapolate the sinusoid's curvature over two
      // frames (RMS 0.62 deg there): it is held to the bounds at one frame only.
      if (model == Model::constant_acceleration || latency_frames == 1.0) {
        EXPECT_LE(p.rms_deg, 0.5) << latency_frames << " " << name;
        EXPECT_LE(p.max_deg, 2.0) << latency_frames << " " << name;
      }
    }
  }
}

// Cameras 0.07 m in front of the tilt axis, a target fixed at 0.63 m straight ahead: tilting the
// head up by 2 deg moves the cameras up by 0.07 m x 2 deg as well, so the target appears
// (1 + 0.07 / 0.63) x 2 deg lower, not 2 deg. Divided by that parallax, the image offset says
// where the target is: its direction stays where it was. Without the correction it moves 0.22 deg
// against the head's motion (and the pursuit loop has that much more gain: suite 031 oscillated).
TEST(Tracker, ImageOffsetsOfANearTargetAreCorrectedForTheCamerasOffset) {
  const double distance_m = 0.63, offset_m = 0.07, baseline_m = 0.2;
  const double vergence_deg = 2.0 * std::atan(0.5 * baseline_m / distance_m) / kRad;
  const auto elevation_after_tilt = [&](double camera_offset_m) {
    Config c;
    c.camera_offset_m = camera_offset_m;
    c.baseline_m = baseline_m;
    c.saccade_threshold_deg = 0.0;  // pursuit only: the estimate is what is looked at
    c.jump_gate_sigma = 0.0;
    Tracker t(c);
    Observation o;
    o.target_valid = true;
    o.gaze.vergence_deg = vergence_deg;
    o.image_stamp_ns = kFrameNs;
    t.observe(o);  // centred: elevation 0
    o.image_stamp_ns = 2 * kFrameNs;
    o.gaze.tilt_deg = 2.0;
    o.centroid_y_px = kFocalPx * std::tan((1.0 + offset_m / distance_m) * 2.0 * kRad);
    t.observe(o);
    return t.elevation_state()(0);
  };
  EXPECT_NEAR(elevation_after_tilt(offset_m), 0.0, 0.01);
  EXPECT_LT(elevation_after_tilt(0.0), -0.1);  // uncorrected: the target seems to move down
}

TEST(Tracker, PursuesInElevationWithTheRightSign) {
  TargetMotion motion;
  motion.az_amplitude_deg = 0.0;
  motion.el_amplitude_deg = 6.0;
  motion.el_offset_deg = 3.0;
  const LoopResult r = run_loop(Config{}, motion, 2.0, 2.0, 6.0);
  std::printf("elevation ±6 deg at 0.5 Hz: RMS %.3f deg max %.3f deg\n", r.rms_deg, r.max_deg);
  EXPECT_LE(r.rms_deg, 0.3);
  EXPECT_LE(r.max_deg, 1.5);
}

TEST(Tracker, SaccadesToAFarTargetThenPursues) {
  // A static target that jumps 20° at 1 s; the head starts on it.
  TargetMotion motion;
  motion.az_amplitude_deg = 0.0;
  motion.step_s = 1.0;
  motion.az_step_deg = 20.0;
  for (const Mode mode : {Mode::predictive, Mode::reactive}) {
    Config c;
    c.mode = mode;
    const LoopResult r = run_loop(c, motion, 2.0, 1.5, 2.0);
    std::printf("%s: 20 deg step: %d saccade(s), first at %.3f s; error %.3f deg after 0.5 s\n",
                mode == Mode::predictive ? "predictive" : "reactive", r.saccades, r.first_saccade_s,
                r.last_error_deg);
    EXPECT_EQ(r.saccades, 1);
    // The jump is seen two frames later, and commanded then.
    EXPECT_GT(r.first_saccade_s, 1.0);
    EXPECT_LT(r.first_saccade_s, 1.0 + 3.5 * kFrameNs * 1e-9);
    EXPECT_LT(r.max_deg, 1.0);  // from 1.5 s on: landed and settled
    EXPECT_EQ(r.last_phase, Phase::pursuit);
  }
  // Saccades switched off: pursuit alone closes the gap, more slowly.
  Config no_saccades;
  no_saccades.saccade_threshold_deg = 0.0;
  const LoopResult r = run_loop(no_saccades, motion, 2.0, 1.5, 2.0);
  EXPECT_EQ(r.saccades, 0);
}

TEST(Tracker, IdleWithoutTargetAndDropsALostOne) {
  Tracker t(Config{});
  Gaze g;
  g.pan_deg = 3.0;
  Command c = t.command(g, 0);
  EXPECT_EQ(c.phase, Phase::idle);
  EXPECT_EQ(c.pan_deg, 3.0);
  EXPECT_EQ(c.pan_velocity_deg_s, 0.0);
  Observation o;
  o.image_stamp_ns = 100 * kMs;
  o.gaze = g;
  o.target_valid = true;
  o.centroid_x_px = kFocalPx * std::tan(2.0 * kRad);  // 2° right of the gaze
  t.observe(o);
  ASSERT_TRUE(t.has_target());
  EXPECT_NEAR(t.azimuth_state()(0), 5.0, 1e-9);
  c = t.command(g, 120 * kMs);
  EXPECT_EQ(c.phase, Phase::pursuit);
  EXPECT_GT(c.pan_velocity_deg_s, 0.0);
  EXPECT_NEAR(c.target_azimuth_deg, 5.0, 1e-9);  // no rate yet: no extrapolation
  // An invalid centroid is ignored; an older observation too.
  o.target_valid = false;
  t.observe(o);
  o.target_valid = true;
  o.image_stamp_ns = 50 * kMs;
  o.centroid_x_px = 100.0;
  t.observe(o);
  EXPECT_NEAR(t.azimuth_state()(0), 5.0, 1e-9);
  // Nothing for longer than lost_timeout_s: idle again.
  c = t.command(g, 100 * kMs + static_cast<std::int64_t>(0.6e9));
  EXPECT_EQ(c.phase, Phase::idle);
  EXPECT_FALSE(t.has_target());
}

// A lone far-off centroid (another object winning the ZDF for a frame) is dropped; the same
// offset seen jump_confirm_frames frames in a row restarts the filter there.
TEST(Tracker, ALoneOutlierIsDroppedAConfirmedJumpRestartsTheFilter) {
  Config c;
  c.jump_confirm_frames = 2;
  Tracker t(c);
  Observation o;
  o.target_valid = true;
  const auto see = [&](int k, double offset_deg) {
    o.image_stamp_ns = k * kFrameNs;
    o.centroid_x_px = kFocalPx * std::tan(offset_deg * kRad);
    t.observe(o);
  };
  for (int k = 0; k < 5; ++k) see(k, 0.0);
  see(5, 12.0);  // beyond the 5 degree threshold, once
  EXPECT_NEAR(t.azimuth_state()(0), 0.0, 0.2);
  see(6, 0.0);
  see(7, 12.0);  // again once: the count started over
  EXPECT_NEAR(t.azimuth_state()(0), 0.0, 0.2);
  see(8, 12.0);  // twice in a row: the target is there
  EXPECT_NEAR(t.azimuth_state()(0), 12.0, 1e-6);
  // With 1 the filter restarts at once (the previous behaviour).
  c.jump_confirm_frames = 1;
  Tracker at_once(c);
  for (int k = 0; k < 5; ++k) {
    o.image_stamp_ns = k * kFrameNs;
    o.centroid_x_px = 0.0;
    at_once.observe(o);
  }
  o.image_stamp_ns = 5 * kFrameNs;
  o.centroid_x_px = kFocalPx * std::tan(12.0 * kRad);
  at_once.observe(o);
  EXPECT_NEAR(at_once.azimuth_state()(0), 12.0, 1e-6);
}

// A step smaller than the saccade threshold (a target's image when its depth steps: 012.xml of
// issue 10's suite) is a jump too when it lies far outside the prediction's spread: the filter
// restarts there with the rate it had, instead of reading 2 deg in one frame as 60 deg/s.
TEST(Tracker, ASmallStepFarOutsideThePredictionRestartsWithoutABurstOfRate) {
  Config c;
  c.centroid_noise_deg = 0.05;  // the patch's, as in config/sim_tracking.xml
  for (const double gate : {4.0, 0.0}) {
    c.jump_gate_sigma = gate;
    Tracker t(c);
    Observation o;
    o.target_valid = true;
    double max_rate = 0.0;
    for (int k = 0; k < 45; ++k) {
      o.image_stamp_ns = k * kFrameNs;
      o.centroid_y_px = k < 30 ? 0.0 : -kFocalPx * std::tan(2.0 * kRad);  // 2 deg up
      t.observe(o);
      if (k >= 30) max_rate = std::max(max_rate, std::abs(t.elevation_state()(1)));
    }
    EXPECT_NEAR(t.elevation_state()(0), 2.0, 0.05) << "gate " << gate;
    if (gate > 0.0) {
      EXPECT_LT(max_rate, 1.0) << "the step read as a rate";
    } else {
      EXPECT_GT(max_rate, 20.0) << "without the gate the filter reads the step as a rate";
    }
  }
}

TEST(Tracker, ObserveAndCommandDoNotAllocate) {
  Tracker t(Config{});
  Observation o;
  o.target_valid = true;
  o.flow_valid = true;
  const long before = fovea::test::allocation_count();
  for (int k = 0; k < 10; ++k) {
    o.image_stamp_ns = k * kFrameNs;
    o.centroid_x_px = 3.0 * k;
    o.flow_x_px_s = 90.0;
    t.observe(o);
    t.command(Gaze{}, k * kFrameNs + 40 * kMs);
  }
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  EXPECT_TRUE(t.has_target());
}

}  // namespace
}  // namespace fovea::tracker
