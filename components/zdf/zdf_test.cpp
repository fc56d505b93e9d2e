#include "zdf/zdf.hpp"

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

// Allocations are counted by tests/support/allocation_counter (linked into this test).

namespace fovea::zdf {
namespace {

using hal::index;
using hal::Joint;
constexpr std::int64_t kMs = 1'000'000;

TEST(ZdfConfig, RejectsOutOfRangeParametersByName) {
  const logpolar::Retina retina(160, 120);
  Config c;
  c.quality_threshold = -1.0;
  try {
    Filter f(retina, c);
    FAIL() << "accepted quality_threshold = -1";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'quality_threshold' = -1 is out of range [0, 10000]"),
              std::string::npos)
        << e.what();
  }
  c = Config{};
  c.min_neighbours = 9;
  EXPECT_THROW(Filter(retina, c), std::invalid_argument);
}

TEST(Zdf, SimilarityThresholdStartsAtS0AndFallsOutwards) {
  const logpolar::Retina retina(640, 480);
  for (SimilarityProfile p : {SimilarityProfile::linear, SimilarityProfile::exponential}) {
    Config c;
    c.profile = p;
    const Filter f(retina, c);
    EXPECT_DOUBLE_EQ(f.similarity_threshold(0), c.similarity_s0);
    for (int r = 1; r < retina.rings_total(); ++r)
      EXPECT_LT(f.similarity_threshold(r), f.similarity_threshold(r - 1));
  }
  const Filter linear(retina, Config{});
  const int xi_max = retina.rings_total();
  EXPECT_DOUBLE_EQ(linear.similarity_threshold(xi_max - 1),
                   Config{}.similarity_s0 * 2.0 / (xi_max + 1.0));
}

TEST(Zdf, RejectsMapsOfAnotherSizeOrType) {
  const logpolar::Retina retina(160, 120);
  Filter f(retina, Config{});
  cv::Mat mask;
  EXPECT_FALSE(f.apply(cv::Mat::zeros(3, 3, CV_32FC1), cv::Mat::zeros(3, 3, CV_32FC1), mask));
  const cv::Mat wrong_type(retina.map_size(), CV_8UC1, cv::Scalar(0));
  EXPECT_FALSE(f.apply(wrong_type, wrong_type, mask));
  EXPECT_TRUE(mask.empty());
}

// A vertical step edge at x = x_edge (grey 40 | 200) through the retina, mapped to log-polar.
cv::Mat edge_map(const logpolar::Retina& retina, int x_edge_px) {
  cv::Mat image(retina.height_px(), retina.width_px(), CV_8UC1, cv::Scalar(40));
  image.colRange(x_edge_px, image.cols).setTo(200);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
  cv::Mat map;
  retina.map(image, map);
  return map;
}

TEST(Zdf, MarksAnEdgeSeenAtTheSamePlaceAndNotAShiftedOne) {
  const logpolar::Retina retina(320, 240);
  Filter f(retina, Config{});
  cv::Mat mask;
  const cv::Mat left = edge_map(retina, 170);
  ASSERT_TRUE(f.apply(left, left, mask));
  EXPECT_EQ(mask.type(), CV_8UC1);
  EXPECT_EQ(mask.size(), retina.map_size());
  const int same = cv::countNonZero(mask);
  EXPECT_GT(same, 50);
  // Every marked cell is on the edge, within the blur of x = 169.5.
  for (int cell = 0; cell < retina.cells(); ++cell) {
    if (mask.at<std::uint8_t>(cell / retina.sectors(), cell % retina.sectors())) {
      EXPECT_NEAR(retina.cell_centre_px(cell).x, 169.5, 12.0) << cell;
    }
  }
  // The right eye sees the edge 8 px further left: no zero disparity.
  ASSERT_TRUE(f.apply(left, edge_map(retina, 162), mask));
  EXPECT_LT(cv::countNonZero(mask), same / 10);
}

// A step edge through (x0, y0) at `slope` (dy/dx, image axes), mapped to log-polar.
cv::Mat slanted_edge_map(const logpolar::Retina& retina, double x0, double y0, double slope) {
  cv::Mat image(retina.height_px(), retina.width_px(), CV_8UC1, cv::Scalar(40));
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      if (y - y0 > slope * (x - x0)) image.at<std::uint8_t>(y, x) = 200;
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
  cv::Mat map;
  retina.map(image, map);
  return map;
}

// A near-horizontal edge (1 in 4) shifted 8 px sideways is still the same edge, 2 px higher: it
// passes quality and similarity (eq. 4.2-4.4) wherever it is, at any disparity. The orientation
// test keeps only cells whose edge is closer to vertical than the ratio says.
TEST(Zdf, TheOrientationTestDropsNearHorizontalEdgesThatMatchAtAnyDisparity) {
  const logpolar::Retina retina(320, 240);
  const cv::Mat left = slanted_edge_map(retina, 160, 130, 0.25);
  const cv::Mat right = slanted_edge_map(retina, 152, 130, 0.25);
  cv::Mat mask;
  Filter plain(retina, Config{});
  ASSERT_TRUE(plain.apply(left, right, mask));
  EXPECT_GT(cv::countNonZero(mask), 20);
  Filter oriented(retina, Config{.min_orientation_ratio = 1.0});
  ASSERT_TRUE(oriented.apply(left, right, mask));
  EXPECT_EQ(cv::countNonZero(mask), 0);
  // A vertical edge seen at the same place keeps its marks.
  const cv::Mat vertical = edge_map(retina, 170);
  ASSERT_TRUE(oriented.apply(vertical, vertical, mask));
  EXPECT_GT(cv::countNonZero(mask), 50);
}

TEST(Zdf, NeighbourCleanupDropsIsolatedCellsAndClosingFillsGaps) {
  const logpolar::Retina retina(160, 120);
  Config c;
  c.quality_threshold = 0.5;
  c.min_neighbours = 3;
  Filter f(retina, c);
  // A map whose x-gradient passes only at one isolated cell: a bright spot on a flat field.
  cv::Mat map(retina.map_size(), CV_32FC1, cv::Scalar(100));
  map.at<float>(40, 10) = 140;
  cv::Mat mask;
  Filter plain(retina, Config{.quality_threshold = 0.5});
  ASSERT_TRUE(plain.apply(map, map, mask));
  const int plain_count = cv::countNonZero(mask);
  EXPECT_GT(plain_count, 0);
  ASSERT_TRUE(f.apply(map, map, mask));
  EXPECT_LT(cv::countNonZero(mask), plain_count);
  c.min_neighbours = 0;
  c.close = true;
  Filter closing(retina, c);
  ASSERT_TRUE(closing.apply(map, map, mask));
  EXPECT_GE(cv::countNonZero(mask), plain_count);
}

// Renders the static scenario (a baboon at 1 m before a building at 5 m) with the eyes fixating
// `point_m`, as grey log-polar maps.
struct Views {
  cv::Mat left, right;
};
Views render_fixating(hal::sim::SimHead& head, const logpolar::Retina& retina,
                      const Eigen::Vector3d& point_m) {
  const hal::sim::Fixation fix = head.kinematics().fixation(point_m);
  EXPECT_TRUE(fix.reachable);
  for (Joint j : hal::kAllJoints) head.motors().command_position(j, fix.joints_deg[index(j)], 0);
  for (std::int64_t t = 0; t <= 800 * kMs; t += kMs) head.motors().update(t);
  hal::StereoFrame frame;
  EXPECT_TRUE(head.camera().grab(800 * kMs, frame));
  cv::Mat grey;
  Views v;
  cv::cvtColor(frame.left, grey, cv::COLOR_BGR2GRAY);
  retina.map(grey, v.left);
  cv::cvtColor(frame.right, grey, cv::COLOR_BGR2GRAY);
  retina.map(grey, v.right);
  return v;
}

struct MaskStats {
  double target_area_px = 0.0;  // marked pixels on the target
  double total_area_px = 0.0;   // marked pixels anywhere
};
// The target (0.3 m square at 1 m) spans about ±85 px about the centre when fixated; cells
// within ±75 px count as on it.
MaskStats stats(const logpolar::Retina& retina, const cv::Mat& mask) {
  MaskStats s;
  for (int cell = 0; cell < retina.cells(); ++cell) {
    if (!mask.at<std::uint8_t>(cell / retina.sectors(), cell % retina.sectors())) continue;
    const cv::Point2d p = retina.cell_centre_px(cell);
    const double area = retina.pixel_count(cell);
    s.total_area_px += area;
    if (std::abs(p.x - 319.5) < 75.0 && std::abs(p.y - 239.5) < 75.0) s.target_area_px += area;
  }
  return s;
}

TEST(Zdf, OnTheSimulatedHeadTheMaskFindsTheFixatedTarget) {
  hal::sim::SimHeadConfig config;
  config.scenario_path = std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/static.xml";
  const logpolar::Retina retina(640, 480);
  Filter filter(retina, Config{.min_neighbours = 1});
  cv::Mat mask;

  hal::sim::SimHead on_target(config);
  const Views fixated = render_fixating(on_target, retina, on_target.ground_truth(0).target_m);
  ASSERT_TRUE(filter.apply(fixated.left, fixated.right, mask));
  const MaskStats a = stats(retina, mask);

  // Verged on the background straight behind the target (on the line from between the eyes
  // through it, 5 m ahead): the target keeps its place in the image but now has about 85 px of
  // disparity, and the background none.
  hal::sim::SimHead behind(config);
  const Eigen::Vector3d target_m = behind.ground_truth(0).target_m;
  const hal::sim::Fixation fix = behind.kinematics().fixation(target_m);
  const Eigen::Vector3d between_eyes_m =
      0.5 * (behind.kinematics().camera_pose(fix.joints_deg, true).translation() +
             behind.kinematics().camera_pose(fix.joints_deg, false).translation());
  const Eigen::Vector3d ray = (target_m - between_eyes_m).normalized();
  const Eigen::Vector3d background_m =
      between_eyes_m + ray * ((5.0 - between_eyes_m.z()) / ray.z());
  const Views verged_away = render_fixating(behind, retina, background_m);
  ASSERT_TRUE(filter.apply(verged_away.left, verged_away.right, mask));
  const MaskStats b = stats(retina, mask);

  std::printf(
      "fixated: %.0f px marked, %.0f on target (%.0f %%); verged behind: %.0f px, %.0f on "
      "target\n",
      a.total_area_px, a.target_area_px, 100.0 * a.target_area_px / a.total_area_px,
      b.total_area_px, b.target_area_px);
  EXPECT_GT(a.target_area_px, 2000.0);
  EXPECT_GT(a.target_area_px / a.total_area_px, 0.8);
  EXPECT_LT(b.target_area_px, 0.2 * a.target_area_px);
  RecordProperty("fixated_target_px", static_cast<int>(a.target_area_px));
  RecordProperty("verged_away_target_px", static_cast<int>(b.target_area_px));
}

TEST(Zdf, ApplyDoesNotAllocateAfterTheFirstFrame) {
  const fovea::test::SerialOpenCv serial;  // every allocation on this thread, and counted
  const logpolar::Retina retina(320, 240);
  Filter f(retina, Config{.min_neighbours = 1, .close = true});
  const cv::Mat left = edge_map(retina, 170), right = edge_map(retina, 166);
  cv::Mat mask;
  ASSERT_TRUE(f.apply(left, right, mask));  // allocates the mask once
  const long before = fovea::test::allocation_count();
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(f.apply(k % 2 ? left : right, left, mask));
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  // The counter sees cv::Mat buffers: a fresh mask is allocated.
  cv::Mat fresh;
  const long again = fovea::test::allocation_count();
  ASSERT_TRUE(f.apply(left, right, fresh));
  EXPECT_GT(fovea::test::allocation_count() - again, 0);
}

}  // namespace
}  // namespace fovea::zdf
