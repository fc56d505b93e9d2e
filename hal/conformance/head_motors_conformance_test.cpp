// Every HeadMotors that can run on this machine is held to the same contract: the
// simulated servo, and the GPIO stepper board over recording fake lines.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <memory>

#include "fovea/hal/head_motors.hpp"
#include "hal/real/fake_gpio_lines.hpp"
#include "hal/real/gpio_head_motors.hpp"
#include "hal/sim/sim_head_motors.hpp"

namespace fovea::hal {
namespace {

constexpr std::int64_t kMs = 1'000'000;

struct MotorsCase {
  std::string name;
  std::function<std::unique_ptr<HeadMotors>()> make;
};

void PrintTo(const MotorsCase& c, std::ostream* os) { *os << c.name; }

std::vector<MotorsCase> motors() {
  return {
      {"sim",
       [] {
         sim::ServoConfig c;
         c.start_homed = false;
         c.start_enabled = false;
         c.initial_position_deg = {3.0, -2.0, 1.0, -1.0};
         return std::make_unique<sim::SimHeadMotors>(c);
       }},
      {"gpio_fake_lines",
       [] {
         real::GpioBoardConfig c = real::default_gpio_board_config();
         c.threaded = false;  // lockstep on the passed-in time
         for (real::GpioAxisConfig& a : c.axes) a.homing_velocity_deg_s = 40.0;
         std::vector<real::FakeAxis> axes;
         for (const real::GpioAxisConfig& a : c.axes) {
           real::FakeAxis f;
           f.step = a.step_line;
           f.dir = a.dir_line;
           f.enable = a.enable_line;
           f.home = a.home_line;
           f.position_steps = 250;  // wherever the head was left at power-off
           f.switch_at_steps = std::llround(a.home_switch_deg * a.steps_per_deg);
           axes.push_back(f);
         }
         return std::make_unique<real::GpioHeadMotors>(c,
                                                       std::make_unique<real::FakeGpioLines>(axes));
       }},
  };
}

class HeadMotorsConformance : public testing::TestWithParam<MotorsCase> {
 protected:
  void SetUp() override { m_ = GetParam().make(); }

  void home() {
    m_->enable(t_);
    m_->start_homing(t_);
    while (m_->state().homing == HomingState::homing && t_ < 60'000 * kMs) m_->update(t_ += kMs);
    ASSERT_EQ(m_->state().homing, HomingState::homed);
  }

  // Runs for `duration_ns` in 1 ms updates; `feed`, if set, is called every 50 ms the way
  // a controller streams commands (and keeps the watchdog fed).
  void run(std::int64_t duration_ns, const std::function<void()>& feed = {}) {
    for (const std::int64_t end = t_ + duration_ns; t_ < end;) {
      t_ += kMs;
      if (feed && t_ % (50 * kMs) == 0) feed();
      m_->update(t_);
    }
  }

  double position(Joint j) const { return m_->state().joints[index(j)].position_deg; }
  double velocity(Joint j) const { return m_->state().joints[index(j)].velocity_deg_s; }

  std::unique_ptr<HeadMotors> m_;
  std::int64_t t_ = 0;
};

TEST_P(HeadMotorsConformance, LimitsAreSane) {
  for (Joint j : kAllJoints) {
    const JointLimits& l = m_->limits()[index(j)];
    EXPECT_LT(l.min_deg, 0.0);
    EXPECT_GT(l.max_deg, 0.0);
    EXPECT_GT(l.max_velocity_deg_s, 0.0);
    EXPECT_GT(l.max_acceleration_deg_s2, 0.0);
  }
}

TEST_P(HeadMotorsConformance, MotionNeedsEnableAndHoming) {
  EXPECT_FALSE(m_->state().enabled);
  EXPECT_EQ(m_->state().homing, HomingState::not_homed);
  EXPECT_EQ(m_->command_position(Joint::pan, 1.0, 0), CommandResult::rejected_disabled);
  m_->enable(0);
  EXPECT_TRUE(m_->state().enabled);
  EXPECT_EQ(m_->command_velocity(Joint::pan, 1.0, 0), CommandResult::rejected_not_homed);
  EXPECT_EQ(m_->state().safety.rejected_state, 2u);
}

TEST_P(HeadMotorsConformance, HomingEndsHomedAtRest) {
  home();
  for (Joint j : kAllJoints) {
    EXPECT_NEAR(position(j), 0.0, 0.05) << to_string(j);
    EXPECT_EQ(velocity(j), 0.0) << to_string(j);
  }
}

TEST_P(HeadMotorsConformance, PositionCommandReachesTargetWithinLimits) {
  home();
  const PerJoint<double> target{25.0, -12.0, 8.0, -8.0};
  double fastest = 0.0;
  auto feed = [&] {
    for (Joint j : kAllJoints) m_->command_position(j, target[index(j)], t_);
  };
  feed();
  for (int i = 0; i < 1500; ++i) {
    run(kMs, feed);
    for (Joint j : kAllJoints) {
      const double v = std::abs(velocity(j));
      fastest = std::max(fastest, v);
      ASSERT_LE(v, m_->limits()[index(j)].max_velocity_deg_s * 1.001) << to_string(j);
    }
  }
  for (Joint j : kAllJoints) {
    EXPECT_NEAR(position(j), target[index(j)], 0.05) << to_string(j);
    EXPECT_EQ(velocity(j), 0.0) << to_string(j);
    EXPECT_EQ(m_->state().modes[index(j)], ControlMode::position);
  }
  EXPECT_GT(fastest, 100.0);  // a 25° move gets well into the velocity range
}

TEST_P(HeadMotorsConformance, PositionTargetsOutsideTheLimitsAreClamped) {
  home();
  const double max_deg = m_->limits()[index(Joint::tilt)].max_deg;
  EXPECT_EQ(m_->command_position(Joint::tilt, max_deg + 40.0, t_), CommandResult::clamped);
  run(1500 * kMs, [&] { m_->command_position(Joint::tilt, max_deg + 40.0, t_); });
  EXPECT_NEAR(position(Joint::tilt), max_deg, 0.05);
  EXPECT_GE(m_->state().safety.clamped, 1u);
}

TEST_P(HeadMotorsConformance, VelocityModeHoldsTheCommandedSpeed) {
  home();
  m_->command_velocity(Joint::pan, 20.0, t_);
  run(300 * kMs, [&] { m_->command_velocity(Joint::pan, 20.0, t_); });
  EXPECT_NEAR(velocity(Joint::pan), 20.0, 0.5);
  const double before = position(Joint::pan);
  run(500 * kMs, [&] { m_->command_velocity(Joint::pan, 20.0, t_); });
  EXPECT_NEAR(position(Joint::pan) - before, 10.0, 0.1);
  EXPECT_EQ(m_->state().modes[index(Joint::pan)], ControlMode::velocity);
}

TEST_P(HeadMotorsConformance, VelocityIsClampedAndSoftLimitsHold) {
  home();
  const JointLimits l = m_->limits()[index(Joint::left_eye)];
  EXPECT_EQ(m_->command_velocity(Joint::left_eye, 10.0 * l.max_velocity_deg_s, t_),
            CommandResult::clamped);
  double highest = -1e9;
  for (int i = 0; i < 2000; ++i) {
    run(kMs, [&] { m_->command_velocity(Joint::left_eye, 10.0 * l.max_velocity_deg_s, t_); });
    ASSERT_LE(std::abs(velocity(Joint::left_eye)), l.max_velocity_deg_s * 1.001);
    highest = std::max(highest, position(Joint::left_eye));
  }
  EXPECT_LE(highest, l.max_deg + 1e-6);
  EXPECT_NEAR(position(Joint::left_eye), l.max_deg, 0.05);
  EXPECT_EQ(velocity(Joint::left_eye), 0.0);
}

TEST_P(HeadMotorsConformance, StopDeceleratesToRest) {
  home();
  run(400 * kMs, [&] { m_->command_velocity(Joint::pan, -100.0, t_); });
  m_->stop(t_);
  run(300 * kMs);
  EXPECT_EQ(velocity(Joint::pan), 0.0);
  const double held = position(Joint::pan);
  run(300 * kMs);
  EXPECT_EQ(position(Joint::pan), held);
}

TEST_P(HeadMotorsConformance, DisableStopsAtOnce) {
  home();
  run(300 * kMs, [&] { m_->command_velocity(Joint::right_eye, 50.0, t_); });
  ASSERT_GT(velocity(Joint::right_eye), 10.0);
  m_->disable(t_);
  const double held = position(Joint::right_eye);
  run(200 * kMs);
  EXPECT_EQ(position(Joint::right_eye), held);
  EXPECT_FALSE(m_->state().enabled);
  EXPECT_EQ(m_->command_velocity(Joint::right_eye, 5.0, t_), CommandResult::rejected_disabled);
}

TEST_P(HeadMotorsConformance, WatchdogStopsMotionWithoutCommands) {
  home();
  m_->command_velocity(Joint::tilt, 30.0, t_);
  run(1000 * kMs);
  const HeadState s = m_->state();
  EXPECT_EQ(s.safety.watchdog_stops, 1u);
  EXPECT_EQ(s.joints[index(Joint::tilt)].velocity_deg_s, 0.0);
  // ~200 ms of motion at 30 °/s: far short of the 30° limit that 1 s would reach.
  EXPECT_NEAR(s.joints[index(Joint::tilt)].position_deg, 6.0, 1.0);
}

TEST_P(HeadMotorsConformance, NonFiniteCommandsAreRejectedAndCounted) {
  home();
  m_->command_position(Joint::pan, 10.0, t_);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(m_->command_position(Joint::pan, nan, t_), CommandResult::rejected_non_finite);
  EXPECT_EQ(m_->command_velocity(Joint::pan, inf, t_), CommandResult::rejected_non_finite);
  EXPECT_EQ(m_->command_velocity(Joint::tilt, -inf, t_), CommandResult::rejected_non_finite);
  EXPECT_EQ(m_->state().safety.rejected_non_finite, 3u);
  run(150 * kMs, [&] { m_->command_position(Joint::pan, 10.0, t_); });
  EXPECT_NEAR(position(Joint::pan), 10.0, 0.05);  // the valid command still runs
  for (Joint j : kAllJoints) EXPECT_TRUE(std::isfinite(position(j)));
}

TEST_P(HeadMotorsConformance, TimeGoingBackwardsIsIgnored) {
  home();
  run(100 * kMs, [&] { m_->command_velocity(Joint::pan, 20.0, t_); });
  const HeadState before = m_->state();
  m_->update(t_ - 50 * kMs);
  EXPECT_EQ(m_->state().joints[index(Joint::pan)].position_deg,
            before.joints[index(Joint::pan)].position_deg);
  EXPECT_EQ(m_->state().stamp_ns, before.stamp_ns);
}

INSTANTIATE_TEST_SUITE_P(Hal, HeadMotorsConformance, testing::ValuesIn(motors()),
                         [](const testing::TestParamInfo<MotorsCase>& info) {
                           return info.param.name;
                         });

}  // namespace
}  // namespace fovea::hal
