#pragma once
/// @file
/// The safety layer shared by the simulated and the real head: limit clamping, rejection of
/// non-finite commands, and a command watchdog, all on passed-in time.

#include <cstdint>

#include "fovea/hal/head_motors.hpp"

namespace fovea::hal {

struct SafetyConfig {
  /// Motion stops when no motion command came for this long (caller's clock).
  std::int64_t watchdog_timeout_ns = 200'000'000;
};

/// Checks every motion command before an implementation of HeadMotors acts on it.
/// Plain state, no virtuals, no clock: the implementation passes the time in.
class SafetyGuard {
 public:
  /// Throws std::invalid_argument naming a limit or the timeout that is out of range.
  SafetyGuard(const PerJoint<JointLimits>& limits, const SafetyConfig& config);

  /// Validates a position command; on acceptance `position_deg` is inside the joint limits
  /// and the watchdog is fed.
  CommandResult check_position(Joint joint, double& position_deg, bool enabled, bool homed,
                               std::int64_t now_ns) noexcept;
  /// Validates a velocity command; on acceptance |velocity_deg_s| is within the limit.
  CommandResult check_velocity(Joint joint, double& velocity_deg_s, bool enabled, bool homed,
                               std::int64_t now_ns) noexcept;

  /// True once when motion was commanded and no command followed for the timeout: the
  /// caller must then stop. Re-arms with the next accepted command.
  bool watchdog_expired(std::int64_t now_ns) noexcept;
  /// Tells the watchdog that nothing moves any more (stop, disable), so it does not fire.
  void disarm() noexcept { armed_ = false; }

  const PerJoint<JointLimits>& limits() const noexcept { return limits_; }
  const SafetyConfig& config() const noexcept { return config_; }
  const SafetyCounters& counters() const noexcept { return counters_; }

 private:
  CommandResult admit(bool finite, bool enabled, bool homed) noexcept;

  PerJoint<JointLimits> limits_;
  SafetyConfig config_;
  SafetyCounters counters_{};
  bool armed_ = false;
  std::int64_t last_command_ns_ = 0;
};

/// Validates joint limits (finite, min < max, positive velocity and acceleration).
void validate_limits(const PerJoint<JointLimits>& limits);

}  // namespace fovea::hal
