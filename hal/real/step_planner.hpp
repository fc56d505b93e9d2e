#pragma once
// Trapezoidal step generation for one stepper axis, as a pure function of its state: the
// planner says when the next step is due and in which direction; the caller emits it and
// commits it. Integer step positions, times in ns, no clock and no I/O.

#include <cstdint>
#include <limits>

namespace fovea::hal::real {

class StepPlanner {
 public:
  static constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

  /// Throws std::invalid_argument for a non-positive acceleration.
  explicit StepPlanner(double acceleration_steps_s2);

  /// Moves to `target_steps`, cruising at no more than `max_rate_steps_s`. Starting from
  /// rest, the first step is planned from `now_ns`.
  void move_to(std::int64_t target_steps, double max_rate_steps_s, std::int64_t now_ns) noexcept;
  /// Decelerates to rest as fast as the acceleration allows.
  void stop(std::int64_t now_ns) noexcept;
  /// Stops at once (drive disabled): no further steps.
  void halt() noexcept;
  /// Declares the current position to be `position_steps` (homing), keeping the motion.
  void redefine_position(std::int64_t position_steps) noexcept;

  /// Time of the next step, kNever when at rest on the target.
  std::int64_t next_step_ns() const noexcept { return next_ns_; }
  /// +1 or -1: the direction of the next step.
  int next_direction() const noexcept { return next_direction_; }
  /// Commits the planned step and plans the one after.
  void take_step() noexcept;

  std::int64_t position_steps() const noexcept { return position_; }
  std::int64_t target_steps() const noexcept { return target_; }
  /// Signed speed of the last step (steps/s), 0 at rest.
  double rate_steps_s() const noexcept { return velocity_; }
  bool at_rest() const noexcept { return next_ns_ == kNever; }

 private:
  void plan(std::int64_t from_ns) noexcept;

  double acceleration_;
  double max_rate_ = 1.0;
  std::int64_t position_ = 0;
  std::int64_t target_ = 0;
  double velocity_ = 0.0;     // signed, steps/s, after the last step
  std::int64_t last_ns_ = 0;  // time of the last step (or of the start from rest)
  std::int64_t next_ns_ = kNever;
  int next_direction_ = 1;
  double next_velocity_ = 0.0;  // signed speed once the planned step is taken
};

}  // namespace fovea::hal::real
