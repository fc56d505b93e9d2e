#pragma once
// The whole simulated head in one object: motors, cameras and ground truth over one
// scenario, all driven by passed-in time (lockstep, faster than real time if wanted).

#include <memory>
#include <string>

#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/scenario.hpp"
#include "hal/sim/sim_head_motors.hpp"
#include "hal/sim/sim_stereo_camera.hpp"

namespace fovea::hal::sim {

struct SimHeadConfig {
  HeadGeometry geometry{};
  ServoConfig servo{};
  SimCameraConfig camera{};
  std::string scenario_path;  ///< XML scenario (hal/README.md)
  ScenarioOptions scenario_options{};
  /// true: the joints start at the scenario's <head> pose (servo.initial_position_deg is then
  /// ignored); false: at servo.initial_position_deg (sim_head: false with start_fixated).
  bool start_at_scenario_pose = false;
};

class SimHead {
 public:
  /// Loads the scenario file; throws ScenarioError or std::invalid_argument.
  explicit SimHead(const SimHeadConfig& config);
  /// Uses an already parsed scenario.
  SimHead(const SimHeadConfig& config, Scenario scenario);

  SimHeadMotors& motors() noexcept { return *motors_; }
  SimStereoCamera& camera() noexcept { return *camera_; }
  const Scenario& scenario() const noexcept { return scenario_; }
  const HeadKinematics& kinematics() const noexcept { return kinematics_; }

  /// Ground truth at `now_ns` on the caller's clock, the eyes where the motors have them.
  GroundTruth ground_truth(std::int64_t now_ns) const noexcept;

 private:
  SimHeadConfig config_;
  Scenario scenario_;
  HeadKinematics kinematics_;
  std::unique_ptr<SimHeadMotors> motors_;
  std::unique_ptr<SimStereoCamera> camera_;
};

}  // namespace fovea::hal::sim
