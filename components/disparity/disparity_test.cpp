#include "disparity/disparity.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <new>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "allocation_counter.hpp"
#include "disparity/experiments.hpp"
#include "serial_opencv.hpp"

// Allocations are counted by tests/support/allocation_counter (linked into this test).

namespace fovea::disparity {
namespace {

cv::Mat photo(const std::string& name, cv::Size size) {
  cv::Mat image = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/" + name, cv::IMREAD_COLOR);
  EXPECT_FALSE(image.empty()) << name;
  cv::resize(image, image, size, 0, 0, cv::INTER_AREA);
  return image;
}

cv::Mat shifted(const cv::Mat& left, double d) {
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, -d, 0, 1, 0);
  cv::Mat right;
  cv::warpAffine(left, right, m, left.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return right;
}

TEST(Estimator, RejectsBadParametersNamingThem) {
  const auto message = [](const Config& c) {
    try {
      Estimator e(640, 480, c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  Config c;
  c.channels = 1;
  EXPECT_NE(message(c).find("'channels' = 1 is out of range [2, 1024]"), std::string::npos);
  c = {};
  c.max_disparity_px = -200;
  EXPECT_NE(message(c).find("'max_disparity_px' = -200"), std::string::npos);
  c = {};
  c.min_match_fraction = 1.5;
  EXPECT_NE(message(c).find("'min_match_fraction' = 1.5"), std::string::npos);
  c = {};
  c.geometry.sectors = 3;
  EXPECT_NE(message(c).find("'sectors' = 3"), std::string::npos);
}

TEST(Estimator, SignConventionFollowsMiddlebury) {
  // Content further left in the right image (x_right = x_left - d) -> positive disparity.
  const cv::Mat left = photo("baboon.jpg", {640, 480});
  Estimator estimator(640, 480);
  EXPECT_NEAR(estimator.estimate(left, shifted(left, 30)).disparity_px, 30.0, 0.5);
  EXPECT_NEAR(estimator.estimate(left, shifted(left, -30)).disparity_px, -30.0, 0.5);
  const Result& r = estimator.estimate(left, shifted(left, 64));
  EXPECT_NEAR(r.disparity_norm, 64.0 / 640.0, 1e-3);
  EXPECT_GT(r.confidence, 0.8f);
  EXPECT_LE(r.confidence, 1.0f);
  ASSERT_EQ(r.scores.size(), 60u);
  ASSERT_EQ(r.channel_disparity_px.size(), 60u);
  EXPECT_FLOAT_EQ(r.channel_disparity_px.front(), -100.0f);
  EXPECT_FLOAT_EQ(r.channel_disparity_px.back(), 100.0f);
}

// A retina centred near the left edge (x = 40) loses most cells at the large positive disparities
// that push them out of the image; those starved channels are left out instead of winning on a
// handful of cells. Only disparities that keep the fixation point inside the right image
// (x_right = 40 - d >= 0) are observable, so those are tested.
TEST(Estimator, ChannelsWithFewMatchesDoNotWin) {
  const cv::Mat left = photo("building.jpg", {640, 480});
  Estimator estimator(640, 480, {}, 40.0, 240.0);
  int fewest = estimator.channel_matches(0);
  int most = fewest;
  for (int c = 0; c < estimator.channels(); ++c) {
    fewest = std::min(fewest, estimator.channel_matches(c));
    most = std::max(most, estimator.channel_matches(c));
  }
  EXPECT_LT(fewest, most / 2);  // the geometry does starve some channels
  for (double d : {-95.0, -60.0, -20.0, 0.0, 20.0, 35.0}) {
    const Result& r = estimator.estimate(left, shifted(left, d));
    ASSERT_TRUE(r.valid) << d;
    EXPECT_NEAR(r.disparity_px, d, 1.0) << d;
    for (int c = 0; c < estimator.channels(); ++c) {
      if (estimator.channel_matches(c) < 0.4 * most) {
        EXPECT_TRUE(std::isnan(r.scores[c])) << c;
      }
    }
  }
}

// Confidence = similarity x uniqueness: a vertical grating with a 20 px period matches equally
// well every 20 px, so the estimate is ambiguous and the confidence low; a photograph is not.
TEST(Estimator, ConfidenceIsLowForARepetitivePattern) {
  cv::Mat grating(480, 640, CV_8UC1);
  for (int x = 0; x < 640; ++x) {
    grating.col(x).setTo(cv::saturate_cast<std::uint8_t>(128 + 100 * std::sin(2 * CV_PI * x / 20)));
  }
  Estimator estimator(640, 480);
  const Result& ambiguous = estimator.estimate(grating, shifted(grating, 10.0));
  ASSERT_TRUE(ambiguous.valid);
  const float ambiguous_confidence = ambiguous.confidence;
  cv::Mat photo_grey;
  cv::cvtColor(photo("baboon.jpg", {640, 480}), photo_grey, cv::COLOR_BGR2GRAY);
  const Result& clear = estimator.estimate(photo_grey, shifted(photo_grey, 10.0));
  ASSERT_TRUE(clear.valid);
  EXPECT_LT(ambiguous_confidence, 0.2f);
  EXPECT_GT(clear.confidence, 0.8f);
}

TEST(Estimator, InvalidInputGivesAnInvalidResult) {
  Estimator estimator(640, 480);
  const cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(1, 2, 3));
  const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(1));
  EXPECT_FALSE(estimator.estimate(bgr, grey).valid);
  EXPECT_FALSE(estimator.estimate(cv::Mat(10, 10, CV_8UC1), cv::Mat(10, 10, CV_8UC1)).valid);
  // A flat image has no variance: nothing to match.
  EXPECT_FALSE(estimator.estimate(grey, grey).valid);
}

// The fast tabled running-sum path against the plain two-pass reference, channel by channel.
void expect_matches_reference(const Config& config) {
  const cv::Mat left = photo("fruits.jpg", {640, 480});
  const cv::Mat right = shifted(left, 23.0);
  Estimator estimator(640, 480, config);
  const Result& r = estimator.estimate(left, right);
  ASSERT_TRUE(r.valid);
  cv::Mat lm;
  cv::Mat rm;
  estimator.retina().map(left, lm);
  estimator.retina().map(right, rm);
  int compared = 0;
  for (int c = 0; c < estimator.channels(); ++c) {
    if (std::isnan(r.scores[c])) continue;
    int matches = 0;
    const double ref = reference_score(
        estimator.retina(), lm, rm, r.channel_disparity_px[c], config.method,
        config.fovea_window_px, config.eccentricity_sigma_px, config.coarse_cell_stride, &matches);
    EXPECT_EQ(matches, estimator.channel_matches(c)) << "channel " << c;
    if (config.method == Method::kNcc) {
      EXPECT_NEAR(r.scores[c], ref, 1e-4) << "channel " << c;
    } else {
      EXPECT_NEAR(r.scores[c], ref, 1e-4 * ref + 1e-3) << "channel " << c;
    }
    ++compared;
  }
  EXPECT_GT(compared, 50);
}

TEST(Estimator, NccMatchesTheScalarReference) {
  expect_matches_reference({});
  Config portable;
  portable.use_simd = false;
  expect_matches_reference(portable);
  Config all_cells;
  all_cells.coarse_cell_stride = 1;
  expect_matches_reference(all_cells);
}
TEST(Estimator, Ssd1MatchesTheScalarReference) {
  Config c;
  c.method = Method::kSsd1;
  expect_matches_reference(c);
}
TEST(Estimator, Ssd3MatchesTheScalarReference) {
  Config c;
  c.method = Method::kSsd3;
  expect_matches_reference(c);
}
TEST(Estimator, WeightedAndWindowedPathsMatchTheScalarReference) {
  Config c;
  c.eccentricity_sigma_px = 60.0;
  expect_matches_reference(c);
  c.method = Method::kSsd3;
  expect_matches_reference(c);
  c.use_simd = false;
  expect_matches_reference(c);
  Config w;
  w.fovea_window_px = 80.0;
  expect_matches_reference(w);
}

TEST(Estimator, SteadyStateEstimateAllocatesNothing) {
  const fovea::test::SerialOpenCv serial;  // every allocation on this thread, and counted
  const cv::Mat left = photo("baboon.jpg", {640, 480});
  const cv::Mat right = shifted(left, 12.0);
  cv::Mat left_grey;
  cv::Mat right_grey;
  cv::cvtColor(left, left_grey, cv::COLOR_BGR2GRAY);
  cv::cvtColor(right, right_grey, cv::COLOR_BGR2GRAY);
  for (Method m : {Method::kNcc, Method::kSsd1, Method::kSsd3}) {
    Config c;
    c.method = m;
    c.eccentricity_sigma_px = m == Method::kSsd1 ? 80.0 : 0.0;
    Estimator estimator(640, 480, c);
    const long before = fovea::test::allocation_count();
    float sum = 0.0f;
    for (int i = 0; i < 5; ++i) {
      sum += estimator.estimate(left, right).disparity_px;
      sum += estimator.estimate(left_grey, right_grey).disparity_px;
    }
    EXPECT_EQ(fovea::test::allocation_count() - before, 0) << to_string(m);
    EXPECT_NEAR(sum / 10.0f, 12.0f, 0.5f);
  }
  // The counter does count: a vector allocates.
  const long before = fovea::test::allocation_count();
  std::vector<int> v(100);
  EXPECT_GT(fovea::test::allocation_count() - before, 0);
  EXPECT_EQ(v.size(), 100u);
}

struct SweepStats {
  double max_err[3] = {0, 0, 0};
  double mean_err[3] = {0, 0, 0};
};

SweepStats stats_of(const std::vector<SweepRow>& rows) {
  SweepStats s;
  for (const SweepRow& r : rows) {
    const double v[3] = {r.ncc_px, r.ssd1_px, r.ssd3_px};
    for (int k = 0; k < 3; ++k) {
      const double e = std::isnan(v[k]) ? 1e9 : std::abs(v[k] - r.true_px);
      s.max_err[k] = std::max(s.max_err[k], e);
      s.mean_err[k] += e / rows.size();
    }
  }
  return s;
}

// Report Test 1 / 2 on real photographs: -100 ... 100 px in 1 px steps.
class Sweep : public testing::TestWithParam<const char*> {};

TEST_P(Sweep, EveryMethodWithinOnePxMeanBelowHalfPx) {
  const cv::Mat image = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/" + GetParam());
  ASSERT_FALSE(image.empty());
  const std::vector<SweepRow> rows = disparity_sweep(image, -100.0, 100.0, 1.0, {640, 480});
  ASSERT_EQ(rows.size(), 201u);
  const SweepStats s = stats_of(rows);
  const char* names[3] = {"ncc", "ssd1", "ssd3"};
  for (int k = 0; k < 3; ++k) {
    std::printf("[ sweep    ] %-12s %-4s max %.3f px  mean %.3f px\n", GetParam(), names[k],
                s.max_err[k], s.mean_err[k]);
    EXPECT_LE(s.max_err[k], 1.0) << names[k];
    EXPECT_LE(s.mean_err[k], 0.5) << names[k];
  }
}

INSTANTIATE_TEST_SUITE_P(Photographs, Sweep,
                         testing::Values("baboon.jpg", "fruits.jpg", "starry_night.jpg",
                                         "building.jpg", "stuff.jpg"));

// Middlebury Aloe at half size: the retina centred at many points with valid, locally
// consistent ground truth; the foveal estimate must agree with the truth around the point.
struct AloePoint {
  int x, y;
  double lo, hi;     // ground-truth range of the 15 x 15 window, px at half size
  bool mixed_depth;  // the surrounding 81 x 81 px hold depths more than 15 px of disparity apart
};

struct Aloe {
  cv::Mat left, right;
  std::vector<AloePoint> points;
};

const Aloe& aloe() {
  static const Aloe data = [] {
    Aloe a;
    const std::string dir = std::string(FOVEA_OPENCV_DATA) + "/";
    cv::Mat left = cv::imread(dir + "aloeL.jpg", cv::IMREAD_COLOR);
    cv::Mat right = cv::imread(dir + "aloeR.jpg", cv::IMREAD_COLOR);
    cv::Mat gt = cv::imread(dir + "aloeGT.png", cv::IMREAD_GRAYSCALE);
    if (left.empty() || right.empty() || gt.empty()) return a;
    const cv::Size half(left.cols / 2, left.rows / 2);
    cv::resize(left, a.left, half, 0, 0, cv::INTER_AREA);
    cv::resize(right, a.right, half, 0, 0, cv::INTER_AREA);
    // Ground truth at half size: nearest sample (0 = unknown must not be blended), value / 2.
    cv::Mat gt_half;
    cv::resize(gt, gt_half, half, 0, 0, cv::INTER_NEAREST);
    const int r = 7;  // consistency window half-size, px
    for (int y = 40; y < half.height - 40; y += 24) {
      for (int x = 40; x < half.width - 40; x += 24) {
        double lo = 1e9;
        double hi = -1e9;
        bool known = true;
        for (int v = y - r; v <= y + r && known; ++v) {
          for (int u = x - r; u <= x + r; ++u) {
            const int g = gt_half.at<std::uint8_t>(v, u);
            if (g == 0) {
              known = false;
              break;
            }
            lo = std::min(lo, g / 2.0);
            hi = std::max(hi, g / 2.0);
          }
        }
        // Locally consistent: the truth varies by at most 3 px across the window.
        if (!known || hi - lo > 3.0) continue;
        double around_lo = 1e9;
        double around_hi = -1e9;
        for (int v = std::max(0, y - 40); v <= std::min(half.height - 1, y + 40); ++v) {
          for (int u = std::max(0, x - 40); u <= std::min(half.width - 1, x + 40); ++u) {
            const int g = gt_half.at<std::uint8_t>(v, u);
            if (g == 0) continue;
            around_lo = std::min(around_lo, g / 2.0);
            around_hi = std::max(around_hi, g / 2.0);
          }
        }
        a.points.push_back({x, y, lo, hi, around_hi - around_lo > 15.0});
      }
    }
    return a;
  }();
  return data;
}

// Fraction of the points whose estimate lies within 2 px of the window's ground-truth range.
double aloe_hit_rate(const Config& config, const char* label, bool mixed_only = false) {
  const Aloe& a = aloe();
  int hits = 0;
  int tested = 0;
  for (const AloePoint& p : a.points) {
    if (mixed_only && !p.mixed_depth) continue;
    ++tested;
    const PointDisparity d = disparity_at(a.left, a.right, p.x, p.y, config);
    if (d.valid && d.disparity_px >= p.lo - 2.0 && d.disparity_px <= p.hi + 2.0) ++hits;
  }
  const double rate = static_cast<double>(hits) / tested;
  std::printf("[ aloe     ] %-46s %d of %d points within 2 px (%.1f %%)\n", label, hits, tested,
              100.0 * rate);
  return rate;
}

TEST(Aloe, FovealWindowAgreesWithGroundTruth) {
  ASSERT_FALSE(aloe().left.empty());
  ASSERT_GE(aloe().points.size(), 100u);
  EXPECT_GE(aloe_hit_rate(point_config(Method::kNcc), "NCC, point_config (sigma 20 px)"), 0.85);
  EXPECT_GE(aloe_hit_rate(point_config(Method::kSsd3), "SSD3, point_config (sigma 20 px)"), 0.80);
}

// anchors.md: over the whole retina the periphery at other depths outvotes the centre. Where
// the surroundings hold other depths, a foveal window or eccentricity weighting must do better.
TEST(Aloe, FovealWeightingBeatsTheWholeRetinaAmongMixedDepths) {
  int mixed = 0;
  for (const AloePoint& p : aloe().points) mixed += p.mixed_depth ? 1 : 0;
  ASSERT_GE(mixed, 40);
  Config whole = point_config(Method::kNcc);
  whole.eccentricity_sigma_px = 0.0;
  whole.fovea_window_px = 0.0;
  Config window = whole;
  window.fovea_window_px = 30.0;
  const Config weighted = point_config(Method::kNcc);
  const double whole_rate = aloe_hit_rate(whole, "NCC, whole retina, mixed depths", true);
  const double weighted_rate =
      aloe_hit_rate(weighted, "NCC, eccentricity sigma 20 px, mixed depths", true);
  const double window_rate = aloe_hit_rate(window, "NCC, 30 px foveal window, mixed depths", true);
  EXPECT_GT(window_rate, whole_rate);
  EXPECT_GT(weighted_rate, whole_rate);
}

TEST(Experiments, CsvHeadersAreExact) {
  const cv::Mat image = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/fruits.jpg");
  ASSERT_FALSE(image.empty());
  const std::string sweep_csv = std::string(FOVEA_BINARY_DIR) + "/sweep_test.csv";
  const std::vector<SweepRow> rows = disparity_sweep(image, -10.0, 10.0, 5.0, {320, 240});
  ASSERT_EQ(rows.size(), 5u);
  write_sweep_csv(rows, sweep_csv);
  std::ifstream in(sweep_csv);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "true_px,ncc_px,ssd1_px,ssd3_px");
  int lines = 0;
  for (std::string line; std::getline(in, line);) ++lines;
  EXPECT_EQ(lines, 5);

  const std::vector<TimingRow> timing = disparity_timing(image, 3, {320, 240});
  ASSERT_EQ(timing.size(), 3u);
  EXPECT_EQ(timing[0].method, "ncc");
  EXPECT_GT(timing[0].total_s, 0.0);
  const std::string timing_csv = std::string(FOVEA_BINARY_DIR) + "/timing_test.csv";
  write_timing_csv(timing, timing_csv);
  write_timing_png(timing, "timing", std::string(FOVEA_BINARY_DIR) + "/timing_test.png");
  EXPECT_FALSE(cv::imread(std::string(FOVEA_BINARY_DIR) + "/timing_test.png").empty());
  EXPECT_THROW(write_sweep_png(rows, "x", "/nonexistent-dir/x.png"), std::runtime_error);
  std::ifstream tin(timing_csv);
  std::getline(tin, header);
  EXPECT_EQ(header, "method,repeat,total_s,per_estimate_us");

  const cv::Mat plot = plot_sweep(rows, "fruits");
  EXPECT_EQ(plot.type(), CV_8UC3);
  EXPECT_GT(cv::norm(plot, cv::Mat(plot.size(), CV_8UC3, cv::Scalar::all(255)), cv::NORM_L1), 0.0);
  EXPECT_THROW(disparity_sweep(image, 10.0, -10.0, 1.0), std::invalid_argument);
  EXPECT_THROW(disparity_at(image, image, -1, 5, Method::kNcc), std::invalid_argument);
}

}  // namespace
}  // namespace fovea::disparity
