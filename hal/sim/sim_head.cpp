#include "hal/sim/sim_head.hpp"

namespace fovea::hal::sim {

SimHead::SimHead(const SimHeadConfig& config)
    : SimHead(config, load_scenario(config.scenario_path, config.scenario_options)) {}

namespace {
ServoConfig servo_for(const SimHeadConfig& config, const Scenario& scenario) {
  ServoConfig servo = config.servo;
  if (config.start_at_scenario_pose) servo.initial_position_deg = scenario.start_joints_deg;
  return servo;
}
}  // namespace

SimHead::SimHead(const SimHeadConfig& config, Scenario scenario)
    : config_(config),
      scenario_(std::move(scenario)),
      kinematics_(config.geometry),
      motors_(std::make_unique<SimHeadMotors>(servo_for(config, scenario_))),
      camera_(std::make_unique<SimStereoCamera>(config.camera, kinematics_, scenario_, *motors_)) {}

GroundTruth SimHead::ground_truth(std::int64_t now_ns) const noexcept {
  GroundTruth truth = sim::ground_truth(scenario_, kinematics_, now_ns - config_.camera.start_ns,
                                        positions_deg(motors_->state()));
  truth.stamp_ns = now_ns;
  return truth;
}

}  // namespace fovea::hal::sim
