// A generated scenario of the suite (hal/sim/scenario_suite.hpp) as the simulator's cameras render
// it, with 1 grey level of noise, at whatever joints a test gives: the offline harness in which a
// tracking core meets the suite's scenes pair by pair, with no loop around it (the head fixating
// the target exactly, or turned off it by a known amount).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core/types.hpp>
#include <string>

#include "hal/sim/scenario.hpp"
#include "hal/sim/scenario_suite.hpp"
#include "hal/sim/sim_head_motors.hpp"
#include "hal/sim/sim_stereo_camera.hpp"

namespace fovea::test {

class SuiteScene {
 public:
  /// Scenario `index` of the suite of `seed` (10: the suite the closing notes quote).
  explicit SuiteScene(int index, std::uint64_t seed = 10)
      : scenario_(hal::sim::parse_scenario(
            hal::sim::generate_scenario(seed, index),
            "suite-" + std::to_string(seed) + "-" + std::to_string(index), "")),
        cameras_(camera(), kinematics_, scenario_, motors_) {
    frame_.allocate(cameras_.info());
  }
  /// The pair exposed at `t_ns` with the joints at `q` (the frame is reused by the next call).
  const hal::StereoFrame& render(std::int64_t t_ns, const hal::PerJoint<double>& q) {
    cameras_.render(t_ns, q, frame_);
    return frame_;
  }
  hal::sim::GroundTruth truth(std::int64_t t_ns, const hal::PerJoint<double>& q = {}) const {
    return hal::sim::ground_truth(scenario_, kinematics_, t_ns, q);
  }
  /// The joints that fixate the target at `t_ns`.
  hal::PerJoint<double> fixating(std::int64_t t_ns) const {
    return truth(t_ns).fixation.joints_deg;
  }
  /// Where the target's centre is in one eye seen at joints q, px from the image centre.
  cv::Point2d target_in(bool left, std::int64_t t_ns, const hal::PerJoint<double>& q) const {
    const Eigen::Vector3d c = kinematics_.camera_pose(q, left).inverse() * truth(t_ns, q).target_m;
    const hal::CameraIntrinsics k;
    return {k.fx_px * c.x() / c.z(), k.fy_px * c.y() / c.z()};
  }
  cv::Point2d target_in_left(std::int64_t t_ns, const hal::PerJoint<double>& q) const {
    return target_in(true, t_ns, q);
  }
  double duration_s() const { return scenario_.duration_s; }

 private:
  static hal::sim::SimCameraConfig camera() {
    hal::sim::SimCameraConfig c;
    c.effects.noise_sigma = 1.0;
    return c;
  }
  hal::sim::HeadKinematics kinematics_{hal::sim::HeadGeometry{}};
  hal::sim::Scenario scenario_;
  hal::sim::SimHeadMotors motors_{hal::sim::ServoConfig{}};  // not read: render() is given joints
  hal::sim::SimStereoCamera cameras_;
  hal::StereoFrame frame_;
};

}  // namespace fovea::test
