#include "fovea/hal/safety.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal {

void validate_limits(const PerJoint<JointLimits>& limits) {
  for (Joint joint : kAllJoints) {
    const JointLimits& l = limits[index(joint)];
    const std::string name = "limits." + std::string(to_string(joint));
    detail::require_in(name + ".min_deg", l.min_deg, -360.0, 360.0);
    detail::require_in(name + ".max_deg", l.max_deg, -360.0, 360.0);
    if (!(l.min_deg < l.max_deg)) {
      std::ostringstream valid;
      valid << "(" << l.min_deg << ", 360] (above min_deg)";
      detail::throw_out_of_range(name + ".max_deg", l.max_deg, valid.str());
    }
    detail::require_positive(name + ".max_velocity_deg_s", l.max_velocity_deg_s);
    detail::require_positive(name + ".max_acceleration_deg_s2", l.max_acceleration_deg_s2);
  }
}

SafetyGuard::SafetyGuard(const PerJoint<JointLimits>& limits, const SafetyConfig& config)
    : limits_(limits), config_(config) {
  validate_limits(limits);
  detail::require_in<std::int64_t>("watchdog_timeout_ns", config.watchdog_timeout_ns, 1,
                                   60'000'000'000);
}

CommandResult SafetyGuard::admit(bool finite, bool enabled, bool homed) noexcept {
  if (!finite) {
    ++counters_.rejected_non_finite;
    return CommandResult::rejected_non_finite;
  }
  if (!enabled) {
    ++counters_.rejected_state;
    return CommandResult::rejected_disabled;
  }
  if (!homed) {
    ++counters_.rejected_state;
    return CommandResult::rejected_not_homed;
  }
  return CommandResult::accepted;
}

CommandResult SafetyGuard::check_position(Joint joint, double& position_deg, bool enabled,
                                          bool homed, std::int64_t now_ns) noexcept {
  const CommandResult admitted = admit(std::isfinite(position_deg), enabled, homed);
  if (admitted != CommandResult::accepted) return admitted;
  armed_ = true;
  last_command_ns_ = now_ns;
  const JointLimits& l = limits_[index(joint)];
  const double clamped = std::clamp(position_deg, l.min_deg, l.max_deg);
  if (clamped != position_deg) {
    ++counters_.clamped;
    position_deg = clamped;
    return CommandResult::clamped;
  }
  return CommandResult::accepted;
}

CommandResult SafetyGuard::check_velocity(Joint joint, double& velocity_deg_s, bool enabled,
                                          bool homed, std::int64_t now_ns) noexcept {
  const CommandResult admitted = admit(std::isfinite(velocity_deg_s), enabled, homed);
  if (admitted != CommandResult::accepted) return admitted;
  armed_ = true;
  last_command_ns_ = now_ns;
  const double v_max = limits_[index(joint)].max_velocity_deg_s;
  const double clamped = std::clamp(velocity_deg_s, -v_max, v_max);
  if (clamped != velocity_deg_s) {
    ++counters_.clamped;
    velocity_deg_s = clamped;
    return CommandResult::clamped;
  }
  return CommandResult::accepted;
}

bool SafetyGuard::watchdog_expired(std::int64_t now_ns) noexcept {
  if (!armed_ || now_ns - last_command_ns_ < config_.watchdog_timeout_ns) return false;
  armed_ = false;
  ++counters_.watchdog_stops;
  return true;
}

}  // namespace fovea::hal
