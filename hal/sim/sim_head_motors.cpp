#include "hal/sim/sim_head_motors.hpp"

#include <algorithm>
#include <cmath>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {

PerJoint<JointLimits> default_head_limits() {
  PerJoint<JointLimits> limits{};
  limits[index(Joint::pan)] = {-60.0, 60.0, 200.0, 2000.0};
  limits[index(Joint::tilt)] = {-30.0, 30.0, 200.0, 2000.0};
  limits[index(Joint::left_eye)] = {-30.0, 30.0, 200.0, 2000.0};
  limits[index(Joint::right_eye)] = {-30.0, 30.0, 200.0, 2000.0};
  return limits;
}

SimHeadMotors::SimHeadMotors(const ServoConfig& config)
    : config_(config), guard_(config.limits, config.safety) {
  detail::require_in<std::int64_t>("latency_ns", config.latency_ns, 0, 1'000'000'000);
  detail::require_in<std::int64_t>("integration_step_ns", config.integration_step_ns, 1'000,
                                   10'000'000);
  detail::require_positive("homing_velocity_deg_s", config.homing_velocity_deg_s);
  for (Joint j : kAllJoints) {
    const JointLimits& l = config.limits[index(j)];
    const std::string name(to_string(j));
    detail::require_in("initial_position_deg." + name, config.initial_position_deg[index(j)],
                       l.min_deg, l.max_deg);
    detail::require_in("home_position_deg." + name, config.home_position_deg[index(j)], l.min_deg,
                       l.max_deg);
    axes_[index(j)].position_deg = config.initial_position_deg[index(j)];
  }
  enabled_ = config.start_enabled;
  homing_ = config.start_homed ? HomingState::homed : HomingState::not_homed;
}

void SimHeadMotors::enable(std::int64_t) noexcept { enabled_ = true; }

void SimHeadMotors::disable(std::int64_t) noexcept {
  enabled_ = false;
  // Torque off: the simulated joints stop where they are (friction and brakes).
  for (Axis& a : axes_) {
    a.velocity_deg_s = 0.0;
    a.mode = ControlMode::idle;
  }
  pending_count_ = 0;
  guard_.disarm();
  if (homing_ == HomingState::homing) homing_ = HomingState::not_homed;
}

void SimHeadMotors::enqueue(const Pending& command) noexcept {
  if (pending_count_ == kMaxPending) {
    // Full: commands arrive faster than the latency drains them, so the oldest is applied
    // early rather than a new one lost.
    apply(pending_[pending_head_]);
    pending_head_ = (pending_head_ + 1) % kMaxPending;
    --pending_count_;
  }
  pending_[(pending_head_ + pending_count_) % kMaxPending] = command;
  ++pending_count_;
}

void SimHeadMotors::apply(const Pending& command) noexcept {
  Axis& a = axes_[index(command.joint)];
  a.mode = command.mode;
  a.setpoint = command.value;
}

CommandResult SimHeadMotors::command_position(Joint joint, double position_deg,
                                              std::int64_t now_ns) noexcept {
  const CommandResult r =
      guard_.check_position(joint, position_deg, enabled_, homing_ == HomingState::homed, now_ns);
  if (r == CommandResult::accepted || r == CommandResult::clamped)
    enqueue({now_ns + config_.latency_ns, joint, ControlMode::position, position_deg});
  return r;
}

CommandResult SimHeadMotors::command_velocity(Joint joint, double velocity_deg_s,
                                              std::int64_t now_ns) noexcept {
  const CommandResult r =
      guard_.check_velocity(joint, velocity_deg_s, enabled_, homing_ == HomingState::homed, now_ns);
  if (r == CommandResult::accepted || r == CommandResult::clamped)
    enqueue({now_ns + config_.latency_ns, joint, ControlMode::velocity, velocity_deg_s});
  return r;
}

void SimHeadMotors::stop(std::int64_t) noexcept {
  // A stop overrides whatever is still in flight.
  pending_count_ = 0;
  for (Axis& a : axes_) a.mode = ControlMode::idle;
  guard_.disarm();
  if (homing_ == HomingState::homing) homing_ = HomingState::not_homed;
}

void SimHeadMotors::start_homing(std::int64_t) noexcept {
  if (!enabled_) return;
  pending_count_ = 0;
  guard_.disarm();
  homing_ = HomingState::homing;
  for (Joint j : kAllJoints) {
    axes_[index(j)].mode = ControlMode::homing;
    axes_[index(j)].setpoint = config_.home_position_deg[index(j)];
  }
}

void SimHeadMotors::integrate(double dt) noexcept {
  bool all_home = true;
  for (Joint j : kAllJoints) {
    Axis& a = axes_[index(j)];
    const JointLimits& l = guard_.limits()[index(j)];
    const double acc = l.max_acceleration_deg_s2;
    // The integration below is semi-implicit Euler (x += v_new dt), so braking from v at
    // a dt per step covers v^2 / 2a + v dt / 2; the highest speed that still stops within
    // d solves that quadratic. The continuous sqrt(2 a d) would overshoot and arrive early.
    const double half_step = 0.5 * acc * dt;
    const auto braking_speed = [&](double d) {
      return -half_step + std::sqrt(half_step * half_step + 2.0 * acc * d);
    };
    double v_max = l.max_velocity_deg_s;
    double v_want = 0.0;
    switch (a.mode) {
      case ControlMode::idle:
        break;
      case ControlMode::velocity:
        v_want = a.setpoint;
        break;
      case ControlMode::homing:
        v_max = std::min(v_max, config_.homing_velocity_deg_s);
        [[fallthrough]];
      case ControlMode::position: {
        // Fastest approach that can still brake in time, and no faster than reaching the
        // target within this step, so the servo settles instead of chattering.
        const double error = a.setpoint - a.position_deg;
        const double speed =
            std::min({v_max, braking_speed(std::abs(error)), std::abs(error) / dt});
        v_want = std::copysign(speed, error);
        break;
      }
    }
    // Soft limits: brake in time to stop at the limit in any mode.
    v_want = std::min(v_want, braking_speed(std::max(0.0, l.max_deg - a.position_deg)));
    v_want = std::max(v_want, -braking_speed(std::max(0.0, a.position_deg - l.min_deg)));
    v_want = std::clamp(v_want, -v_max, v_max);

    a.velocity_deg_s += std::clamp(v_want - a.velocity_deg_s, -acc * dt, acc * dt);
    a.position_deg += a.velocity_deg_s * dt;
    // Settle exactly: the braking profile lands within round-off of the target.
    if ((a.mode == ControlMode::position || a.mode == ControlMode::homing) &&
        std::abs(a.setpoint - a.position_deg) < 1e-9 && std::abs(a.velocity_deg_s) <= acc * dt) {
      a.position_deg = a.setpoint;
      a.velocity_deg_s = 0.0;
    }
    if (a.position_deg > l.max_deg || a.position_deg < l.min_deg) {
      a.position_deg = std::clamp(a.position_deg, l.min_deg, l.max_deg);
      a.velocity_deg_s = 0.0;
    }
    if (a.mode == ControlMode::homing &&
        !(std::abs(a.setpoint - a.position_deg) < 1e-6 && std::abs(a.velocity_deg_s) < 1e-6))
      all_home = false;
  }
  if (homing_ == HomingState::homing && all_home) {
    homing_ = HomingState::homed;
    for (Axis& a : axes_) a.mode = ControlMode::idle;
  }
}

void SimHeadMotors::update(std::int64_t now_ns) noexcept {
  if (now_ns <= now_ns_) return;
  if (guard_.watchdog_expired(now_ns)) stop(now_ns);
  while (now_ns_ < now_ns) {
    const std::int64_t next = std::min(now_ns, now_ns_ + config_.integration_step_ns);
    while (pending_count_ > 0 && pending_[pending_head_].apply_ns <= now_ns_) {
      apply(pending_[pending_head_]);
      pending_head_ = (pending_head_ + 1) % kMaxPending;
      --pending_count_;
    }
    if (enabled_) integrate(static_cast<double>(next - now_ns_) * 1e-9);
    now_ns_ = next;
  }
}

HeadState SimHeadMotors::state() const noexcept {
  HeadState s;
  s.stamp_ns = now_ns_;
  for (Joint j : kAllJoints) {
    s.joints[index(j)] = {axes_[index(j)].position_deg, axes_[index(j)].velocity_deg_s};
    s.modes[index(j)] = axes_[index(j)].mode;
  }
  s.enabled = enabled_;
  s.homing = homing_;
  s.safety = guard_.counters();
  return s;
}

PerJoint<double> SimHeadMotors::positions_deg() const noexcept {
  PerJoint<double> q{};
  for (Joint j : kAllJoints) q[index(j)] = axes_[index(j)].position_deg;
  return q;
}

}  // namespace fovea::hal::sim
