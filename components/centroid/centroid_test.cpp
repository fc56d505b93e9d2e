#include "centroid/centroid.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

// The replaced operator new below is malloc-based, so free() in operator delete is the matching
// release; GCC inlines both and cannot see that.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

// Counting global allocator: the per-frame calls must not allocate after construction
// (STYLE.md, Drake's LimitMalloc). cv::Mat allocations go through here too (OpenCV's allocator
// news a UMatData per buffer).
namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, const std::nothrow_t& t) noexcept {
  return operator new(size, t);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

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
  const Centroid centroid(retina, Config{});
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
  const Centroid centroid(retina, Config{});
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
  const Centroid centroid(retina, Config{.min_area_px = 100.0});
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

TEST(Centroid, ComputeDoesNotAllocate) {
  const logpolar::Retina retina(320, 240);
  const Centroid centroid(retina, Config{});
  const cv::Mat mask = disk_mask(retina, {170, 110}, 20);
  const long before = g_allocations.load();
  const Result r = centroid.compute(mask);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(r.valid);
}

}  // namespace
}  // namespace fovea::centroid
