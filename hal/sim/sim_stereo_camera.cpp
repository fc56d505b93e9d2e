#include "hal/sim/sim_stereo_camera.hpp"

#include <opencv2/core.hpp>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {

TexturedPlane plane_of(const SceneObject& object, const TexturePyramid* texture,
                       std::int64_t scenario_time_ns) noexcept {
  const Eigen::Vector3d centre = point_from_direction(object.at(scenario_time_ns));
  const Eigen::Vector3d forward = centre.normalized();
  const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
  const Eigen::Vector3d up = forward.cross(right);
  return {texture, centre, right, up, object.plane.width_m, object.plane.height_m};
}

bool occluded(const Scenario& scenario, std::int64_t scenario_time_ns,
              const Eigen::Vector3d& eye_m) noexcept {
  const Eigen::Vector3d target = point_from_direction(scenario.target_at(scenario_time_ns));
  const Eigen::Vector3d ray = target - eye_m;
  for (const SceneObject& object : scenario.objects) {
    const TexturedPlane p = plane_of(object, nullptr, scenario_time_ns);
    const Eigen::Vector3d normal = p.right_unit.cross(p.up_unit);
    const double denominator = normal.dot(ray);
    if (std::abs(denominator) < 1e-12) continue;  // the segment runs along the plane
    // Where the segment eye + s (target - eye) meets the plane; s < 1 is nearer than the target.
    const double s = normal.dot(p.center_m - eye_m) / denominator;
    if (!(s > 0.0 && s < 1.0)) continue;
    const Eigen::Vector3d offset = eye_m + s * ray - p.center_m;
    if (std::abs(offset.dot(p.right_unit)) <= p.width_m / 2 &&
        std::abs(offset.dot(p.up_unit)) <= p.height_m / 2)
      return true;
  }
  return false;
}

GroundTruth ground_truth(const Scenario& scenario, const HeadKinematics& kinematics,
                         std::int64_t scenario_time_ns,
                         const PerJoint<double>& joints_deg) noexcept {
  GroundTruth truth;
  truth.stamp_ns = scenario_time_ns;
  truth.target = scenario.target_at(scenario_time_ns);
  truth.target_m = point_from_direction(truth.target);
  truth.fixation = kinematics.fixation(truth.target_m);
  truth.target_jumps = scenario.target_jumps_at(scenario_time_ns);
  if (!scenario.objects.empty()) {
    for (const bool left : {true, false}) {
      const Eigen::Vector3d eye = kinematics.camera_pose(joints_deg, left).translation();
      truth.target_occluded = truth.target_occluded || occluded(scenario, scenario_time_ns, eye);
    }
  }
  return truth;
}

SimStereoCamera::SimStereoCamera(const SimCameraConfig& config, const HeadKinematics& kinematics,
                                 const Scenario& scenario, const HeadMotors& motors)
    : config_(config),
      kinematics_(kinematics),
      scenario_(scenario),
      motors_(motors),
      background_(TexturePyramid::build(scenario.background.image)),
      target_(TexturePyramid::build(scenario.target.plane.image)),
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
  if (scenario.objects.size() > Scenario::kMaxObjects)
    detail::throw_out_of_range("scenario objects", static_cast<double>(scenario.objects.size()),
                               "(at most 6: the renderer draws 8 planes)");
  objects_.reserve(scenario.objects.size());
  for (const SceneObject& o : scenario.objects)
    objects_.push_back(TexturePyramid::build(o.plane.image));
}

bool SimStereoCamera::grab(std::int64_t now_ns, StereoFrame& frame) noexcept {
  render(now_ns, positions_deg(motors_.state()), frame);
  return true;
}

void SimStereoCamera::render(std::int64_t now_ns, const PerJoint<double>& joints_deg,
                             StereoFrame& frame) noexcept {
  const std::int64_t t = now_ns - config_.start_ns;
  const HeadGeometry& g = kinematics_.geometry();
  std::array<TexturedPlane, EyeRenderer::kMaxPlanes> planes;
  planes[0] = {
      &background_,
      Eigen::Vector3d(0.0, g.tilt_height_m + g.eye_height_m, scenario_.background_distance_m),
      Eigen::Vector3d::UnitX(),
      Eigen::Vector3d::UnitY(),
      scenario_.background.width_m,
      scenario_.background.height_m};
  planes[1] = plane_of(scenario_.target, &target_, t);
  std::size_t count = 2;
  for (std::size_t i = 0; i < objects_.size(); ++i)
    planes[count++] = plane_of(scenario_.objects[i], &objects_[i], t);

  frame.allocate(info_);
  const std::span<const TexturedPlane> scene(planes.data(), count);
  left_.render(scene, kinematics_.camera_pose(joints_deg, true), frame.left);
  right_.render(scene, kinematics_.camera_pose(joints_deg, false), frame.right);
  frame.left_stamp_ns = frame.right_stamp_ns = now_ns;
  frame.sequence = status_.frames++;
}

}  // namespace fovea::hal::sim
