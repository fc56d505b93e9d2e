#include "fovea/hal/safety.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <string>

namespace fovea::hal {
namespace {

PerJoint<JointLimits> test_limits() {
  PerJoint<JointLimits> limits{};
  limits[index(Joint::tilt)] = {-20.0, 30.0, 100.0, 1000.0};
  return limits;
}

constexpr std::int64_t kMs = 1'000'000;

TEST(SafetyGuard, ClampsPositionIntoJointLimits) {
  SafetyGuard guard(test_limits(), {});
  double target = 50.0;
  EXPECT_EQ(guard.check_position(Joint::tilt, target, true, true, 0), CommandResult::clamped);
  EXPECT_DOUBLE_EQ(target, 30.0);
  target = -25.0;
  EXPECT_EQ(guard.check_position(Joint::tilt, target, true, true, 0), CommandResult::clamped);
  EXPECT_DOUBLE_EQ(target, -20.0);
  target = 10.0;
  EXPECT_EQ(guard.check_position(Joint::tilt, target, true, true, 0), CommandResult::accepted);
  EXPECT_DOUBLE_EQ(target, 10.0);
  EXPECT_EQ(guard.counters().clamped, 2u);
}

TEST(SafetyGuard, ClampsVelocityToLimit) {
  SafetyGuard guard(test_limits(), {});
  double velocity = -250.0;
  EXPECT_EQ(guard.check_velocity(Joint::tilt, velocity, true, true, 0), CommandResult::clamped);
  EXPECT_DOUBLE_EQ(velocity, -100.0);
}

TEST(SafetyGuard, RejectsAndCountsNonFinite) {
  SafetyGuard guard(test_limits(), {});
  double nan = std::numeric_limits<double>::quiet_NaN();
  double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(guard.check_position(Joint::pan, nan, true, true, 0),
            CommandResult::rejected_non_finite);
  EXPECT_EQ(guard.check_velocity(Joint::pan, inf, true, true, 0),
            CommandResult::rejected_non_finite);
  EXPECT_EQ(guard.counters().rejected_non_finite, 2u);
  // A rejected command does not feed the watchdog: nothing was armed, nothing fires.
  EXPECT_FALSE(guard.watchdog_expired(10'000 * kMs));
}

TEST(SafetyGuard, RejectsWhenDisabledOrNotHomed) {
  SafetyGuard guard(test_limits(), {});
  double target = 1.0;
  EXPECT_EQ(guard.check_position(Joint::pan, target, false, true, 0),
            CommandResult::rejected_disabled);
  EXPECT_EQ(guard.check_position(Joint::pan, target, true, false, 0),
            CommandResult::rejected_not_homed);
  EXPECT_EQ(guard.counters().rejected_state, 2u);
}

TEST(SafetyGuard, WatchdogFiresOnceAfterTimeoutInPassedInTime) {
  SafetyGuard guard(test_limits(), {.watchdog_timeout_ns = 200 * kMs});
  double v = 10.0;
  ASSERT_EQ(guard.check_velocity(Joint::pan, v, true, true, 1000 * kMs), CommandResult::accepted);
  EXPECT_FALSE(guard.watchdog_expired(1199 * kMs));
  EXPECT_TRUE(guard.watchdog_expired(1200 * kMs));
  EXPECT_FALSE(guard.watchdog_expired(1300 * kMs));
  EXPECT_EQ(guard.counters().watchdog_stops, 1u);
  // A fresh command re-arms it; feeding keeps it quiet.
  ASSERT_EQ(guard.check_velocity(Joint::pan, v, true, true, 1300 * kMs), CommandResult::accepted);
  ASSERT_EQ(guard.check_velocity(Joint::pan, v, true, true, 1450 * kMs), CommandResult::accepted);
  EXPECT_FALSE(guard.watchdog_expired(1600 * kMs));
  EXPECT_TRUE(guard.watchdog_expired(1650 * kMs));
}

TEST(SafetyGuard, DisarmedWatchdogDoesNotFire) {
  SafetyGuard guard(test_limits(), {});
  double v = 10.0;
  guard.check_velocity(Joint::pan, v, true, true, 0);
  guard.disarm();
  EXPECT_FALSE(guard.watchdog_expired(1000 * kMs));
}

TEST(SafetyGuard, ConstructorNamesBadParameter) {
  PerJoint<JointLimits> limits = test_limits();
  limits[index(Joint::right_eye)].max_velocity_deg_s = -3.0;
  try {
    SafetyGuard guard(limits, {});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("limits.right_eye.max_velocity_deg_s"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("-3"), std::string::npos) << e.what();
  }
  limits = test_limits();
  limits[index(Joint::pan)].min_deg = 50.0;
  EXPECT_THROW(SafetyGuard(limits, {}), std::invalid_argument);
  EXPECT_THROW(SafetyGuard(test_limits(), {.watchdog_timeout_ns = 0}), std::invalid_argument);
}

}  // namespace
}  // namespace fovea::hal
