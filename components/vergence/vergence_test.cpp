#include "vergence/vergence.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <stdexcept>
#include <string>

#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/sim_head_motors.hpp"

namespace fovea::vergence {
namespace {

using hal::index;
using hal::Joint;

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr double kFocalPx = 534.0;
constexpr double kWidthPx = 640.0;
constexpr double kBaselineM = 0.20;
constexpr std::int64_t kFrameNs = 33'333'333;  // 30 Hz
constexpr std::int64_t kMsNs = 1'000'000;

// The normalised disparity of a target needing `error_deg` more vergence (inverse of
// vergence_error_deg).
double vergence_to_norm(double error_deg) {
  return 2.0 * kFocalPx * std::tan(error_deg / 2.0 / kDeg) / kWidthPx;
}

// The controller refuses `c` with a message that contains `message`.
void expect_rejected(const Config& c, const std::string& message) {
  try {
    Controller controller(c);
    ADD_FAILURE() << "accepted: expected '" << message << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
  }
}

TEST(VergenceConfig, RejectsOutOfRangeParametersByName) {
  Config c;
  c.kp_per_s = -1.0;
  expect_rejected(c, "'kp_per_s' = -1 is out of range [0, 1000]");
  c = Config{};
  c.max_vergence_deg = -5.0;
  EXPECT_THROW(Controller{c}, std::invalid_argument);
  c = Config{};
  c.focal_length_px = std::nan("");
  EXPECT_THROW(Controller{c}, std::invalid_argument);
  c = Config{};
  c.rate_window_s = 2.0;
  expect_rejected(c, "'rate_window_s' = 2 is out of range [0, 1]");
  c = Config{};
  c.rate_min_samples = 1;
  EXPECT_THROW(Controller{c}, std::invalid_argument);
}

TEST(Vergence, ErrorIsExactForASymmetricFixation) {
  // Eyes at ±b/2 fixating a point at z0 on the mid-line; a target at z on the mid-line is seen
  // by each eye atan(b / 2z) − v/2 off its axis, so d = 2 f tan(φ) and Δv = 2φ exactly.
  const double v0_deg = 2.0 * std::atan(kBaselineM / 2.0 / 1.0) * kDeg;
  const double v1_deg = 2.0 * std::atan(kBaselineM / 2.0 / 0.5) * kDeg;
  const double phi = (v1_deg - v0_deg) / 2.0 / kDeg;
  const double disparity_px = 2.0 * kFocalPx * std::tan(phi);
  EXPECT_NEAR(vergence_error_deg(disparity_px, kFocalPx), v1_deg - v0_deg, 1e-9);
  EXPECT_GT(disparity_px, 0.0);  // a nearer target has positive disparity: converge
  EXPECT_NEAR(vergence_error_deg(-disparity_px, kFocalPx), v0_deg - v1_deg, 1e-9);
}

TEST(Vergence, SplitIsSymmetricAboutTheVersion) {
  const EyeAngles eyes = split_eyes(4.0, 10.0);
  EXPECT_DOUBLE_EQ(eyes.left_eye_deg, 9.0);
  EXPECT_DOUBLE_EQ(eyes.right_eye_deg, -1.0);
  EXPECT_DOUBLE_EQ(vergence_from_eyes(eyes.left_eye_deg, eyes.right_eye_deg), 10.0);
  EXPECT_DOUBLE_EQ((eyes.left_eye_deg + eyes.right_eye_deg) / 2.0, 4.0);
}

struct StepResponse {
  double settle_s = 1e9;  // after the step, until the error stays within 0.1 deg
  double final_error_deg = 0.0;
  double overshoot_fraction = 0.0;
  double step_deg = 0.0;
};

// Runs 30 Hz vergence control with one frame of latency: the disparity used at frame k comes
// from the image taken at frame k−1. `plant_step(setpoint, t_ns)` advances the plant by one
// frame; `measure(t_image_ns)` returns {true vergence, measured vergence} at the image time.
StepResponse run_depth_step(Controller& controller,
                            const std::function<void(double, std::int64_t)>& plant_step,
                            const std::function<std::pair<double, double>(std::int64_t)>& measure,
                            const std::function<double(std::int64_t)>& vergence_now,
                            std::int64_t step_ns, std::int64_t end_ns) {
  StepResponse r;
  const double v_start = measure(0).first;
  double v_target = 0.0;
  std::int64_t last_outside_ns = step_ns;
  double max_beyond = 0.0;
  std::pair<double, double> pending = measure(0);  // image from the previous frame
  for (std::int64_t t = 0; t < end_ns; t += kFrameNs) {
    const auto [v_true, v_meas] = pending;
    pending = measure(t);  // this frame's image, used next frame
    // The disparity the vision would measure: the symmetric-geometry disparity of the target.
    const double phi = (v_true - v_meas) / 2.0 / kDeg;
    const double d_norm = 2.0 * kFocalPx * std::tan(phi) / kWidthPx;
    const Command cmd = controller.update(d_norm, vergence_now(t), 0.0, kFrameNs);
    EXPECT_TRUE(cmd.valid);
    plant_step(cmd.vergence_deg, t);
    const double v = vergence_now(t + kFrameNs);
    if (t + kFrameNs >= step_ns) {
      v_target = measure(t + kFrameNs).first;
      r.step_deg = v_target - v_start;
      if (std::abs(v - v_target) > 0.1) last_outside_ns = t + kFrameNs;
      max_beyond = std::max(max_beyond, (v - v_target) * (r.step_deg > 0 ? 1.0 : -1.0));
    }
    r.final_error_deg = std::abs(v - v_target);
  }
  r.settle_s = static_cast<double>(last_outside_ns - step_ns) * 1e-9;
  r.overshoot_fraction = max_beyond / std::abs(r.step_deg);
  return r;
}

double true_vergence_deg(double depth_m) {
  return 2.0 * std::atan(kBaselineM / 2.0 / depth_m) * kDeg;
}

TEST(Vergence, DepthStepOnAFirstOrderPlantSettlesFast) {
  for (const double ki : {0.0, 4.0}) {
    Config c;
    c.ki_per_s2 = ki;
    Controller controller(c);
    // Position servo with a 30 ms time constant, integrated at 1 ms.
    constexpr double kTauS = 0.030;
    double v = true_vergence_deg(1.0);
    controller.reset(v);
    const std::int64_t step_ns = 10 * kFrameNs;
    auto depth_at = [&](std::int64_t t) { return t < step_ns ? 1.0 : 0.5; };
    auto plant = [&](double setpoint, std::int64_t) {
      for (std::int64_t s = 0; s < kFrameNs; s += kMsNs) v += (setpoint - v) * (1e-3 / kTauS);
    };
    auto measure = [&](std::int64_t t) {
      return std::make_pair(true_vergence_deg(depth_at(t)), v);
    };
    const StepResponse r = run_depth_step(
        controller, plant, measure, [&](std::int64_t) { return v; }, step_ns,
        step_ns + 45 * kFrameNs);
    RecordProperty("ki" + std::to_string(static_cast<int>(ki)) + "_settle_ms",
                   static_cast<int>(r.settle_s * 1000));
    EXPECT_NEAR(r.step_deg, 11.2, 0.1);
    EXPECT_LE(r.settle_s, 0.5) << "ki " << ki;
    EXPECT_LE(r.final_error_deg, 0.1) << "ki " << ki;
    EXPECT_LE(r.overshoot_fraction, 0.10) << "ki " << ki;
    std::printf(
        "first-order plant, ki %.1f: settle %.3f s, final error %.4f deg, overshoot %.1f %%\n", ki,
        r.settle_s, r.final_error_deg, 100.0 * r.overshoot_fraction);
  }
}

// The simulated head: exact kinematics and the servo (200 deg/s, 2000 deg/s^2, 10 ms latency).
TEST(Vergence, DepthStepOnTheSimulatedHeadSettlesFast) {
  const hal::sim::HeadKinematics kin{hal::sim::HeadGeometry{}};
  hal::sim::SimHeadMotors motors{hal::sim::ServoConfig{}};
  // On the mid-line in the plane of the optical axes at zero tilt, so pan and tilt stay put
  // and the depth step needs vergence only.
  const hal::sim::HeadGeometry g;
  const auto point_at = [&](double depth_m) {
    return Eigen::Vector3d(0.0, g.tilt_height_m + g.eye_height_m, depth_m);
  };
  // Pan and tilt fixate the target; vergence starts on the 1 m target.
  const hal::sim::Fixation start = kin.fixation(point_at(1.0));
  ASSERT_TRUE(start.reachable);
  for (Joint j : hal::kAllJoints) motors.command_position(j, start.joints_deg[index(j)], 0);
  std::int64_t now = 0;
  for (; now <= 500 * kMsNs; now += kMsNs) motors.update(now);

  const std::int64_t t0 = now;
  const std::int64_t step_ns = 10 * kFrameNs;
  auto depth_at = [&](std::int64_t t) { return t < step_ns ? 1.0 : 0.5; };
  auto disparity_px = [&](const hal::PerJoint<double>& q, double depth_m) {
    const Eigen::Vector3d p = point_at(depth_m);
    double x[2];
    for (int eye = 0; eye < 2; ++eye) {
      const Eigen::Vector3d pc = kin.camera_pose(q, eye == 0).inverse() * p;
      x[eye] = kFocalPx * pc.x() / pc.z();
    }
    return x[0] - x[1];
  };

  Config c;
  Controller controller(c);
  const auto q0 = motors.positions_deg();
  controller.reset(vergence_from_eyes(q0[index(Joint::left_eye)], q0[index(Joint::right_eye)]));
  auto vergence_now = [&](std::int64_t) {
    const auto q = motors.positions_deg();
    return vergence_from_eyes(q[index(Joint::left_eye)], q[index(Joint::right_eye)]);
  };

  StepResponse r;
  double max_beyond = 0.0;
  std::int64_t last_outside_ns = step_ns;
  hal::PerJoint<double> image_joints = motors.positions_deg();
  double image_depth = depth_at(0);
  const double v_start = start.vergence_deg;
  for (std::int64_t t = 0; t < step_ns + 45 * kFrameNs; t += kFrameNs) {
    // One frame of latency: this command uses the image taken a frame ago.
    const double d_norm = disparity_px(image_joints, image_depth) / kWidthPx;
    image_joints = motors.positions_deg();
    image_depth = depth_at(t);
    const auto q = motors.positions_deg();
    const double version = (q[index(Joint::left_eye)] + q[index(Joint::right_eye)]) / 2.0;
    const Command cmd = controller.update(d_norm, vergence_now(t), version, kFrameNs);
    motors.command_position(Joint::left_eye, cmd.eyes.left_eye_deg, t0 + t);
    motors.command_position(Joint::right_eye, cmd.eyes.right_eye_deg, t0 + t);
    for (std::int64_t s = kMsNs; s <= kFrameNs; s += kMsNs) motors.update(t0 + t + s);
    if (t + kFrameNs >= step_ns) {
      const double v_target = kin.fixation(point_at(0.5)).vergence_deg;
      r.step_deg = v_target - v_start;
      const double v = vergence_now(0);
      if (std::abs(v - v_target) > 0.1) last_outside_ns = t + kFrameNs;
      max_beyond = std::max(max_beyond, v - v_target);
      r.final_error_deg = std::abs(v - v_target);
    }
  }
  r.settle_s = static_cast<double>(last_outside_ns - step_ns) * 1e-9;
  r.overshoot_fraction = max_beyond / r.step_deg;
  std::printf("sim head: step %.2f deg, settle %.3f s, final error %.4f deg, overshoot %.1f %%\n",
              r.step_deg, r.settle_s, r.final_error_deg, 100.0 * r.overshoot_fraction);
  EXPECT_GT(r.step_deg, 10.0);
  EXPECT_LE(r.settle_s, 0.5);
  EXPECT_LE(r.final_error_deg, 0.1);
  EXPECT_LE(r.overshoot_fraction, 0.10);
}

TEST(Vergence, BlockedServoDoesNotWindUp) {
  Config c;
  c.ki_per_s2 = 10.0;
  c.integral_limit_deg_s = 5.0;
  Controller controller(c);
  controller.reset(10.0);
  // The servo is stuck at 10 deg while the disparity asks for 5 deg more, for 3 s.
  Command cmd;
  for (int k = 0; k < 90; ++k) cmd = controller.update(vergence_to_norm(5.0), 10.0, 0.0, kFrameNs);
  EXPECT_TRUE(cmd.saturated);
  EXPECT_LE(controller.setpoint_deg(), 10.0 + c.max_lead_deg + 1e-9);
  EXPECT_LE(std::abs(controller.integral_deg_s()), c.integral_limit_deg_s + 1e-9);
}

TEST(Vergence, NonFiniteDisparityHoldsTheSetPoint) {
  Controller controller(Config{});
  controller.reset(12.0);
  const Command cmd = controller.update(std::nan(""), 12.0, 1.0, kFrameNs);
  EXPECT_FALSE(cmd.valid);
  EXPECT_DOUBLE_EQ(cmd.vergence_deg, 12.0);
  EXPECT_DOUBLE_EQ(cmd.eyes.left_eye_deg, 7.0);
  EXPECT_DOUBLE_EQ(controller.update(vergence_to_norm(1.0), 12.0, 0.0, 0).vergence_deg, 12.0);
}

TEST(Vergence, IntegralActionRemovesTheLagOnADepthRamp) {
  // The target's vergence grows at 4 deg/s; the plant follows the set-point exactly. P control
  // lags by rate / kp; PI converges to zero lag.
  auto lag_deg = [](double ki) {
    Config c;
    c.ki_per_s2 = ki;
    Controller controller(c);
    controller.reset(10.0);
    double v = 10.0;
    double error = 0.0;
    for (int k = 0; k < 150; ++k) {
      const double target = 10.0 + 4.0 * k / 30.0;
      error = target - v;
      v = controller.update(vergence_to_norm(error), v, 0.0, kFrameNs).vergence_deg;
    }
    return error;
  };
  EXPECT_NEAR(lag_deg(0.0), 4.0 / Config{}.kp_per_s, 0.15);
  EXPECT_LT(std::abs(lag_deg(4.0)), 0.05);
}

// A first-order position servo (tau 30 ms) driven at 30 Hz; the disparity of the image taken at
// frame k is used at frame k+1 with the vergence the head had at that image (as the component
// pairs a disparity with the joint state of its stamp). Returns the largest and the RMS error
// from `from_s` on, and the command's last feed-forward.
struct Tracked {
  double max_error_deg = 0.0, rms_error_deg = 0.0, final_rate_deg_s = 0.0;
};
Tracked follow(Controller& controller, const std::function<double(double)>& target_deg,
               double from_s, double to_s) {
  Tracked r;
  double v = target_deg(0.0);
  controller.reset(v);
  double image_target = v, image_vergence = v;  // the previous frame's image
  const double alpha = 1.0 - std::exp(-(1.0 / 30.0) / 0.030);
  double sum_squares = 0.0;
  int frames = 0;
  for (int k = 1; k / 30.0 <= to_s; ++k) {
    const double t = k / 30.0;
    const double d_norm =
        2.0 * kFocalPx * std::tan((image_target - image_vergence) / 2.0 / kDeg) / kWidthPx;
    const Command cmd = controller.update(d_norm, image_vergence, 0.0, kFrameNs);
    image_target = target_deg(t);  // this frame's image, used next frame
    image_vergence = v;
    v += alpha * (cmd.vergence_deg - v);
    if (t >= from_s) {
      const double error = target_deg(t) - v;
      r.max_error_deg = std::max(r.max_error_deg, std::abs(error));
      sum_squares += error * error;
      ++frames;
    }
    r.final_rate_deg_s = cmd.rate_deg_s;
  }
  r.rms_error_deg = frames > 0 ? std::sqrt(sum_squares / frames) : 0.0;
  return r;
}

TEST(Vergence, DepthRateFeedForwardRemovesTheLagOfAnApproach) {
  // A target coming from 1.5 m to 0.45 m at 1 m/s: its vergence rate grows from 5 to 56 deg/s.
  auto approach = [](double t) { return true_vergence_deg(std::max(0.45, 1.5 - 1.0 * t)); };
  Config p;
  p.kp_per_s = 11.0;
  Config ff = p;
  ff.rate_window_s = 0.2;
  Controller p_only(p), with_rate(ff);
  const Tracked a = follow(p_only, approach, 0.3, 1.0);
  const Tracked b = follow(with_rate, approach, 0.3, 1.0);
  RecordProperty("p_max_lag_deg", std::to_string(a.max_error_deg));
  RecordProperty("feedforward_max_lag_deg", std::to_string(b.max_error_deg));
  std::printf("approach 1.5 -> 0.45 m at 1 m/s: max lag P %.2f deg, with the rate %.2f deg\n",
              a.max_error_deg, b.max_error_deg);
  EXPECT_GT(a.max_error_deg, 2.0);  // P alone lags by rate / kp (and more, as the rate grows)
  EXPECT_LT(b.max_error_deg, 0.3 * a.max_error_deg);
  EXPECT_GT(b.final_rate_deg_s, 25.0);
  // The target stops at 0.45 m (1.05 s), from 54 deg/s. The eyes overshoot it by what the
  // latency lets through (the fit restarts at the stop, by the gate), less than P alone lagged,
  // and over the approach and the stop the RMS error is a fraction of P's.
  Controller p_again(p), ff_again(ff);
  const Tracked a_whole = follow(p_again, approach, 0.3, 1.6);
  const Tracked b_whole = follow(ff_again, approach, 0.3, 1.6);
  RecordProperty("p_rms_deg", std::to_string(a_whole.rms_error_deg));
  RecordProperty("feedforward_rms_deg", std::to_string(b_whole.rms_error_deg));
  std::printf(
      "approach and stop (0.3-1.6 s): P max %.2f rms %.2f deg, with the rate max %.2f rms "
      "%.2f deg\n",
      a_whole.max_error_deg, a_whole.rms_error_deg, b_whole.max_error_deg, b_whole.rms_error_deg);
  EXPECT_LT(b_whole.max_error_deg, a_whole.max_error_deg);
  EXPECT_LT(b_whole.rms_error_deg, 0.75 * a_whole.rms_error_deg);
  Controller settled(ff);
  const Tracked stop = follow(settled, approach, 1.6, 2.5);
  EXPECT_LT(stop.max_error_deg, 0.1);
  EXPECT_NEAR(stop.final_rate_deg_s, 0.0, 0.5);
}

TEST(Vergence, AStepInDepthRestartsTheRateFit) {
  // A step from 1.0 to 0.5 m is no rate: the fit restarts at it, and the response is P's.
  auto step = [](double t) { return true_vergence_deg(t < 0.2 ? 1.0 : 0.5); };
  Config p;
  p.kp_per_s = 11.0;
  Config ff = p;
  ff.rate_window_s = 0.2;
  Controller p_only(p), with_rate(ff);
  for (const double from : {0.7, 1.0}) {
    const Tracked a = follow(p_only, step, from, 1.5);
    const Tracked b = follow(with_rate, step, from, 1.5);
    EXPECT_LT(b.max_error_deg, a.max_error_deg + 0.05) << "from " << from << " s";
    EXPECT_LT(std::abs(b.final_rate_deg_s), 0.5);
  }
}

TEST(Vergence, AHeldFrameRestartsTheRateFit) {
  Config c;
  c.rate_window_s = 0.2;
  Controller controller(c);
  controller.reset(10.0);
  // The target's vergence grows at 6 deg/s and the eyes stay: the fit's slope is that rate.
  double rate = 0.0;
  for (int k = 1; k <= 10; ++k) {
    rate = controller.update(vergence_to_norm(0.2 * k), 10.0, 0.0, kFrameNs).rate_deg_s;
  }
  EXPECT_NEAR(rate, 6.0, 0.05);
  EXPECT_NEAR(controller.rate_deg_s(), 6.0, 0.05);
  controller.update(std::nan(""), 10.0, 0.0, kFrameNs);  // no usable disparity
  EXPECT_EQ(controller.rate_deg_s(), 0.0);
  // rate_min_samples (4) frames later, spanning half the window, the fit is back.
  for (int k = 1; k <= 3; ++k) {
    EXPECT_EQ(controller.update(vergence_to_norm(0.2 * k), 10.0, 0.0, kFrameNs).rate_deg_s, 0.0);
  }
  EXPECT_NEAR(controller.update(vergence_to_norm(0.8), 10.0, 0.0, kFrameNs).rate_deg_s, 6.0, 0.05);
}

}  // namespace
}  // namespace fovea::vergence
