#include "centroid/centroid.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "hal/sim/sim_head.hpp"
#include "zdf/zdf.hpp"
#include "allocation_counter.hpp"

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
  const logpolar::Retina retina(320, 240);
  Centroid centroid(retina, Config{.estimate = Estimate::extent, .cluster_dilation_cells = 3});
  const cv::Mat mask = disk_mask(retina, {170, 110}, 30) | disk_mask(retina, {40, 40}, 8);
  const long before = fovea::test::allocation_count();
  const Result r = centroid.compute(mask);
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  EXPECT_TRUE(r.valid);
}

TEST(Centroid, ComputeDoesNotAllocate) {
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

}  // namespace
}  // namespace fovea::centroid
