#include "centroid/centroid.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <new>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "allocation_counter.hpp"
#include "hal/sim/sim_head.hpp"
#include "serial_opencv.hpp"
#include "suite_scene.hpp"
#include "zdf/zdf.hpp"

// Allocations are counted by tests/support/allocation_counter (linked into this test).

namespace fovea::centroid {
namespace {

// A filled disk drawn in the image, turned into a log-polar mask (cells at least half covered).
cv::Mat disk_mask(const logpolar::Retina& retina, cv::Point centre, int radius_px) {
  cv::Mat image(retina.height_px(), retina.width_px(), CV_8UC1, cv::Scalar(0));
  cv::circle(image, centre, radius_px, cv::Scalar(255), cv::FILLED);
  cv::Mat map, mask;
  retina.map(image, map);
  cv::compare(map, 127.5, mask, cv::CMP_GT);
  return mask;
}

TEST(CentroidConfig, RejectsOutOfRangeParametersByName) {
  const logpolar::Retina retina(160, 120);
  try {
    Centroid c(retina, Config{.min_area_px = -2.0});
    FAIL() << "accepted min_area_px = -2";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'min_area_px' = -2 is out of range"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Centroid(retina, Config{.half_confidence_area_px = 0.0}), std::invalid_argument);
}

TEST(Centroid, FindsADiskAnywhereWithItsArea) {
  const logpolar::Retina retina(640, 480);
  Centroid centroid(retina, Config{});
  for (const cv::Point c : {cv::Point(320, 240), cv::Point(420, 200), cv::Point(250, 330)}) {
    const int radius = 40;
    const Result r = centroid.compute(disk_mask(retina, c, radius));
    ASSERT_TRUE(r.valid);
    // Relative to the image centre (319.5, 239.5); peripheral cells are several px wide, so
    // their centroids quantise the disk edge.
    EXPECT_NEAR(r.x_px, c.x - 319.5, 2.0) << c;
    EXPECT_NEAR(r.y_px, c.y - 239.5, 2.0) << c;
    const double area = std::numbers::pi * radius * radius;
    EXPECT_NEAR(r.area_px, area, 0.12 * area) << c;
    EXPECT_NEAR(r.spread_px, radius / std::sqrt(2.0), 3.0) << c;  // RMS radius of a disk
    EXPECT_NEAR(r.confidence, r.area_px / (r.area_px + 500.0), 1e-12);
  }
}

TEST(Centroid, WeighsCellsByTheirArea) {
  // A foveal blob and a peripheral blob of equal pixel area: the centroid is halfway between
  // them even though the foveal blob has many more (smaller) cells.
  const logpolar::Retina retina(640, 480);
  Centroid centroid(retina, Config{});
  cv::Mat a = disk_mask(retina, {320, 240}, 15);
  cv::Mat b = disk_mask(retina, {520, 240}, 15);
  const Result ra = centroid.compute(a);
  const Result rb = centroid.compute(b);
  ASSERT_TRUE(ra.valid && rb.valid);
  EXPECT_GT(ra.cells, 3 * rb.cells);
  const Result both = centroid.compute(a | b);
  const double expected = (ra.x_px * ra.area_px + rb.x_px * rb.area_px) / (ra.area_px + rb.area_px);
  EXPECT_NEAR(both.x_px, expected, 1e-9);
  EXPECT_NEAR(both.x_px, 100.0, 8.0);
}

TEST(Centroid, SmallEmptyOrBadMasksAreNotValid) {
  const logpolar::Retina retina(320, 240);
  Centroid centroid(retina, Config{.min_area_px = 100.0});
  const Result empty = centroid.compute(cv::Mat::zeros(retina.map_size(), CV_8UC1));
  EXPECT_FALSE(empty.valid);
  EXPECT_EQ(empty.confidence, 0.0);
  const Result tiny = centroid.compute(disk_mask(retina, {160, 120}, 4));
  EXPECT_FALSE(tiny.valid);
  EXPECT_GT(tiny.area_px, 0.0);
  EXPECT_FALSE(centroid.compute(cv::Mat::zeros(5, 5, CV_8UC1)).valid);
  EXPECT_FALSE(centroid.compute(cv::Mat::zeros(retina.map_size(), CV_32FC1)).valid);
  // The open outer ring pools the image corners: it never counts.
  cv::Mat outer = cv::Mat::zeros(retina.map_size(), CV_8UC1);
  outer.row(outer.rows - 1).setTo(255);
  EXPECT_EQ(centroid.compute(outer).area_px, 0.0);
}

// The ZDF marks a target where it has vertical edges and where cells are small enough to keep its
// texture: densely in some parts, sparsely in others. Here a disk of radius 70 px centred 30 px
// right of the fovea, marked fully in its upper half and in one cell of four in its lower half,
// plus a background match far away. The area-weighted centroid goes where the marks are; the
// extent of the largest cluster is the disk's.
TEST(Centroid, TheExtentOfTheLargestClusterIsTheTargetNotWhereItsMarksAreDense) {
  const logpolar::Retina retina(640, 480);
  cv::Mat mask = disk_mask(retina, {350, 240}, 70);
  for (int cell = 0; cell < retina.cells(); ++cell) {
    if (retina.cell_centre_px(cell).y > 240 && cell % 4 != 0) mask.data[cell] = 0;
  }
  const cv::Mat far = disk_mask(retina, {150, 110}, 14);
  mask |= far;
  Centroid weighted(retina, Config{});
  Centroid extent(retina, Config{.estimate = Estimate::extent, .cluster_dilation_cells = 3,
                                  .extent_trim_cells = 2});
  const Result w = weighted.compute(mask);
  const Result e = extent.compute(mask);
  ASSERT_TRUE(w.valid && e.valid);
  std::printf("area-weighted (%.1f, %.1f) px, extent (%.1f, %.1f) px, disk (30.5, 0.5)\n", w.x_px,
              w.y_px, e.x_px, e.y_px);
  EXPECT_LT(w.y_px, -10.0);  // pulled up to the dense half (and the far blob)
  EXPECT_NEAR(e.x_px, 30.5, 3.0);
  EXPECT_NEAR(e.y_px, 0.5, 3.0);
  // The far match is its own cluster and does not count.
  const Result only_far = extent.compute(far);
  EXPECT_LT(e.area_px, w.area_px - 0.5 * only_far.area_px);
}

TEST(CentroidConfig, RejectsBadClusterAndExtentParameters) {
  const logpolar::Retina retina(160, 120);
  EXPECT_THROW(Centroid(retina, Config{.cluster_dilation_cells = -1}), std::invalid_argument);
  EXPECT_THROW(Centroid(retina, Config{.extent_trim_cells = -1}), std::invalid_argument);
  EXPECT_THROW(Centroid(retina, Config{.estimate = static_cast<Estimate>(7)}),
               std::invalid_argument);
}

TEST(Centroid, ClustersAndExtentDoNotAllocate) {
  const fovea::test::SerialOpenCv serial;  // every allocation on this thread, and counted
  const logpolar::Retina retina(320, 240);
  Centroid centroid(retina, Config{.estimate = Estimate::extent, .cluster_dilation_cells = 3});
  const cv::Mat mask = disk_mask(retina, {170, 110}, 30) | disk_mask(retina, {40, 40}, 8);
  const long before = fovea::test::allocation_count();
  const Result r = centroid.compute(mask);
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  EXPECT_TRUE(r.valid);
}

TEST(Centroid, ComputeDoesNotAllocate) {
  const fovea::test::SerialOpenCv serial;
  const logpolar::Retina retina(320, 240);
  Centroid centroid(retina, Config{});
  const cv::Mat mask = disk_mask(retina, {170, 110}, 20);
  const long before = fovea::test::allocation_count();
  const Result r = centroid.compute(mask);
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  EXPECT_TRUE(r.valid);
}

// The pipeline the tracker sees: SimHead renders, the ZDF marks the target, the centroid says
// where it is. The head looks away from the target by a few degrees with the eyes still verged at
// its depth; the centroid must follow the target's projection.
TEST(Centroid, OfTheZdfMaskFollowsTheTargetOnTheSimulatedHead) {
  hal::sim::SimHeadConfig config;
  config.scenario_path = std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/static.xml";
  const logpolar::Retina retina(640, 480);
  zdf::Filter zdf(retina, zdf::Config{.min_neighbours = 1});
  Centroid centroid(retina, Config{});
  for (const auto& [pan_offset_deg, tilt_offset_deg] :
       {std::pair{0.0, 0.0}, std::pair{4.0, 0.0}, std::pair{-3.0, 2.0}}) {
    hal::sim::SimHead head(config);
    const Eigen::Vector3d target_m = head.ground_truth(0).target_m;
    hal::PerJoint<double> q = head.kinematics().fixation(target_m).joints_deg;
    q[hal::index(hal::Joint::pan)] += pan_offset_deg;
    q[hal::index(hal::Joint::tilt)] += tilt_offset_deg;
    for (hal::Joint j : hal::kAllJoints) head.motors().command_position(j, q[hal::index(j)], 0);
    for (std::int64_t t = 0; t <= 800'000'000; t += 1'000'000) head.motors().update(t);
    hal::StereoFrame frame;
    ASSERT_TRUE(head.camera().grab(800'000'000, frame));
    cv::Mat grey, left, right, mask;
    cv::cvtColor(frame.left, grey, cv::COLOR_BGR2GRAY);
    retina.map(grey, left);
    cv::cvtColor(frame.right, grey, cv::COLOR_BGR2GRAY);
    retina.map(grey, right);
    ASSERT_TRUE(zdf.apply(left, right, mask));
    const Result r = centroid.compute(mask);
    // The target centre in the left image (the retina's), px from the image centre.
    const Eigen::Vector3d pc = head.kinematics().camera_pose(q, true).inverse() * target_m;
    const double tx = 534.0 * pc.x() / pc.z(), ty = 534.0 * pc.y() / pc.z();
    std::printf(
        "pan %+.0f tilt %+.0f deg: centroid (%.1f, %.1f) px, target (%.1f, %.1f) px, area "
        "%.0f px, confidence %.2f\n",
        pan_offset_deg, tilt_offset_deg, r.x_px, r.y_px, tx, ty, r.area_px, r.confidence);
    ASSERT_TRUE(r.valid);
    // The ZDF marks more of the target near the fovea (small cells keep its fine texture and
    // S(ξ) is most lenient there), so the centroid lags the target towards the image centre:
    // measured 36-70 % of the offset (README). Held here: the right direction, at least 30 % of
    // the way, never beyond the target, and within 10 px (1°) when fixated.
    const double offset = std::hypot(tx, ty);
    if (offset < 1.0) {
      EXPECT_LT(std::hypot(r.x_px, r.y_px), 10.0);
    } else {
      const double along = (r.x_px * tx + r.y_px * ty) / offset;
      EXPECT_GT(along, 0.3 * offset);
      EXPECT_LT(along, 1.1 * offset);
    }
    EXPECT_GT(r.confidence, 0.8);
  }
}

// What the report's scheme measures on scenes nobody tuned for: the 40 generated scenarios of suite
// seed 10, the head fixating the target exactly every 0.5 s (the target unoccluded), and the next
// pair 1/30 s later; ZDF and extent centroid as config/sim_tracking.xml sets them. The centroid's
// error from the target's centre is the measurement the tracker gets (centroid README: guide):
// measured, a median of 3.5 px over the scenes' medians, 14 px at their 90th percentile (a
// small low-texture target, background at a similar depth in the same cluster; worst 65 px), 75 %
// of the pairs within 12 px, and 9.1 px (1 deg) RMS from one pair to the next with the head still
// (the camera's noise moves the cluster's outermost cells). The tracker's centroid_noise_deg (2.0
// in the graph) and the guide's agree_px (12) are set from these.
TEST(Centroid, OnTheSuitesScenesTheExtentScattersAboutTheFixatedTarget) {
  const logpolar::Retina retina(640, 480);
  zdf::Filter zdf(
      retina,
      zdf::Config{.quality_threshold = 2.0, .similarity_s0 = 4.0, .min_orientation_ratio = 1.0});
  Centroid centroid(
      retina,
      Config{.estimate = Estimate::extent, .cluster_dilation_cells = 3, .extent_trim_cells = 6});
  cv::Mat grey, left, right, mask;
  auto measure = [&](test::SuiteScene& scene, std::int64_t t_ns, const hal::PerJoint<double>& q) {
    const hal::StereoFrame& f = scene.render(t_ns, q);
    // The zdf component's grey: the mean of the channels (common/logpolar_io.hpp).
    cv::Mat maps[2];
    for (int eye = 0; eye < 2; ++eye) {
      cv::Mat bgr;
      retina.map(eye == 0 ? f.left : f.right, bgr);
      cv::transform(bgr, maps[eye], cv::Matx13f(1.0f / 3, 1.0f / 3, 1.0f / 3));
    }
    EXPECT_TRUE(zdf.apply(maps[0], maps[1], mask));
    return centroid.compute(mask);
  };
  std::vector<double> scene_medians, steps;
  int frames = 0, valid = 0, within_agree = 0;
  for (int index = 0; index < 40; ++index) {
    test::SuiteScene scene(index);
    std::vector<double> errors;
    for (double t_s = 0.3; t_s < scene.duration_s(); t_s += 0.5) {
      const auto t_ns = static_cast<std::int64_t>(t_s * 1e9);
      const hal::PerJoint<double> q = scene.fixating(t_ns);
      if (scene.truth(t_ns, q).target_occluded) continue;
      ++frames;
      const Result a = measure(scene, t_ns, q);
      const Result b = measure(scene, t_ns + 33'333'333, q);  // the head has not moved
      if (!a.valid) continue;
      ++valid;
      const cv::Point2d truth = scene.target_in_left(t_ns, q);
      const double e = std::hypot(a.x_px - truth.x, a.y_px - truth.y);
      errors.push_back(e);
      within_agree += e <= 12.0;
      if (b.valid) steps.push_back(std::hypot(b.x_px - a.x_px, b.y_px - a.y_px));
    }
    ASSERT_FALSE(errors.empty()) << index;
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    scene_medians.push_back(errors[errors.size() / 2]);
  }
  std::sort(scene_medians.begin(), scene_medians.end());
  double step_ms = 0.0;
  for (const double d : steps) step_ms += d * d / steps.size();
  const double median_px = scene_medians[scene_medians.size() / 2];
  const double p90_px = scene_medians[scene_medians.size() * 9 / 10];
  const double step_rms_px = std::sqrt(step_ms / 2.0);  // per pair, from differences of two
  std::cout << frames << " fixated pairs, " << valid << " valid; error from the target's centre: "
            << "scenes' median " << median_px << " px, 90th percentile " << p90_px << " px, worst "
            << scene_medians.back() << " px; within 12 px " << within_agree
            << "; pair-to-pair scatter " << step_rms_px << " px RMS\n";
  EXPECT_GE(valid, 0.95 * frames);
  EXPECT_LE(median_px, 5.0);
  EXPECT_LE(p90_px, 20.0);
  EXPECT_GE(within_agree, 0.6 * valid);
  EXPECT_LE(step_rms_px, 12.0);
}

}  // namespace
}  // namespace fovea::centroid
