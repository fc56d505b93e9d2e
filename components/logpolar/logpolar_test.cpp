#include "logpolar/logpolar.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace fovea::logpolar {
namespace {

cv::Mat photo(const char* name, cv::Size size, int flags = cv::IMREAD_COLOR) {
  cv::Mat image = cv::imread(std::string(FOVEA_OPENCV_DATA) + "/" + name, flags);
  EXPECT_FALSE(image.empty()) << name;
  cv::resize(image, image, size, 0, 0, cv::INTER_AREA);
  return image;
}

TEST(Retina, DefaultGeometryFollowsAnchors) {
  const Retina retina(640, 480);
  EXPECT_EQ(retina.sectors(), 128);
  EXPECT_EQ(retina.log_rings(), 52);
  EXPECT_NEAR(retina.rho_min_px(), 20.37, 0.01);
  EXPECT_NEAR(retina.log_factor(), 1.049, 0.001);
  EXPECT_EQ(retina.fovea_rings(), 20);
  EXPECT_GT(retina.rho_max_px(), 240.0);  // covers the VGA image's inscribed circle
  EXPECT_EQ(retina.map_size(), cv::Size(128, 72));
}

TEST(Retina, RejectsBadParametersNamingThem) {
  const auto message = [](auto&& make) {
    try {
      make();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([] { Retina(0, 480); }).find("'width_px' = 0"), std::string::npos);
  EXPECT_NE(message([] {
              Retina(640, 480, Geometry{2, 52, 0, 0});
            }).find("'sectors' = 2"),
            std::string::npos);
  EXPECT_NE(message([] {
              Retina(640, 480, Geometry{128, 0, 0, 0});
            }).find("'rings' = 0"),
            std::string::npos);
  EXPECT_NE(message([] {
              Retina(640, 480, Geometry{128, 52, 0, 0.9});
            }).find("'log_factor'"),
            std::string::npos);
  EXPECT_NE(message([] { Retina(640, 480, {}, 700.0, 10.0); }).find("'centre_x_px' = 700"),
            std::string::npos);
}

TEST(Retina, EveryPixelBelongsToExactlyOneCell) {
  const Retina retina(640, 480);
  std::vector<int> count(retina.cells(), 0);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const int cell = retina.cell_of_pixel(x, y);
      ASSERT_GE(cell, 0);
      ASSERT_LT(cell, retina.cells());
      ASSERT_EQ(cell, retina.cell_at(x, y));
      ++count[cell];
    }
  }
  long total = 0;
  for (int c = 0; c < retina.cells(); ++c) {
    EXPECT_EQ(count[c], retina.pixel_count(c)) << "cell " << c;
    total += retina.pixel_count(c);
  }
  EXPECT_EQ(total, 640L * 480L);
  // Each row has at least one run, and a run never spans two cells.
  EXPECT_GE(retina.row_runs(), 480);
  int changes = 0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 1; x < 640; ++x)
      changes += retina.cell_of_pixel(x, y) != retina.cell_of_pixel(x - 1, y);
  }
  EXPECT_EQ(retina.row_runs(), 480 + changes);
}

TEST(Retina, CellIsTheMeanOfItsPixelsAndEmptyCellsTakeTheNearestPixel) {
  const Retina retina(640, 480);
  const cv::Mat bgr = photo("fruits.jpg", {640, 480});
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::Mat map_bgr;
  cv::Mat map_grey;
  ASSERT_TRUE(retina.map(bgr, map_bgr));
  ASSERT_TRUE(retina.map(grey, map_grey));
  ASSERT_EQ(map_bgr.type(), CV_32FC3);
  ASSERT_EQ(map_grey.type(), CV_32FC1);
  std::vector<double> sum(retina.cells() * 4, 0.0);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const int c = retina.cell_of_pixel(x, y);
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) sum[4 * c + k] += p[k];
      sum[4 * c + 3] += grey.at<std::uint8_t>(y, x);
    }
  }
  int empty = 0;
  for (int c = 0; c < retina.cells(); ++c) {
    const int ring = c / retina.sectors();
    const int sector = c % retina.sectors();
    const cv::Vec3f got = map_bgr.at<cv::Vec3f>(ring, sector);
    const float got_grey = map_grey.at<float>(ring, sector);
    const int n = retina.pixel_count(c);
    if (n > 0) {
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(got[k], sum[4 * c + k] / n, 1e-3) << "cell " << c;
      ASSERT_NEAR(got_grey, sum[4 * c + 3] / n, 1e-3) << "cell " << c;
      continue;
    }
    ++empty;
    const cv::Point2d centre = retina.cell_centre_px(c);
    const int x = std::clamp(static_cast<int>(std::lround(centre.x)), 0, 639);
    const int y = std::clamp(static_cast<int>(std::lround(centre.y)), 0, 479);
    for (int k = 0; k < 3; ++k) ASSERT_EQ(got[k], bgr.at<cv::Vec3b>(y, x)[k]) << "cell " << c;
  }
  // The innermost foveal rings have fewer pixels than sectors, so some cells are empty.
  EXPECT_GT(empty, 0);
}

// Both kernels of each encoding (the AVX-512 window kernels where the CPU has them, and the
// portable run kernels) against the brute-force mean, over geometries that exercise the window
// kernels' corner cases: wide cells in the open ring, retinas off-centre and near a corner, huge
// and tiny cells, images just as wide as a window and narrower than one (no window kernel).
TEST(Retina, BothKernelsGiveTheMeanOfEachCellForManyGeometries) {
  struct Case {
    int width, height;
    Geometry geometry;
    double cx, cy;
  };
  const Case cases[] = {
      {640, 480, {}, -1, -1},
      {640, 480, {252, 112, 0, 0}, -1, -1},
      {640, 480, {}, 30, 450},
      {640, 480, {64, 20, 0, 0}, 600, 20},
      {640, 480, {16, 8, 0, 0}, -1, -1},
      {320, 240, {128, 40, 0, 0}, 200, 100},
      {64, 48, {32, 10, 0, 0}, -1, -1},
      {40, 30, {32, 10, 0, 0}, -1, -1},
      {1280, 720, {}, -1, -1},
  };
  const cv::Mat bgr_full = photo("fruits.jpg", {1280, 720});
  cv::Mat grey;
  cv::cvtColor(bgr_full, grey, cv::COLOR_BGR2GRAY);
  const cv::Mat grey_full = grey;
  for (const Case& k : cases) {
    const Retina simd(k.width, k.height, k.geometry, k.cx, k.cy);
    const Retina portable(k.width, k.height, k.geometry, k.cx, k.cy, false);
    EXPECT_EQ(portable.window_rows(), 0);
    for (const cv::Mat* full : {&grey_full, &bgr_full}) {
      const cv::Mat image = (*full)(cv::Rect(0, 0, k.width, k.height)).clone();
      const int cn = image.channels();
      cv::Mat map_simd;
      cv::Mat map_portable;
      ASSERT_TRUE(simd.map(image, map_simd));
      ASSERT_TRUE(portable.map(image, map_portable));
      std::vector<double> sum(static_cast<std::size_t>(simd.cells()) * cn, 0.0);
      for (int y = 0; y < k.height; ++y) {
        for (int x = 0; x < k.width; ++x) {
          const std::uint8_t* p = image.ptr<std::uint8_t>(y) + cn * x;
          for (int ch = 0; ch < cn; ++ch) sum[cn * simd.cell_of_pixel(x, y) + ch] += p[ch];
        }
      }
      const std::string where = std::to_string(k.width) + "x" + std::to_string(k.height) + " " +
                                std::to_string(simd.sectors()) + " sectors, centre " +
                                std::to_string(simd.centre_x_px()) + "," +
                                std::to_string(simd.centre_y_px()) + ", " + std::to_string(cn) +
                                " channels";
      for (int c = 0; c < simd.cells(); ++c) {
        const int n = simd.pixel_count(c);
        const cv::Point2d centre = simd.cell_centre_px(c);
        const int x = std::clamp(static_cast<int>(std::lround(centre.x)), 0, k.width - 1);
        const int y = std::clamp(static_cast<int>(std::lround(centre.y)), 0, k.height - 1);
        for (int ch = 0; ch < cn; ++ch) {
          const float got = map_simd.ptr<float>()[cn * c + ch];
          ASSERT_EQ(got, map_portable.ptr<float>()[cn * c + ch]) << where << " cell " << c;
          if (n > 0) {
            ASSERT_NEAR(got, sum[cn * c + ch] / n, 1e-3) << where << " cell " << c;
          } else {
            ASSERT_EQ(got, image.ptr<std::uint8_t>(y)[cn * x + ch]) << where << " empty " << c;
          }
        }
      }
    }
  }
}

TEST(Retina, MapsARegionOfInterestLikeItsCopy) {
  const cv::Mat big = photo("building.jpg", {700, 500});
  const cv::Mat roi = big(cv::Rect(30, 20, 640, 480));  // not continuous: rows are 700 px apart
  ASSERT_FALSE(roi.isContinuous());
  const Retina retina(640, 480);
  cv::Mat from_roi;
  cv::Mat from_copy;
  ASSERT_TRUE(retina.map(roi, from_roi));
  ASSERT_TRUE(retina.map(roi.clone(), from_copy));
  EXPECT_EQ(cv::norm(from_roi, from_copy, cv::NORM_INF), 0.0);
}

TEST(Retina, RejectsImagesOfTheWrongSizeOrType) {
  const Retina retina(640, 480);
  cv::Mat out;
  EXPECT_FALSE(retina.map(cv::Mat(480, 641, CV_8UC1, cv::Scalar(0)), out));
  EXPECT_FALSE(retina.map(cv::Mat(480, 640, CV_16UC1, cv::Scalar(0)), out));
  EXPECT_FALSE(retina.map(cv::Mat(480, 640, CV_8UC4, cv::Scalar(0)), out));
  EXPECT_TRUE(out.empty());
  EXPECT_TRUE(retina.map(cv::Mat(480, 640, CV_8UC1, cv::Scalar(7)), out));
  EXPECT_FLOAT_EQ(out.at<float>(40, 3), 7.0f);
}

// anchors.md: on a 3-px grating, averaging receptive fields give a nearly flat periphery while
// warpPolar's point sampling aliases the grating into large spurious values.
TEST(Retina, AveragingDoesNotAliasAFineGratingUnlikeWarpPolar) {
  const Retina retina(640, 480);
  cv::Mat grating(480, 640, CV_8UC1);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      grating.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(
          127.5 + 127.5 * std::sin(2.0 * std::numbers::pi * x / 3.0));
    }
  }
  cv::Mat map;
  ASSERT_TRUE(retina.map(grating, map));
  const cv::Size warp_size(retina.rings_total(), retina.sectors());
  cv::Mat warped;
  cv::warpPolar(grating, warped, warp_size, {319.5f, 239.5f}, retina.rho_max_px(),
                static_cast<int>(cv::INTER_LINEAR) | static_cast<int>(cv::WARP_POLAR_LOG));
  // Compare the periphery only, rho in [100, 240] px: cells there span at least 5 px, more than
  // one period; warpPolar's columns there are taken at the same radii.
  std::vector<double> ours;
  std::vector<double> theirs;
  for (int ring = retina.fovea_rings(); ring < retina.rings_total() - 1; ++ring) {
    const double rho = retina.ring_centre_rho_px(ring);
    if (rho < 100.0 || rho > 240.0) continue;
    const int col =
        static_cast<int>(std::log(rho) / std::log(retina.rho_max_px()) * warp_size.width);
    for (int s = 0; s < retina.sectors(); ++s) {
      ours.push_back(map.at<float>(ring, s));
      theirs.push_back(warped.at<std::uint8_t>(s, std::min(col, warp_size.width - 1)));
    }
  }
  ASSERT_GT(ours.size(), 1000u);
  const auto stddev = [](const std::vector<double>& v) {
    double m = 0.0;
    for (double x : v) m += x;
    m /= v.size();
    double s = 0.0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / v.size());
  };
  const double ours_sd = stddev(ours);
  const double theirs_sd = stddev(theirs);
  RecordProperty("retina_stddev", std::to_string(ours_sd));
  RecordProperty("warppolar_stddev", std::to_string(theirs_sd));
  EXPECT_LT(ours_sd, 10.0);
  EXPECT_GT(theirs_sd, 30.0);
  EXPECT_GT(theirs_sd, 4.0 * ours_sd);
}

TEST(Retina, InverseMapPaintsEachPixelWithItsCell) {
  const Retina retina(640, 480);
  const cv::Mat bgr = photo("baboon.jpg", {640, 480});
  cv::Mat map;
  cv::Mat back;
  ASSERT_TRUE(retina.map(bgr, map));
  ASSERT_TRUE(retina.inverse(map, back));
  ASSERT_EQ(back.size(), cv::Size(640, 480));
  ASSERT_EQ(back.type(), CV_32FC3);
  for (int y = 0; y < 480; y += 7) {
    for (int x = 0; x < 640; x += 5) {
      const int c = retina.cell_of_pixel(x, y);
      EXPECT_EQ(back.at<cv::Vec3f>(y, x), map.at<cv::Vec3f>(c / 128, c % 128));
    }
  }
  // Resolution falls with eccentricity: the fovea is reproduced better than the periphery.
  cv::Mat back8;
  back.convertTo(back8, CV_8UC3);
  cv::Mat diff;
  cv::absdiff(back8, bgr, diff);
  const double centre_err = cv::mean(diff(cv::Rect(300, 220, 40, 40)))[0];
  const double edge_err = cv::mean(diff(cv::Rect(0, 0, 80, 80)))[0];
  EXPECT_LT(centre_err, 0.5 * edge_err);
}

TEST(Retina, CentreCanBeMovedToAnyPixel) {
  const Retina retina(640, 480, {}, 100.0, 50.0);
  EXPECT_EQ(retina.cell_at(100.0, 50.0) / retina.sectors(), 0);
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(0));
  image.at<std::uint8_t>(50, 100) = 255;
  cv::Mat map;
  ASSERT_TRUE(retina.map(image, map));
  double ring0_max = 0.0;
  cv::minMaxLoc(map.row(0), nullptr, &ring0_max);
  EXPECT_EQ(ring0_max, 255.0);
  long total = 0;
  for (int c = 0; c < retina.cells(); ++c) total += retina.pixel_count(c);
  EXPECT_EQ(total, 640L * 480L);
}

// eq. 4.13 on a linear ramp I = a x + b y: the cell means are samples of the same ramp, so the
// Cartesian gradient recovered from the log-polar derivatives must be (a, b) everywhere.
TEST(Derivatives, GradientXyRecoversALinearRamp) {
  const Retina retina(640, 480);
  const double a = 0.25;
  const double b = -0.15;
  cv::Mat ramp(480, 640, CV_8UC1);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      ramp.at<std::uint8_t>(y, x) =
          cv::saturate_cast<std::uint8_t>(128.0 + a * (x - 319.5) + b * (y - 239.5));
    }
  }
  cv::Mat map;
  ASSERT_TRUE(retina.map(ramp, map));
  cv::Mat dx;
  cv::Mat dy;
  gradient_xy(retina, map, dx, dy);
  double err_x = 0.0;
  double err_y = 0.0;
  int n = 0;
  // Rings 30 px < rho < 230 px: cells hold enough pixels for the 8-bit rounding to average out.
  for (int ring = 1; ring < retina.rings_total() - 2; ++ring) {
    const double rho = retina.ring_centre_rho_px(ring);
    if (rho < 30.0 || rho > 230.0) continue;
    for (int s = 0; s < retina.sectors(); ++s) {
      err_x += std::abs(dx.at<float>(ring, s) - a);
      err_y += std::abs(dy.at<float>(ring, s) - b);
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  EXPECT_LT(err_x / n, 0.03);
  EXPECT_LT(err_y / n, 0.03);

  cv::Mat dxi;
  cv::Mat deta;
  derivative_xi(map, dxi);
  derivative_eta(map, deta);
  // Along +x (sector 0, theta ~ 0) the ramp grows with rho: dI/dxi ~ a rho ln k > 0.
  const int ring = retina.fovea_rings() + 30;
  EXPECT_NEAR(dxi.at<float>(ring, 0), a * retina.drho_dxi_px(ring), 0.15);
  // Around +y (theta ~ pi/2) moving to larger eta moves towards -x: dI/deta ~ -a rho / alpha.
  const double alpha = retina.sectors() / (2.0 * std::numbers::pi);
  EXPECT_NEAR(deta.at<float>(ring, 32), -a * retina.ring_centre_rho_px(ring) / alpha, 0.15);
}

}  // namespace
}  // namespace fovea::logpolar
