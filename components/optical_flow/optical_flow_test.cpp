#include "optical_flow/optical_flow.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "allocation_counter.hpp"
#include "hal/sim/sim_head.hpp"
#include "serial_opencv.hpp"
#include "zdf/zdf.hpp"

// Allocations are counted by tests/support/allocation_counter (linked into this test).

namespace fovea::optical_flow {
namespace {

using hal::index;
using hal::Joint;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kFrameNs = 33'333'333;

TEST(OpticalFlowConfig, RejectsOutOfRangeParametersByName) {
  const logpolar::Retina retina(160, 120);
  try {
    NormalFlow f(retina, Config{.min_cells = 1});
    FAIL() << "accepted min_cells = 1";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'min_cells' = 1 is out of range [2, 16777216]"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(NormalFlow(retina, Config{.min_eigen_ratio = 2.0}), std::invalid_argument);
}

TEST(OpticalFlow, GaussianWrapsAroundTheSectorsAndKeepsTheMean) {
  cv::Mat impulse = cv::Mat::zeros(30, 64, CV_32FC1);
  impulse.at<float>(10, 0) = 1.0f;
  cv::Mat out, scratch;
  smooth_log_polar(impulse, out, scratch);
  const float sum = static_cast<float>(cv::sum(kGaussianTaps)[0]);
  const float centre = kGaussianTaps[3] / sum;
  EXPECT_NEAR(out.at<float>(10, 0), centre * centre, 1e-6);
  // Sector 63 neighbours sector 0: the kernel wraps, symmetrically.
  EXPECT_NEAR(out.at<float>(10, 63), out.at<float>(10, 1), 1e-7);
  EXPECT_NEAR(out.at<float>(10, 61), kGaussianTaps[0] / sum * centre, 1e-6);
  EXPECT_NEAR(out.at<float>(10, 4), 0.0f, 1e-9);
  EXPECT_NEAR(out.at<float>(7, 0), kGaussianTaps[0] / sum * centre, 1e-6);
  EXPECT_NEAR(cv::sum(out)[0], 1.0, 1e-5);
  // Rings do not wrap: an impulse on ring 0 stays near ring 0, and a constant stays constant.
  cv::Mat flat(30, 64, CV_32FC1, cv::Scalar(42.0f));
  smooth_log_polar(flat, out, scratch);
  double lo, hi;
  cv::minMaxLoc(out, &lo, &hi);
  EXPECT_NEAR(lo, 42.0, 1e-4);
  EXPECT_NEAR(hi, 42.0, 1e-4);
}

// A smooth random texture translated by (vx, vy) px/s, sampled at 30 Hz.
cv::Mat shifted_texture(const cv::Mat& texture, double dx_px, double dy_px, cv::Size size) {
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, dx_px - 100, 0, 1, dy_px - 100);
  cv::Mat out;
  cv::warpAffine(texture, out, shift, size, cv::INTER_CUBIC, cv::BORDER_REFLECT);
  return out;
}

TEST(OpticalFlow, RecoversAKnownTranslation) {
  const logpolar::Retina retina(320, 240);
  cv::Mat noise(440, 520, CV_8UC1);
  cv::RNG rng(3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat texture;
  cv::GaussianBlur(noise, texture, cv::Size(0, 0), 2.5);
  cv::normalize(texture, texture, 0, 255, cv::NORM_MINMAX);
  const cv::Mat full(retina.map_size(), CV_8UC1, cv::Scalar(255));
  for (const auto& [vx, vy] : {std::pair{30.0, -15.0}, std::pair{-20.0, 25.0}}) {
    NormalFlow flow(retina, Config{});
    cv::Mat map;
    bool ready = false;
    for (int k = 0; k < 4; ++k) {
      retina.map(shifted_texture(texture, vx * k / 30.0, vy * k / 30.0, {320, 240}), map);
      ready = flow.update(map, map, kFrameNs);
      EXPECT_EQ(ready, k >= 2) << k;  // time smoothing needs three frames
    }
    ASSERT_TRUE(ready);
    const Velocity v = flow.estimate(full);
    ASSERT_TRUE(v.valid);
    EXPECT_NEAR(v.x_px_s, vx, 0.1 * std::abs(vx)) << vx << " " << vy;
    EXPECT_NEAR(v.y_px_s, vy, 0.1 * std::abs(vy)) << vx << " " << vy;
    // The normal flow of a cell is the projection of the velocity on its gradient direction.
    const int r = 40, s = 17;
    const float gx = flow.gradient_x().at<float>(r, s), gy = flow.gradient_y().at<float>(r, s);
    const float un = flow.normal_flow_x().at<float>(r, s),
                vn = flow.normal_flow_y().at<float>(r, s);
    EXPECT_NEAR(un * gy - vn * gx, 0.0, 1e-3 * (std::abs(un) + std::abs(vn)) * std::hypot(gx, gy));
  }
}

TEST(OpticalFlow, NotValidWithoutHistoryTooFewCellsOrOneGradientDirection) {
  const logpolar::Retina retina(160, 120);
  NormalFlow flow(retina, Config{});
  const cv::Mat full(retina.map_size(), CV_8UC1, cv::Scalar(255));
  EXPECT_FALSE(flow.estimate(full).valid);  // no frames yet
  // Vertical stripes only (∂I/∂y = 0): the aperture problem, no 2-D velocity.
  cv::Mat stripes(120, 160, CV_8UC1);
  for (int x = 0; x < 160; ++x) stripes.col(x).setTo(128 + 100 * std::sin(x / 3.0));
  cv::Mat map;
  for (int k = 0; k < 3; ++k) {
    cv::Mat shifted;
    const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, 0.5 * k, 0, 1, 0);
    cv::warpAffine(stripes, shifted, m, stripes.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    retina.map(shifted, map);
    flow.update(map, map, kFrameNs);
  }
  ASSERT_TRUE(flow.ready());
  EXPECT_FALSE(flow.estimate(full).valid);
  EXPECT_FALSE(flow.estimate(cv::Mat::zeros(retina.map_size(), CV_8UC1)).valid);
  EXPECT_FALSE(flow.update(map, map, 0));  // dt <= 0 restarts the history
  EXPECT_FALSE(flow.ready());
}

// The target moves at a known angular speed with the eyes still and verged on its path; the
// velocity over the ZDF mask is compared with the projected motion of the target's centre.
void run_sim_motion(const char* field, double from_deg, double to_deg) {
  const std::string xml = std::string(R"(<scenario name="flow" duration_s="3" seed="1">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3" depth_m="1.0" )") +
                          field + "=\"" + std::to_string(from_deg) + R"(">
    <ramp start_s="0" end_s="1.5" )" +
                          field + "=\"" + std::to_string(to_deg) + R"("/>
  </target>
</scenario>)";
  hal::sim::SimHeadConfig config;
  hal::sim::SimHead head(config,
                         hal::sim::parse_scenario(xml, "flow.xml", FOVEA_SOURCE_DIR "/hal/sim"));
  // Fixate where the target is half-way (t = 0.75 s) and keep still.
  const hal::sim::Fixation fix = head.kinematics().fixation(head.ground_truth(750 * kMs).target_m);
  for (Joint j : hal::kAllJoints) head.motors().command_position(j, fix.joints_deg[index(j)], 0);
  for (std::int64_t t = 0; t <= 400 * kMs; t += kMs) head.motors().update(t);

  const logpolar::Retina retina(640, 480);
  zdf::Filter zdf(retina, zdf::Config{.min_neighbours = 1});
  NormalFlow flow(retina, Config{});
  hal::StereoFrame frame;
  cv::Mat grey, left, right, mask;
  double sum_x = 0.0, sum_y = 0.0, truth_x = 0.0, truth_y = 0.0;
  int n = 0;
  for (std::int64_t t = 500 * kMs; t <= 1000 * kMs; t += kFrameNs) {
    ASSERT_TRUE(head.camera().grab(t, frame));
    cv::cvtColor(frame.left, grey, cv::COLOR_BGR2GRAY);
    retina.map(grey, left);
    cv::cvtColor(frame.right, grey, cv::COLOR_BGR2GRAY);
    retina.map(grey, right);
    ASSERT_TRUE(zdf.apply(left, right, mask));
    if (!flow.update(left, right, kFrameNs)) continue;
    const Velocity v = flow.estimate(mask);
    ASSERT_TRUE(v.valid) << t;
    sum_x += v.x_px_s;
    sum_y += v.y_px_s;
    // Truth: the target centre's image velocity in both eyes, averaged (eq. 4.14), at the time
    // the derivatives are centred on (one frame back with time smoothing).
    const std::int64_t tc = t - kFrameNs;
    for (bool left_eye : {true, false}) {
      const Eigen::Isometry3d camera_from_world =
          head.kinematics().camera_pose(fix.joints_deg, left_eye).inverse();
      const Eigen::Vector3d a = camera_from_world * head.ground_truth(tc - kMs).target_m;
      const Eigen::Vector3d b = camera_from_world * head.ground_truth(tc + kMs).target_m;
      truth_x += 0.5 * 534.0 * (b.x() / b.z() - a.x() / a.z()) / 2e-3;
      truth_y += 0.5 * 534.0 * (b.y() / b.z() - a.y() / a.z()) / 2e-3;
    }
    ++n;
  }
  ASSERT_GE(n, 10);
  const double ex = sum_x / n, ey = sum_y / n, tx = truth_x / n, ty = truth_y / n;
  std::printf(
      "%s %+.0f -> %+.0f deg in 1.5 s: image velocity (%.1f, %.1f) px/s, truth (%.1f, %.1f)\n",
      field, from_deg, to_deg, ex, ey, tx, ty);
  const bool horizontal = std::string(field) == "azimuth_deg";
  const double main_est = horizontal ? ex : ey, main_truth = horizontal ? tx : ty;
  const double cross_est = horizontal ? ey : ex;
  EXPECT_GT(std::abs(main_truth), 30.0);
  EXPECT_GT(main_est * main_truth, 0.0);  // right sign
  EXPECT_NEAR(main_est, main_truth, 0.2 * std::abs(main_truth));
  EXPECT_LT(std::abs(cross_est), 0.2 * std::abs(main_truth));
}

TEST(OpticalFlow, TargetMovingRightOnTheSimulatedHead) { run_sim_motion("azimuth_deg", -3.0, 3.0); }
TEST(OpticalFlow, TargetMovingDownOnTheSimulatedHead) {
  run_sim_motion("elevation_deg", 3.0, -3.0);
}

TEST(OpticalFlow, UpdateAndEstimateDoNotAllocate) {
  const fovea::test::SerialOpenCv serial;  // every allocation on this thread, and counted
  const logpolar::Retina retina(320, 240);
  cv::Mat noise(240, 320, CV_8UC1), map_a, map_b;
  cv::RNG(5).fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  retina.map(noise, map_a);
  retina.map(shifted_texture(noise, 100.7, 100.3, {320, 240}), map_b);
  const cv::Mat full(retina.map_size(), CV_8UC1, cv::Scalar(255));
  NormalFlow flow(retina, Config{});
  // Steady state: after a first estimate (OpenCV sets up per-thread state on first use of a
  // function, which shows when this test runs alone).
  long before = 0;
  for (int k = 0; k < 9; ++k) {
    if (k == 3) before = fovea::test::allocation_count();
    flow.update(k % 2 ? map_a : map_b, k % 2 ? map_a : map_b, kFrameNs);
    if (flow.ready()) flow.estimate(full);
  }
  EXPECT_TRUE(flow.ready());
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
}

}  // namespace
}  // namespace fovea::optical_flow
