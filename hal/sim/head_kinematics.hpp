#pragma once
// Kinematics of a Baltazar-like head (report §1.1, figs. 1.1-1.2): pan about the vertical
// axis, then tilt about the horizontal axis, then two eyes verging about their own vertical
// axes. Frames: the head base frame has x right, y up, z forward with its origin on the pan
// axis; cameras use OpenCV's frame (x right, y down, z forward).

#include <Eigen/Geometry>

#include "fovea/hal/head_motors.hpp"

namespace fovea::hal::sim {

/// Offsets of the head, metres. The report gives no dimensions: the defaults are a plausible
/// humanoid head, to be replaced by measurements of the real one.
struct HeadGeometry {
  double baseline_m = 0.20;        ///< between the two eye (vergence) axes
  double tilt_height_m = 0.10;     ///< tilt axis above the base origin, along the pan axis
  double tilt_forward_m = 0.0;     ///< tilt axis in front of the pan axis
  double eye_height_m = 0.05;      ///< plane of the optical axes above the tilt axis
  double eye_forward_m = 0.05;     ///< eye axes in front of the tilt axis
  double camera_forward_m = 0.02;  ///< optical centre in front of the eye axis, on the optical axis
};

/// Joint angles that put a point on both optical axes.
struct Fixation {
  PerJoint<double> joints_deg{};
  double vergence_deg = 0.0;  ///< left_eye - right_eye
  bool reachable = false;     ///< false when the point is too close to the tilt axis
};

/// Direction of a point seen from the base origin.
struct Direction {
  double azimuth_deg = 0.0;    ///< positive to the right
  double elevation_deg = 0.0;  ///< positive up
  double range_m = 0.0;        ///< distance from the base origin
};

/// A pose given as pan, tilt, version and vergence (a scenario's `<head>`), as joints: each eye
/// at the version plus or minus half the vergence.
PerJoint<double> head_joints_deg(double pan_deg, double tilt_deg, double version_deg,
                                 double vergence_deg);

Eigen::Vector3d point_from_direction(const Direction& direction);
Direction direction_from_point(const Eigen::Vector3d& point_m);

class HeadKinematics {
 public:
  /// Throws std::invalid_argument for a baseline <= 0 or non-finite offsets.
  explicit HeadKinematics(const HeadGeometry& geometry);

  /// Pose of a camera in the base frame (world_from_camera, camera in OpenCV axes).
  Eigen::Isometry3d camera_pose(const PerJoint<double>& joints_deg, bool left_eye) const;

  /// Closed-form fixation: pan brings the point into the head's mid-sagittal plane, tilt
  /// into the plane of the optical axes, each eye then turns onto it.
  Fixation fixation(const Eigen::Vector3d& point_m) const;

  const HeadGeometry& geometry() const noexcept { return geometry_; }

 private:
  HeadGeometry geometry_;
};

}  // namespace fovea::hal::sim
