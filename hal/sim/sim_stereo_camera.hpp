#pragma once
// A simulated stereo pair: renders the scenario from the joint angles the motors report.

#include <array>
#include <cstdint>

#include "fovea/hal/head_motors.hpp"
#include "fovea/hal/stereo_camera.hpp"
#include "hal/sim/eye_renderer.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/scenario.hpp"

namespace fovea::hal::sim {

struct SimCameraConfig {
  CameraIntrinsics left{};  ///< 640x480, f = 534 px (the opencv-doc stereo rig) by default
  CameraIntrinsics right{};
  ImageEffects effects{};
  std::uint64_t seed = 1;     ///< noise; the two eyes draw from differently seeded streams
  std::int64_t start_ns = 0;  ///< caller's time of the scenario's t = 0
};

/// Where the target is and how the head would fixate it, at one time.
struct GroundTruth {
  std::int64_t stamp_ns = 0;
  Direction target;  ///< azimuth, elevation (deg) and depth (m) from the base origin
  Eigen::Vector3d target_m = Eigen::Vector3d::Zero();  ///< in the base frame
  Fixation fixation;  ///< pan, tilt, eyes and vergence that fixate it (deg)
};

GroundTruth ground_truth(const Scenario& scenario, const HeadKinematics& kinematics,
                         std::int64_t scenario_time_ns) noexcept;

class SimStereoCamera final : public StereoCamera {
 public:
  /// Keeps references to `kinematics`, `scenario` and `motors`: they must outlive it.
  SimStereoCamera(const SimCameraConfig& config, const HeadKinematics& kinematics,
                  const Scenario& scenario, const HeadMotors& motors);

  const StereoCameraInfo& info() const noexcept override { return info_; }
  /// Renders the scene at `now_ns` from the motors' current state; both stamps are now_ns.
  bool grab(std::int64_t now_ns, StereoFrame& frame) noexcept override;
  const CameraStatus& status() const noexcept override { return status_; }

 private:
  SimCameraConfig config_;
  const HeadKinematics& kinematics_;
  const Scenario& scenario_;
  const HeadMotors& motors_;
  StereoCameraInfo info_;
  CameraStatus status_;
  TexturePyramid background_;
  TexturePyramid target_;
  EyeRenderer left_;
  EyeRenderer right_;
};

}  // namespace fovea::hal::sim
