#include "hal/real/step_planner.hpp"

#include <algorithm>
#include <cmath>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::real {

StepPlanner::StepPlanner(double acceleration_steps_s2) : acceleration_(acceleration_steps_s2) {
  detail::require_positive("acceleration_steps_s2", acceleration_steps_s2);
}

void StepPlanner::move_to(std::int64_t target, double max_rate, std::int64_t now_ns) noexcept {
  target_ = target;
  max_rate_ = std::max(max_rate, 1.0);
  if (at_rest()) last_ns_ = now_ns;
  plan(last_ns_);
}

void StepPlanner::stop(std::int64_t now_ns) noexcept {
  if (at_rest()) {
    target_ = position_;
    return;
  }
  // Stopping distance v^2 / 2a, rounded up so the planner never has to brake harder.
  const double speed = std::abs(velocity_);
  const auto distance = static_cast<std::int64_t>(std::ceil(speed * speed / (2.0 * acceleration_)));
  move_to(position_ + (velocity_ >= 0.0 ? distance : -distance), max_rate_, now_ns);
}

void StepPlanner::halt() noexcept {
  target_ = position_;
  velocity_ = 0.0;
  next_ns_ = kNever;
}

void StepPlanner::redefine_position(std::int64_t position) noexcept {
  target_ += position - position_;
  position_ = position;
}

void StepPlanner::take_step() noexcept {
  if (at_rest()) return;
  position_ += next_direction_;
  velocity_ = next_velocity_;
  last_ns_ = next_ns_;
  // On the target a stepper stops from its last, slow step: it is below the motor's
  // start-stop speed (at most sqrt(2a) steps/s here), so no further ramp is needed.
  if (position_ == target_) velocity_ = 0.0;
  plan(last_ns_);
}

void StepPlanner::plan(std::int64_t from_ns) noexcept {
  const std::int64_t remaining = target_ - position_;
  if (remaining == 0 && velocity_ == 0.0) {
    next_ns_ = kNever;
    return;
  }
  const double a = acceleration_;
  double speed = std::abs(velocity_);
  int direction = velocity_ > 0.0 ? 1 : velocity_ < 0.0 ? -1 : (remaining > 0 ? 1 : -1);
  const int wanted = remaining > 0 ? 1 : remaining < 0 ? -1 : 0;

  // Accelerate, cruise or brake for the coming step: brake when moving the wrong way, when
  // within the stopping distance v^2 / 2a of the target, or when above the rate limit.
  double alpha = 0.0;
  // Exact braking shrinks the stopping distance by exactly one step per step, so the test
  // sits on the boundary every step: the relative slack keeps round-off from flipping it
  // to acceleration half way down the ramp.
  const double stopping_steps = speed * speed / (2.0 * a) * (1.0 + 1e-9);
  if (direction != wanted || static_cast<double>(std::abs(remaining)) <= stopping_steps ||
      speed > max_rate_ * (1.0 + 1e-9)) {
    alpha = -a;
  } else if (speed < max_rate_) {
    alpha = a;
  }

  // Time to travel one step at constant acceleration: 1 = v dt + a dt^2 / 2.
  double dt = 0.0;
  double speed_after = speed;
  if (alpha > 0.0) {
    dt = (-speed + std::sqrt(speed * speed + 2.0 * alpha)) / alpha;
    speed_after = std::min(speed + alpha * dt, max_rate_);
  } else if (alpha == 0.0) {
    dt = 1.0 / speed;
  } else {
    double discriminant = speed * speed - 2.0 * a;
    // A ramp planned to end exactly on the target reaches zero here up to round-off.
    if (discriminant < 0.0 && discriminant > -1e-6 * speed * speed) discriminant = 0.0;
    if (discriminant < 0.0) {
      // Comes to rest before the next step: restart from rest toward the target (this is
      // also how a reversal happens).
      const std::int64_t rest_ns = from_ns + static_cast<std::int64_t>(speed / a * 1e9);
      velocity_ = 0.0;
      if (wanted == 0) {
        next_ns_ = kNever;
        return;
      }
      direction = wanted;
      dt = std::sqrt(2.0 / a);
      next_direction_ = direction;
      next_velocity_ = direction * std::min(a * dt, max_rate_);
      next_ns_ = rest_ns + static_cast<std::int64_t>(dt * 1e9);
      return;
    }
    speed_after = std::sqrt(discriminant);
    dt = (speed - speed_after) / a;
  }
  next_direction_ = direction;
  next_velocity_ = direction * speed_after;
  next_ns_ = from_ns + static_cast<std::int64_t>(std::llround(dt * 1e9));
}

}  // namespace fovea::hal::real
