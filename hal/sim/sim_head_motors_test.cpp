#include "hal/sim/sim_head_motors.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace fovea::hal::sim {
namespace {

constexpr std::int64_t kMs = 1'000'000;

TEST(SimHeadMotors, PositionMoveRespectsLatencyVelocityAndAcceleration) {
  ServoConfig config;
  config.latency_ns = 20 * kMs;
  SimHeadMotors motors(config);
  const JointLimits& l = motors.limits()[index(Joint::pan)];
  ASSERT_EQ(motors.command_position(Joint::pan, 40.0, 0), CommandResult::accepted);
  double peak_velocity = 0.0, peak_acceleration = 0.0, previous_velocity = 0.0;
  std::int64_t arrived_ns = -1;
  for (std::int64_t t = kMs; t <= 1000 * kMs; t += kMs) {
    if (t % (100 * kMs) == 0) motors.command_position(Joint::pan, 40.0, t);  // feed the watchdog
    motors.update(t);
    const JointState s = motors.state().joints[index(Joint::pan)];
    if (t <= 20 * kMs) {
      EXPECT_EQ(s.position_deg, 0.0) << "moved before the latency, t=" << t;
    }
    peak_velocity = std::max(peak_velocity, std::abs(s.velocity_deg_s));
    peak_acceleration =
        std::max(peak_acceleration, std::abs(s.velocity_deg_s - previous_velocity) / 1e-3);
    previous_velocity = s.velocity_deg_s;
    if (arrived_ns < 0 && std::abs(s.position_deg - 40.0) < 1e-3) arrived_ns = t;
  }
  EXPECT_LE(peak_velocity, l.max_velocity_deg_s + 1e-9);
  EXPECT_GT(peak_velocity, 0.95 * l.max_velocity_deg_s);  // 40° is long enough to cruise
  EXPECT_LE(peak_acceleration, l.max_acceleration_deg_s2 * 1.0001);
  // Trapezoid: 40/200 + 200/2000 = 0.3 s after the 20 ms latency.
  EXPECT_NEAR(static_cast<double>(arrived_ns) / kMs, 320.0, 5.0);
  EXPECT_NEAR(motors.state().joints[index(Joint::pan)].position_deg, 40.0, 1e-6);
}

TEST(SimHeadMotors, VelocityModeRunsAtSpeedAndStopsAtSoftLimit) {
  ServoConfig config;
  config.latency_ns = 0;
  SimHeadMotors motors(config);
  motors.command_velocity(Joint::tilt, 50.0, 0);
  for (std::int64_t t = kMs; t <= 150 * kMs; t += kMs) motors.update(t);
  EXPECT_NEAR(motors.state().joints[index(Joint::tilt)].velocity_deg_s, 50.0, 1e-9);
  for (std::int64_t t = 151 * kMs; t <= 2000 * kMs; t += kMs) {
    if (t % (100 * kMs) == 0) motors.command_velocity(Joint::tilt, 50.0, t);
    motors.update(t);
    EXPECT_LE(motors.state().joints[index(Joint::tilt)].position_deg, 30.0);
  }
  EXPECT_NEAR(motors.state().joints[index(Joint::tilt)].position_deg, 30.0, 0.05);
  EXPECT_NEAR(motors.state().joints[index(Joint::tilt)].velocity_deg_s, 0.0, 1e-9);
}

TEST(SimHeadMotors, WatchdogStopsStreamedVelocityWhenCommandsCease) {
  ServoConfig config;
  config.latency_ns = 0;
  SimHeadMotors motors(config);
  motors.command_velocity(Joint::pan, 20.0, 0);
  for (std::int64_t t = kMs; t <= 400 * kMs; t += kMs) motors.update(t);
  const HeadState s = motors.state();
  EXPECT_EQ(s.safety.watchdog_stops, 1u);
  EXPECT_EQ(s.joints[index(Joint::pan)].velocity_deg_s, 0.0);
  // Moved for ~200 ms at 20 °/s (+ the ramp down), then stood still.
  EXPECT_NEAR(s.joints[index(Joint::pan)].position_deg, 4.0, 0.2);
}

TEST(SimHeadMotors, HomingFromPowerOn) {
  ServoConfig config;
  config.start_homed = false;
  config.initial_position_deg = {12.0, -8.0, 5.0, -5.0};
  config.home_position_deg = {0.0, 2.0, 0.0, 0.0};
  SimHeadMotors motors(config);
  EXPECT_EQ(motors.command_position(Joint::pan, 1.0, 0), CommandResult::rejected_not_homed);
  motors.start_homing(0);
  EXPECT_EQ(motors.state().homing, HomingState::homing);
  std::int64_t t = 0;
  while (motors.state().homing == HomingState::homing && t < 5000 * kMs) motors.update(t += kMs);
  EXPECT_EQ(motors.state().homing, HomingState::homed);
  EXPECT_NEAR(motors.state().joints[index(Joint::tilt)].position_deg, 2.0, 1e-6);
  // 12° at the 50 °/s homing speed takes about a quarter second.
  EXPECT_GT(t, 200 * kMs);
  EXPECT_EQ(motors.command_position(Joint::pan, 1.0, t), CommandResult::accepted);
}

TEST(SimHeadMotors, DisableStopsAtOnceAndRejectsCommands) {
  ServoConfig config;
  config.latency_ns = 0;
  SimHeadMotors motors(config);
  motors.command_velocity(Joint::pan, 100.0, 0);
  for (std::int64_t t = kMs; t <= 100 * kMs; t += kMs) motors.update(t);
  motors.disable(100 * kMs);
  const double held = motors.state().joints[index(Joint::pan)].position_deg;
  motors.update(200 * kMs);
  EXPECT_EQ(motors.state().joints[index(Joint::pan)].position_deg, held);
  EXPECT_EQ(motors.command_velocity(Joint::pan, 10.0, 200 * kMs), CommandResult::rejected_disabled);
}

TEST(SimHeadMotors, IsDeterministicAndIndependentOfUpdateRate) {
  auto run = [](std::int64_t step_ns) {
    ServoConfig config;
    SimHeadMotors motors(config);
    motors.command_position(Joint::left_eye, 10.0, 0);
    for (std::int64_t t = step_ns; t <= 150 * kMs; t += step_ns) motors.update(t);
    return motors.state().joints[index(Joint::left_eye)].position_deg;
  };
  EXPECT_EQ(run(kMs), run(kMs));
  // Large update steps are subdivided into integration steps of 1 ms.
  EXPECT_NEAR(run(kMs), run(50 * kMs), 1e-9);
}

TEST(SimHeadMotors, RejectsBadConfig) {
  ServoConfig config;
  config.latency_ns = -1;
  EXPECT_THROW(SimHeadMotors{config}, std::invalid_argument);
  config = {};
  config.initial_position_deg[index(Joint::tilt)] = 90.0;
  try {
    SimHeadMotors motors(config);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(
        std::string(e.what()).find("initial_position_deg.tilt' = 90 is out of range [-30, 30]"),
        std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace fovea::hal::sim
