#include "hal/sim/sim_head.hpp"

namespace fovea::hal::sim {

SimHead::SimHead(const SimHeadConfig& config)
    : SimHead(config, load_scenario(config.scenario_path, config.scenario_options)) {}

SimHead::SimHead(const SimHeadConfig& config, Scenario scenario)
    : config_(config),
      scenario_(std::move(scenario)),
      kinematics_(config.geometry),
      motors_(std::make_unique<SimHeadMotors>(config.servo)),
      camera_(std::make_unique<SimStereoCamera>(config.camera, kinematics_, scenario_, *motors_)) {}

GroundTruth SimHead::ground_truth(std::int64_t now_ns) const noexcept {
  GroundTruth truth = sim::ground_truth(scenario_, kinematics_, now_ns - config_.camera.start_ns);
  truth.stamp_ns = now_ns;
  return truth;
}

}  // namespace fovea::hal::sim
