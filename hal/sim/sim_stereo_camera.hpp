#pragma once
// A simulated stereo pair: renders the scenario from the joint angles the motors report.

#include <array>
#include <cstdint>
#include <vector>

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
  Fixation fixation;               ///< pan, tilt, eyes and vergence that fixate it (deg)
  std::uint32_t target_jumps = 0;  ///< Scenario::target_jumps_at
  bool target_occluded = false;    ///< another object hides the target's centre from an eye
};

/// The ground truth at scenario time t, with the eyes where `joints_deg` puts them (for
/// the occlusion test).
GroundTruth ground_truth(const Scenario& scenario, const HeadKinematics& kinematics,
                         std::int64_t scenario_time_ns,
                         const PerJoint<double>& joints_deg) noexcept;

/// The rectangle of a scene object at one time: centred on its direction, facing the base
/// origin (its normal is the line of sight), its texture's top edge up.
TexturedPlane plane_of(const SceneObject& object, const TexturePyramid* texture,
                       std::int64_t scenario_time_ns) noexcept;

/// True when the segment from `eye_m` to the target's centre passes through another object's
/// rectangle nearer than the target.
bool occluded(const Scenario& scenario, std::int64_t scenario_time_ns,
              const Eigen::Vector3d& eye_m) noexcept;

class SimStereoCamera final : public StereoCamera {
 public:
  /// Keeps references to `kinematics`, `scenario` and `motors`: they must outlive it.
  SimStereoCamera(const SimCameraConfig& config, const HeadKinematics& kinematics,
                  const Scenario& scenario, const HeadMotors& motors);

  const StereoCameraInfo& info() const noexcept override { return info_; }
  /// Renders the scene at `now_ns` from the motors' current state; both stamps are now_ns.
  bool grab(std::int64_t now_ns, StereoFrame& frame) noexcept override;
  /// Renders the scene at `now_ns` seen with the joints at `joints_deg` (read at the exposure),
  /// without reading the motors: what a render on another thread than the motors' uses
  /// (RenderWorker). One caller at a time: the eyes' noise streams are the camera's.
  void render(std::int64_t now_ns, const PerJoint<double>& joints_deg, StereoFrame& frame) noexcept;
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
  std::vector<TexturePyramid> objects_;  ///< one per Scenario::objects
  EyeRenderer left_;
  EyeRenderer right_;
};

}  // namespace fovea::hal::sim
