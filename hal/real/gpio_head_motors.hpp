#pragma once
// The real motor board: four stepper drivers (STEP, DIR, ENABLE outputs; HOME switch input)
// on GPIO lines, trapezoidal step generation and homing. The step loop runs in its own
// thread on the steady clock, or, with `threaded = false`, synchronously inside update()
// on the passed-in time (tests, lockstep replay).

#include <array>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "fovea/hal/head_motors.hpp"
#include "fovea/hal/safety.hpp"
#include "hal/real/gpio_lines.hpp"
#include "hal/real/step_planner.hpp"

namespace fovea::hal::real {

struct GpioAxisConfig {
  unsigned step_line = 0;
  unsigned dir_line = 1;
  unsigned enable_line = 2;
  unsigned home_line = 3;
  bool step_active_low = false;
  bool dir_active_low = false;
  bool enable_active_low = true;   ///< most stepper drivers enable on a low level
  bool home_active_low = true;     ///< a normally-open switch to ground with a pull-up
  bool invert_direction = false;   ///< DIR active means negative joint motion
  double steps_per_deg = 100.0;    ///< motor steps x microstepping x gear ratio / 360
  double home_switch_deg = -32.0;  ///< joint angle at which the home switch closes
  int homing_direction = -1;       ///< toward the switch: -1 or +1
  double homing_velocity_deg_s = 10.0;
  double homing_max_travel_deg = 400.0;  ///< give up (HomingState::failed) beyond this
  double park_deg = 0.0;                 ///< where homing leaves the joint
};

struct GpioBoardConfig {
  std::string chip = "gpiochip0";
  std::string consumer = "fovea-head";
  PerJoint<JointLimits> limits{};  ///< soft limits, velocity and acceleration per joint
  PerJoint<GpioAxisConfig> axes{};
  std::int64_t step_pulse_ns = 2'000;  ///< STEP high time (threaded mode busy-waits it)
  bool threaded = true;
  SafetyConfig safety{};
};

/// A board config with distinct lines per joint (0..15 on one chip) and the limits of
/// the simulated head; to be edited for the real wiring.
GpioBoardConfig default_gpio_board_config();

/// The lines `config` needs, in the form GpiodLines takes.
void line_requests(const GpioBoardConfig& config, std::vector<LineRequest>& outputs,
                   std::vector<LineRequest>& inputs);

class GpioHeadMotors final : public HeadMotors {
 public:
  /// Validates `config` (std::invalid_argument naming the parameter) and takes `lines`
  /// (GpiodLines over config.chip, or a fake). Starts the step thread when threaded.
  GpioHeadMotors(const GpioBoardConfig& config, std::unique_ptr<GpioLines> lines);
  ~GpioHeadMotors() override;
  GpioHeadMotors(const GpioHeadMotors&) = delete;
  GpioHeadMotors& operator=(const GpioHeadMotors&) = delete;

  const PerJoint<JointLimits>& limits() const noexcept override { return limits_; }
  void enable(std::int64_t now_ns) noexcept override;
  void disable(std::int64_t now_ns) noexcept override;
  CommandResult command_position(Joint joint, double position_deg,
                                 std::int64_t now_ns) noexcept override;
  CommandResult command_velocity(Joint joint, double velocity_deg_s,
                                 std::int64_t now_ns) noexcept override;
  void stop(std::int64_t now_ns) noexcept override;
  void start_homing(std::int64_t now_ns) noexcept override;
  void update(std::int64_t now_ns) noexcept override;
  HeadState state() const noexcept override;

  /// The lines, for tests that inspect a fake.
  const GpioLines& lines() const noexcept { return *lines_; }

 private:
  enum class Phase { idle, back_off, seek, park, done, failed };
  struct Axis {
    StepPlanner planner{1.0};
    ControlMode mode = ControlMode::idle;
    Phase homing = Phase::idle;
    std::int64_t homing_start_steps = 0;
    int dir_level = -1;  // last DIR written, -1 = unknown
  };

  std::int64_t steps(Joint j, double deg) const noexcept;
  double rate(Joint j, double deg_s) const noexcept;
  void advance(std::int64_t until_ns) noexcept;                // lock held
  void emit_step(std::size_t i, std::int64_t t_ns) noexcept;   // lock held
  void after_step(std::size_t i, std::int64_t t_ns) noexcept;  // lock held
  void stop_locked(std::int64_t t_ns) noexcept;
  void run();
  std::int64_t clock_ns() const noexcept;

  GpioBoardConfig config_;
  PerJoint<JointLimits> limits_;
  std::unique_ptr<GpioLines> lines_;
  SafetyGuard guard_;
  PerJoint<Axis> axes_;
  bool enabled_ = false;
  HomingState homing_ = HomingState::not_homed;
  std::int64_t now_ns_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool quit_ = false;
  std::thread thread_;
};

/// Requests the lines of `config` on `config.chip` through libgpiod and builds the board.
/// Throws std::runtime_error when the chip or a line cannot be had, std::invalid_argument
/// for bad parameters.
std::unique_ptr<GpioHeadMotors> open_gpio_head_motors(const GpioBoardConfig& config);

}  // namespace fovea::hal::real
