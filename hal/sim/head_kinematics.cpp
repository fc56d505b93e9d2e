#include "hal/sim/head_kinematics.hpp"

#include <cmath>
#include <numbers>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// Pan and eye angles turn +z toward +x: a right-handed rotation about +y.
Eigen::Matrix3d rotation_about_vertical(double angle_deg) {
  return Eigen::AngleAxisd(angle_deg * kDegToRad, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

// Tilt turns +z toward +y (up): a rotation about -x.
Eigen::Matrix3d rotation_for_tilt(double angle_deg) {
  return Eigen::AngleAxisd(-angle_deg * kDegToRad, Eigen::Vector3d::UnitX()).toRotationMatrix();
}

}  // namespace

PerJoint<double> head_joints_deg(double pan_deg, double tilt_deg, double version_deg,
                                 double vergence_deg) {
  PerJoint<double> q{};
  q[index(Joint::pan)] = pan_deg;
  q[index(Joint::tilt)] = tilt_deg;
  q[index(Joint::left_eye)] = version_deg + vergence_deg / 2.0;
  q[index(Joint::right_eye)] = version_deg - vergence_deg / 2.0;
  return q;
}

Eigen::Vector3d point_from_direction(const Direction& d) {
  const double az = d.azimuth_deg * kDegToRad;
  const double el = d.elevation_deg * kDegToRad;
  return {d.range_m * std::cos(el) * std::sin(az), d.range_m * std::sin(el),
          d.range_m * std::cos(el) * std::cos(az)};
}

Direction direction_from_point(const Eigen::Vector3d& p) {
  return {std::atan2(p.x(), p.z()) * kRadToDeg,
          std::atan2(p.y(), std::hypot(p.x(), p.z())) * kRadToDeg, p.norm()};
}

HeadKinematics::HeadKinematics(const HeadGeometry& g) : geometry_(g) {
  detail::require_positive("baseline_m", g.baseline_m);
  detail::require_in("tilt_height_m", g.tilt_height_m, -1.0, 1.0);
  detail::require_in("tilt_forward_m", g.tilt_forward_m, -1.0, 1.0);
  detail::require_in("eye_height_m", g.eye_height_m, -1.0, 1.0);
  detail::require_in("eye_forward_m", g.eye_forward_m, -1.0, 1.0);
  detail::require_in("camera_forward_m", g.camera_forward_m, -1.0, 1.0);
}

Eigen::Isometry3d HeadKinematics::camera_pose(const PerJoint<double>& q_deg, bool left_eye) const {
  const HeadGeometry& g = geometry_;
  Eigen::Isometry3d base_from_pan = Eigen::Isometry3d::Identity();
  base_from_pan.linear() = rotation_about_vertical(q_deg[index(Joint::pan)]);

  Eigen::Isometry3d pan_from_tilt = Eigen::Isometry3d::Identity();
  pan_from_tilt.translation() = Eigen::Vector3d(0.0, g.tilt_height_m, g.tilt_forward_m);
  pan_from_tilt.linear() = rotation_for_tilt(q_deg[index(Joint::tilt)]);

  const double side = left_eye ? -0.5 : 0.5;  // x points right, so the left eye is at -b/2
  Eigen::Isometry3d tilt_from_eye = Eigen::Isometry3d::Identity();
  tilt_from_eye.translation() =
      Eigen::Vector3d(side * g.baseline_m, g.eye_height_m, g.eye_forward_m);
  tilt_from_eye.linear() =
      rotation_about_vertical(q_deg[index(left_eye ? Joint::left_eye : Joint::right_eye)]);

  Eigen::Isometry3d eye_from_camera = Eigen::Isometry3d::Identity();
  eye_from_camera.translation() = Eigen::Vector3d(0.0, 0.0, g.camera_forward_m);
  eye_from_camera.linear() = Eigen::Vector3d(1.0, -1.0, 1.0).asDiagonal();  // y down

  return base_from_pan * pan_from_tilt * tilt_from_eye * eye_from_camera;
}

Fixation HeadKinematics::fixation(const Eigen::Vector3d& p) const {
  const HeadGeometry& g = geometry_;
  Fixation f;
  // The eyes are symmetric about the pan axis, so pan puts the point at x = 0.
  const double pan_deg = std::atan2(p.x(), p.z()) * kRadToDeg;
  const Eigen::Vector3d in_pan = rotation_about_vertical(pan_deg).transpose() * p;

  // In the tilt axis' (y, z) plane the point is at polar (rho, phi); after tilting by theta
  // its height is rho sin(phi - theta), which must equal the eye height:
  // theta = phi - asin(h / rho).
  const double y = in_pan.y() - g.tilt_height_m;
  const double z = in_pan.z() - g.tilt_forward_m;
  const double rho = std::hypot(y, z);
  if (rho <= std::abs(g.eye_height_m)) return f;
  const double phi = std::atan2(y, z);
  const double tilt_rad = phi - std::asin(g.eye_height_m / rho);
  const double depth_in_tilt = y * std::sin(tilt_rad) + z * std::cos(tilt_rad);

  // Each eye turns about its own vertical axis onto the point; the optical centre lies on
  // the optical axis, so the axis passes through the eye's pivot.
  const double ahead = depth_in_tilt - g.eye_forward_m;
  if (ahead <= 0.0) return f;
  const double half = 0.5 * g.baseline_m;
  f.joints_deg[index(Joint::pan)] = pan_deg;
  f.joints_deg[index(Joint::tilt)] = tilt_rad * kRadToDeg;
  f.joints_deg[index(Joint::left_eye)] = std::atan2(half, ahead) * kRadToDeg;
  f.joints_deg[index(Joint::right_eye)] = std::atan2(-half, ahead) * kRadToDeg;
  f.vergence_deg = f.joints_deg[index(Joint::left_eye)] - f.joints_deg[index(Joint::right_eye)];
  f.reachable = true;
  return f;
}

}  // namespace fovea::hal::sim
