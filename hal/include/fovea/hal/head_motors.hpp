#pragma once
/// @file
/// The motor interface of a Baltazar-like stereo head: pan, then tilt, then two eyes that
/// verge about vertical axes.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace fovea::hal {

/// Joints in kinematic order. Angles are in degrees; positive pan and eye angles turn the
/// optical axis to the right (+x), positive tilt turns it up (+y). Vergence is
/// left_eye - right_eye (report eq. 3.5, V = θL − θR): positive when the eyes converge.
enum class Joint : std::size_t { pan = 0, tilt = 1, left_eye = 2, right_eye = 3 };
inline constexpr std::size_t kJointCount = 4;
inline constexpr std::array<Joint, kJointCount> kAllJoints{Joint::pan, Joint::tilt, Joint::left_eye,
                                                           Joint::right_eye};

constexpr std::size_t index(Joint joint) noexcept { return static_cast<std::size_t>(joint); }
std::string_view to_string(Joint joint) noexcept;

template <typename T>
using PerJoint = std::array<T, kJointCount>;

struct JointLimits {
  double min_deg = -45.0;
  double max_deg = 45.0;
  double max_velocity_deg_s = 200.0;
  double max_acceleration_deg_s2 = 2000.0;
};

struct JointState {
  double position_deg = 0.0;
  double velocity_deg_s = 0.0;
};

enum class ControlMode { idle, position, velocity, homing };

enum class HomingState { not_homed, homing, homed, failed };
const char* to_string(HomingState state) noexcept;

/// Counters kept by the safety layer (see safety.hpp).
struct SafetyCounters {
  std::uint64_t rejected_non_finite = 0;  ///< NaN or infinite commands dropped
  std::uint64_t clamped = 0;              ///< commands moved inside the joint limits
  std::uint64_t rejected_state = 0;       ///< commands while disabled or not homed
  std::uint64_t watchdog_stops = 0;       ///< times the watchdog stopped motion
};

struct HeadState {
  std::int64_t stamp_ns = 0;  ///< time of the last update()
  PerJoint<JointState> joints{};
  PerJoint<ControlMode> modes{};
  bool enabled = false;
  HomingState homing = HomingState::not_homed;
  SafetyCounters safety{};
};

/// Every joint's position in `state`, deg.
inline PerJoint<double> positions_deg(const HeadState& state) noexcept {
  PerJoint<double> q{};
  for (Joint j : kAllJoints) q[index(j)] = state.joints[index(j)].position_deg;
  return q;
}

enum class CommandResult {
  accepted,
  clamped,  ///< accepted after clamping into the limits
  rejected_non_finite,
  rejected_disabled,
  rejected_not_homed,
};
const char* to_string(CommandResult result) noexcept;

/// Motors of the head.
///
/// Time is passed in: every call that can change motion takes `now_ns` on the caller's
/// clock, and update(now_ns) advances the motors to that time, so a lockstep simulation can
/// run faster than real time. Times must not decrease. Motion commands need the motors
/// enabled and homed; they are checked against the limits and the watchdog by the safety
/// layer (SafetyGuard) every implementation uses. Command and update paths do not throw.
class HeadMotors {
 public:
  virtual ~HeadMotors() = default;

  virtual const PerJoint<JointLimits>& limits() const noexcept = 0;

  virtual void enable(std::int64_t now_ns) noexcept = 0;
  /// Disabling stops motion at once (the drives lose torque); the position is kept.
  virtual void disable(std::int64_t now_ns) noexcept = 0;

  /// Moves to `position_deg` with a velocity- and acceleration-limited profile.
  virtual CommandResult command_position(Joint joint, double position_deg,
                                         std::int64_t now_ns) noexcept = 0;
  /// Moves at `velocity_deg_s` until the soft limit, a new command, or the watchdog.
  virtual CommandResult command_velocity(Joint joint, double velocity_deg_s,
                                         std::int64_t now_ns) noexcept = 0;
  /// Decelerates every joint to rest within its acceleration limit.
  virtual void stop(std::int64_t now_ns) noexcept = 0;

  /// Starts homing all joints; progress is reported in state().homing.
  virtual void start_homing(std::int64_t now_ns) noexcept = 0;

  /// Advances the motors to `now_ns` and runs the watchdog.
  virtual void update(std::int64_t now_ns) noexcept = 0;

  virtual HeadState state() const noexcept = 0;
};

}  // namespace fovea::hal
