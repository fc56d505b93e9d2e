#pragma once
// Simulated motors: per joint a velocity- and acceleration-limited servo whose commands
// take effect after a fixed latency. Time only advances through update(now_ns).

#include <array>
#include <cstdint>

#include "fovea/hal/head_motors.hpp"
#include "fovea/hal/safety.hpp"

namespace fovea::hal::sim {

/// Limits of a Baltazar-like head; the report gives none, so these are conservative
/// placeholders: pan ±60°, tilt ±30°, eyes ±30°, 200 °/s, 2000 °/s².
PerJoint<JointLimits> default_head_limits();

struct ServoConfig {
  PerJoint<JointLimits> limits = default_head_limits();
  std::int64_t latency_ns = 10'000'000;          ///< command to motion onset
  std::int64_t integration_step_ns = 1'000'000;  ///< largest integration step
  PerJoint<double> initial_position_deg{};       ///< where the joints are at power-on
  PerJoint<double> home_position_deg{};          ///< where homing leaves them
  double homing_velocity_deg_s = 50.0;
  bool start_homed = true;  ///< a simulation usually starts ready to move
  bool start_enabled = true;
  SafetyConfig safety{};
};

class SimHeadMotors final : public HeadMotors {
 public:
  /// Throws std::invalid_argument naming the parameter out of range.
  explicit SimHeadMotors(const ServoConfig& config);

  const PerJoint<JointLimits>& limits() const noexcept override { return guard_.limits(); }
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

  /// The joint positions (deg) the cameras see.
  PerJoint<double> positions_deg() const noexcept;

 private:
  struct Axis {
    double position_deg = 0.0;
    double velocity_deg_s = 0.0;
    ControlMode mode = ControlMode::idle;
    double setpoint = 0.0;  // position (deg) or velocity (deg/s) by mode
  };
  struct Pending {
    std::int64_t apply_ns = 0;
    Joint joint = Joint::pan;
    ControlMode mode = ControlMode::idle;
    double value = 0.0;
  };
  static constexpr std::size_t kMaxPending = 256;

  void enqueue(const Pending& command) noexcept;
  void apply(const Pending& command) noexcept;
  void integrate(double dt_s) noexcept;

  ServoConfig config_;
  SafetyGuard guard_;
  PerJoint<Axis> axes_{};
  std::array<Pending, kMaxPending> pending_{};
  std::size_t pending_head_ = 0;
  std::size_t pending_count_ = 0;
  std::int64_t now_ns_ = 0;
  bool enabled_ = false;
  HomingState homing_ = HomingState::not_homed;
};

}  // namespace fovea::hal::sim
