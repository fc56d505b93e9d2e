#include "hal/sim/head_kinematics.hpp"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

namespace fovea::hal::sim {
namespace {

PerJoint<double> joints(double pan, double tilt, double left, double right) {
  return {pan, tilt, left, right};
}

TEST(HeadKinematics, RestPoseLooksAlongZWithOpenCvAxes) {
  HeadGeometry g;
  HeadKinematics k(g);
  const Eigen::Isometry3d left = k.camera_pose(joints(0, 0, 0, 0), true);
  const Eigen::Isometry3d right = k.camera_pose(joints(0, 0, 0, 0), false);
  const double height = g.tilt_height_m + g.eye_height_m;
  const double ahead = g.tilt_forward_m + g.eye_forward_m + g.camera_forward_m;
  EXPECT_TRUE(left.translation().isApprox(Eigen::Vector3d(-g.baseline_m / 2, height, ahead)));
  EXPECT_TRUE(right.translation().isApprox(Eigen::Vector3d(g.baseline_m / 2, height, ahead)));
  EXPECT_TRUE(left.linear().col(2).isApprox(Eigen::Vector3d::UnitZ()));   // optical axis
  EXPECT_TRUE(left.linear().col(1).isApprox(-Eigen::Vector3d::UnitY()));  // image y is down
}

TEST(HeadKinematics, SignConventions) {
  HeadKinematics k(HeadGeometry{});
  EXPECT_GT(k.camera_pose(joints(10, 0, 0, 0), true).linear().col(2).x(), 0.1);  // pan right
  EXPECT_GT(k.camera_pose(joints(0, 10, 0, 0), true).linear().col(2).y(), 0.1);  // tilt up
  EXPECT_GT(k.camera_pose(joints(0, 0, 10, 0), true).linear().col(2).x(), 0.1);  // eye right
  EXPECT_LT(k.camera_pose(joints(0, 0, 0, -10), false).linear().col(2).x(), -0.1);
}

TEST(HeadKinematics, FixationPutsTargetOnBothOpticalAxes) {
  HeadGeometry g;
  g.tilt_forward_m = 0.03;
  g.camera_forward_m = 0.04;
  HeadKinematics k(g);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> az(-40, 40), el(-25, 25), depth(0.4, 4.0);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p = point_from_direction({az(rng), el(rng), depth(rng)});
    const Fixation f = k.fixation(p);
    ASSERT_TRUE(f.reachable);
    for (bool left : {true, false}) {
      const Eigen::Vector3d in_camera = k.camera_pose(f.joints_deg, left).inverse() * p;
      ASSERT_GT(in_camera.z(), 0.0);
      EXPECT_NEAR(in_camera.x() / in_camera.z(), 0.0, 1e-9) << "target " << p.transpose();
      EXPECT_NEAR(in_camera.y() / in_camera.z(), 0.0, 1e-9) << "target " << p.transpose();
    }
  }
}

TEST(HeadKinematics, VergenceGrowsAsTheTargetComesCloser) {
  HeadKinematics k(HeadGeometry{});
  double previous = 0.0;
  for (double depth : {4.0, 2.0, 1.0, 0.5, 0.3}) {
    const Fixation f = k.fixation(point_from_direction({0.0, 0.0, depth}));
    EXPECT_NEAR(f.joints_deg[index(Joint::left_eye)], -f.joints_deg[index(Joint::right_eye)],
                1e-12);
    EXPECT_GT(f.vergence_deg, previous);
    previous = f.vergence_deg;
  }
  // Far away the eyes are parallel: 2 atan(b / 2 / d) -> 0.
  EXPECT_LT(k.fixation(point_from_direction({0.0, 0.0, 1000.0})).vergence_deg, 0.02);
}

TEST(HeadKinematics, DirectionRoundTrip) {
  const Direction d{12.5, -7.0, 1.7};
  const Direction back = direction_from_point(point_from_direction(d));
  EXPECT_NEAR(back.azimuth_deg, d.azimuth_deg, 1e-12);
  EXPECT_NEAR(back.elevation_deg, d.elevation_deg, 1e-12);
  EXPECT_NEAR(back.range_m, d.range_m, 1e-12);
}

TEST(HeadKinematics, RejectsBadGeometry) {
  HeadGeometry g;
  g.baseline_m = 0.0;
  EXPECT_THROW(HeadKinematics{g}, std::invalid_argument);
}

}  // namespace
}  // namespace fovea::hal::sim
