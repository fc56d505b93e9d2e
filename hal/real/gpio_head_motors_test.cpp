#include "hal/real/gpio_head_motors.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <thread>

#include "hal/real/fake_gpio_lines.hpp"

namespace fovea::hal::real {
namespace {

constexpr std::int64_t kMs = 1'000'000;

// A board on fake lines; the fake's mechanics start at `physical_steps` per axis with the
// home switch where the config says it is (home_switch_deg), so homing can be checked.
struct Rig {
  FakeGpioLines* fake = nullptr;
  std::unique_ptr<GpioHeadMotors> motors;
  std::int64_t t = 0;

  explicit Rig(PerJoint<std::int64_t> physical_steps = {},
               GpioBoardConfig config = manual_config()) {
    std::vector<FakeAxis> axes;
    for (Joint j : kAllJoints) {
      const GpioAxisConfig& a = config.axes[index(j)];
      FakeAxis fake_axis;
      fake_axis.step = a.step_line;
      fake_axis.dir = a.dir_line;
      fake_axis.enable = a.enable_line;
      fake_axis.home = a.home_line;
      fake_axis.position_steps = physical_steps[index(j)];
      fake_axis.switch_at_steps = std::llround(a.home_switch_deg * a.steps_per_deg);
      axes.push_back(fake_axis);
    }
    auto lines = std::make_unique<FakeGpioLines>(axes);
    fake = lines.get();
    motors = std::make_unique<GpioHeadMotors>(config, std::move(lines));
  }

  static GpioBoardConfig manual_config() {
    GpioBoardConfig c = default_gpio_board_config();
    c.threaded = false;
    return c;
  }

  void home() {
    motors->enable(t);
    motors->start_homing(t);
    while (motors->state().homing == HomingState::homing && t < 60'000 * kMs)
      motors->update(t += kMs);
    ASSERT_EQ(motors->state().homing, HomingState::homed);
  }

  void run_for(std::int64_t duration_ns, Joint feed = Joint::pan,
               double feed_deg = std::numeric_limits<double>::quiet_NaN(), bool velocity = false) {
    const std::int64_t end = t + duration_ns;
    while (t < end) {
      t += kMs;
      if (!std::isnan(feed_deg) && t % (50 * kMs) == 0) {
        if (velocity) {
          motors->command_velocity(feed, feed_deg, t);
        } else {
          motors->command_position(feed, feed_deg, t);
        }
      }
      motors->update(t);
    }
  }
};

TEST(GpioHeadMotors, HomingFindsTheSwitchFromAnUnknownPosition) {
  // Physically at +12.34°, +5°, -7°, 0°; the board believes 0 until it meets the switch.
  Rig rig({1234, 500, -700, 0});
  EXPECT_EQ(rig.motors->command_position(Joint::pan, 5.0, 0), CommandResult::rejected_disabled);
  rig.motors->enable(0);
  EXPECT_EQ(rig.motors->command_position(Joint::pan, 5.0, 0), CommandResult::rejected_not_homed);
  rig.home();
  for (Joint j : kAllJoints) {
    // Parked at 0°: the reported and the true (fake) positions agree to the step.
    EXPECT_NEAR(rig.motors->state().joints[index(j)].position_deg, 0.0, 1e-9) << to_string(j);
    EXPECT_NEAR(static_cast<double>(rig.fake->axes()[index(j)].position_steps), 0.0, 1.0)
        << to_string(j);
  }
}

TEST(GpioHeadMotors, HomingStartingOnTheSwitchBacksOffFirst) {
  GpioBoardConfig c = Rig::manual_config();
  Rig rig({-3300, -3300, -3300, -3300}, c);  // beyond every switch (at -62° / -32°)
  rig.motors->enable(0);
  rig.home();
  EXPECT_NEAR(static_cast<double>(rig.fake->axes()[index(Joint::pan)].position_steps), 0.0, 1.0);
}

TEST(GpioHeadMotors, HomingFailsWhenTheSwitchIsNeverMet) {
  GpioBoardConfig c = Rig::manual_config();
  for (GpioAxisConfig& a : c.axes) a.homing_max_travel_deg = 20.0;
  Rig rig({}, c);  // switches at -62° and -32° are beyond 20° of travel
  rig.motors->enable(0);
  rig.motors->start_homing(0);
  while (rig.motors->state().homing == HomingState::homing && rig.t < 10'000 * kMs)
    rig.motors->update(rig.t += kMs);
  EXPECT_EQ(rig.motors->state().homing, HomingState::failed);
  EXPECT_LT(std::abs(rig.fake->axes()[0].position_steps), 2100);
}

TEST(GpioHeadMotors, PositionMoveStepCountAndTrapezoidalTiming) {
  Rig rig;
  rig.home();
  const std::size_t before = rig.fake->step_times(index(Joint::tilt)).size();
  const std::int64_t start = rig.t;
  ASSERT_EQ(rig.motors->command_position(Joint::tilt, 20.0, rig.t), CommandResult::accepted);
  rig.run_for(500 * kMs, Joint::tilt, 20.0);
  EXPECT_NEAR(rig.motors->state().joints[index(Joint::tilt)].position_deg, 20.0, 1e-9);
  EXPECT_EQ(rig.fake->axes()[index(Joint::tilt)].position_steps, 2000);
  const auto& times = rig.fake->step_times(index(Joint::tilt));
  ASSERT_EQ(times.size() - before, 2000u);
  // 20° at 200 °/s and 2000 °/s²: 0.1 s up, 0.1 s at speed, 0.1 s down.
  EXPECT_NEAR(static_cast<double>(times.back() - start) * 1e-9, 0.2, 0.002);
  const double cruise = 1e9 / static_cast<double>(times[before + 1000] - times[before + 999]);
  EXPECT_NEAR(cruise, 20'000.0, 50.0);
  const double early = 1e9 / static_cast<double>(times[before + 100] - times[before + 99]);
  EXPECT_LT(early, 0.5 * cruise);  // still accelerating
}

TEST(GpioHeadMotors, SoftLimitsHoldInPositionAndVelocityMode) {
  Rig rig;
  rig.home();
  EXPECT_EQ(rig.motors->command_position(Joint::left_eye, 45.0, rig.t), CommandResult::clamped);
  rig.run_for(1000 * kMs, Joint::left_eye, 45.0);
  EXPECT_EQ(rig.fake->axes()[index(Joint::left_eye)].position_steps, 3000);
  rig.motors->command_velocity(Joint::left_eye, -100.0, rig.t);
  std::int64_t lowest = 0;
  for (int i = 0; i < 1500; ++i) {
    rig.run_for(kMs, Joint::left_eye, -100.0, true);
    lowest = std::min(lowest, rig.fake->axes()[index(Joint::left_eye)].position_steps);
  }
  EXPECT_EQ(lowest, -3000);
  EXPECT_EQ(rig.motors->state().joints[index(Joint::left_eye)].velocity_deg_s, 0.0);
}

TEST(GpioHeadMotors, DisableDropsEnableAndStopsStepping) {
  Rig rig;
  rig.home();
  rig.motors->command_velocity(Joint::pan, 50.0, rig.t);
  rig.run_for(100 * kMs);
  rig.motors->disable(rig.t);
  const auto steps = rig.fake->step_times(index(Joint::pan)).size();
  rig.run_for(100 * kMs);
  EXPECT_EQ(rig.fake->step_times(index(Joint::pan)).size(), steps);
  EXPECT_FALSE(rig.fake->level(default_gpio_board_config().axes[index(Joint::pan)].enable_line));
  EXPECT_EQ(rig.motors->command_velocity(Joint::pan, 50.0, rig.t),
            CommandResult::rejected_disabled);
}

TEST(GpioHeadMotors, WatchdogStopsWhenCommandsCease) {
  Rig rig;
  rig.home();
  rig.motors->command_velocity(Joint::pan, 50.0, rig.t);
  rig.run_for(1000 * kMs);
  const HeadState s = rig.motors->state();
  EXPECT_EQ(s.safety.watchdog_stops, 1u);
  EXPECT_EQ(s.joints[index(Joint::pan)].velocity_deg_s, 0.0);
  // About 200 ms of motion at up to 50 °/s, then braking: far from the 60° limit.
  EXPECT_NEAR(s.joints[index(Joint::pan)].position_deg, 10.0, 1.5);
}

TEST(GpioHeadMotors, ThreadedStepLoopReachesTheTarget) {
  GpioBoardConfig c = default_gpio_board_config();
  c.threaded = true;
  c.safety.watchdog_timeout_ns = 10'000 * kMs;  // real time passes here; be generous
  for (GpioAxisConfig& a : c.axes) {
    a.home_switch_deg = -3.0;  // close by and fast: this test runs on the wall clock
    a.homing_velocity_deg_s = 100.0;
  }
  Rig rig({}, c);
  const auto now = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
  };
  rig.motors->enable(now());
  rig.motors->start_homing(now());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (rig.motors->state().homing == HomingState::homing &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(rig.motors->state().homing, HomingState::homed);
  rig.motors->command_position(Joint::right_eye, 5.0, now());
  while (rig.motors->state().joints[index(Joint::right_eye)].position_deg != 5.0 &&
         std::chrono::steady_clock::now() < deadline) {
    rig.motors->update(now());
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_EQ(rig.motors->state().joints[index(Joint::right_eye)].position_deg, 5.0);
  rig.motors.reset();  // joins the step thread before the fake is read
}

TEST(GpioHeadMotors, ConfigErrorsNameTheParameter) {
  GpioBoardConfig c = Rig::manual_config();
  c.axes[index(Joint::tilt)].home_line = c.axes[index(Joint::pan)].step_line;
  try {
    GpioHeadMotors m(c, std::make_unique<FakeGpioLines>(std::vector<FakeAxis>{}));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("axes.tilt.lines"), std::string::npos) << e.what();
  }
  c = Rig::manual_config();
  c.axes[index(Joint::pan)].steps_per_deg = 5000.0;  // 1 MHz at 200 °/s
  EXPECT_THROW(GpioHeadMotors(c, std::make_unique<FakeGpioLines>(std::vector<FakeAxis>{})),
               std::invalid_argument);
}

TEST(GpiodLines, MissingChipIsReportedWithItsName) {
  try {
    GpiodLines lines("gpiochip-fovea-none", {{0, false}}, {}, "fovea-test");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("GPIO chip 'gpiochip-fovea-none' cannot be opened"),
              std::string::npos)
        << e.what();
  }
}

TEST(GpiodLines, OpeningTheBoardOnAMissingChipThrows) {
  GpioBoardConfig c = default_gpio_board_config();
  c.chip = "gpiochip-fovea-none";
  EXPECT_THROW(open_gpio_head_motors(c), std::runtime_error);
}

TEST(GpiodLines, HardwareChipOpens) {
  std::string chip;
  std::error_code ignored;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ignored))
    if (entry.path().filename().string().starts_with("gpiochip")) chip = entry.path().string();
  if (chip.empty()) GTEST_SKIP() << "no /dev/gpiochip*: this machine has no GPIO chip to open";
  const GpioChipInfo info = probe_gpio_chip(chip);
  EXPECT_GT(info.num_lines, 0u) << chip;
  // No line is requested: driving outputs on an unknown board could move hardware.
}

}  // namespace
}  // namespace fovea::hal::real
