#include "hal/sim/sim_stereo_camera.hpp"

#include <opencv2/core.hpp>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {

GroundTruth ground_truth(const Scenario& scenario, const HeadKinematics& kinematics,
                         std::int64_t scenario_time_ns) noexcept {
  GroundTruth truth;
  truth.stamp_ns = scenario_time_ns;
  truth.target = scenario.target_at(scenario_time_ns);
  truth.target_m = point_from_direction(truth.target);
  truth.fixation = kinematics.fixation(truth.target_m);
  return truth;
}

SimStereoCamera::SimStereoCamera(const SimCameraConfig& config, const HeadKinematics& kinematics,
                                 const Scenario& scenario, const HeadMotors& motors)
    : config_(config),
      kinematics_(kinematics),
      scenario_(scenario),
      motors_(motors),
      background_(TexturePyramid::build(scenario.background.image)),
      target_(TexturePyramid::build(scenario.target.image)),
      left_(config.left, config.effects, config.seed),
      right_(config.right, config.effects, config.seed ^ 0x5bd1e995u) {
  if (config.left.width_px != config.right.width_px ||
      config.left.height_px != config.right.height_px) {
    detail::throw_out_of_range("right.width_px", config.right.width_px,
                               "(must match left.width_px and left.height_px)");
  }
  info_.width_px = config.left.width_px;
  info_.height_px = config.left.height_px;
  info_.cv_type = CV_8UC3;
  info_.encoding = "bgr8";
  info_.has_intrinsics = true;
  info_.left = config.left;
  info_.right = config.right;
}

bool SimStereoCamera::grab(std::int64_t now_ns, StereoFrame& frame) noexcept {
  const Direction target = scenario_.target_at(now_ns - config_.start_ns);
  const Eigen::Vector3d centre = point_from_direction(target);
  // The target plane faces the base origin: its normal is the line of sight.
  const Eigen::Vector3d forward = centre.normalized();
  const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
  const Eigen::Vector3d up = forward.cross(right);

  const HeadGeometry& g = kinematics_.geometry();
  std::array<TexturedPlane, 2> planes;
  planes[0] = {
      &background_,
      Eigen::Vector3d(0.0, g.tilt_height_m + g.eye_height_m, scenario_.background_distance_m),
      Eigen::Vector3d::UnitX(),
      Eigen::Vector3d::UnitY(),
      scenario_.background.width_m,
      scenario_.background.height_m};
  planes[1] = {&target_, centre, right, up, scenario_.target.width_m, scenario_.target.height_m};

  const HeadState state = motors_.state();
  PerJoint<double> q{};
  for (Joint j : kAllJoints) q[index(j)] = state.joints[index(j)].position_deg;
  frame.allocate(info_);
  left_.render(planes, kinematics_.camera_pose(q, true), frame.left);
  right_.render(planes, kinematics_.camera_pose(q, false), frame.right);
  frame.left_stamp_ns = frame.right_stamp_ns = now_ns;
  frame.sequence = status_.frames++;
  return true;
}

}  // namespace fovea::hal::sim
