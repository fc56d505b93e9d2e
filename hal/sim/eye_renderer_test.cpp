#include "hal/sim/eye_renderer.hpp"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/scenario.hpp"

namespace fovea::hal::sim {
namespace {

constexpr int kCols = 9, kRows = 6, kSquarePx = 40;

// A checkerboard plane facing a camera at the origin; its inner corners in the world.
struct Board {
  TexturePyramid texture = TexturePyramid::build(make_checkerboard(kCols, kRows, kSquarePx));
  TexturedPlane plane;
  std::vector<cv::Point3f> corners;

  Board(double depth_m, double width_m, double yaw_deg) {
    const cv::Mat& image = texture.levels.front();
    const double m_per_px = width_m / image.cols;
    const double yaw = yaw_deg * CV_PI / 180.0;
    plane.texture = &texture;
    plane.center_m = Eigen::Vector3d(0.02, -0.01, depth_m);
    plane.right_unit = Eigen::Vector3d(std::cos(yaw), 0.0, std::sin(yaw));
    plane.up_unit = Eigen::Vector3d(0.0, -1.0, 0.0);  // camera frame: y down, so image up = -y
    plane.width_m = width_m;
    plane.height_m = image.rows * m_per_px;
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < kCols; ++c) {
        // Inner corner (c, r) sits at texture pixel ((c + 2) s, (r + 2) s).
        const double x = (c + 2) * kSquarePx * m_per_px - plane.width_m / 2;
        const double y = (r + 2) * kSquarePx * m_per_px - plane.height_m / 2;
        const Eigen::Vector3d p = plane.center_m + x * plane.right_unit - y * plane.up_unit;
        corners.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                             static_cast<float>(p.z()));
      }
  }
};

double max_corner_error(const cv::Mat& image, const std::vector<cv::Point3f>& corners,
                        const CameraIntrinsics& k) {
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> found;
  if (!cv::findChessboardCorners(grey, {kCols, kRows}, found)) return 1e9;
  cv::cornerSubPix(grey, found, {5, 5}, {-1, -1},
                   {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 0.001});
  std::vector<cv::Point2f> expected;
  cv::projectPoints(corners, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(k.camera_matrix()),
                    cv::Mat(1, 5, CV_64F, const_cast<double*>(k.distortion.data())), expected);
  double worst = 0.0;
  for (std::size_t i = 0; i < found.size(); ++i)
    worst = std::max(worst, cv::norm(found[i] - expected[i]));
  return worst;
}

TEST(EyeRenderer, CornersLandWhereThePinholeModelPutsThem) {
  CameraIntrinsics k;
  EyeRenderer renderer(k, {}, 1);
  for (double yaw : {0.0, 30.0}) {
    Board board(1.0, 0.8, yaw);
    cv::Mat image;
    renderer.render(std::span(&board.plane, 1), Eigen::Isometry3d::Identity(), image);
    ASSERT_EQ(image.type(), CV_8UC3);
    EXPECT_LT(max_corner_error(image, board.corners, k), 0.25) << "yaw " << yaw;
  }
}

TEST(EyeRenderer, RadialDistortionFollowsOpenCvModel) {
  CameraIntrinsics k;
  k.distortion = {-0.25, 0.08, 0.0, 0.0, 0.0};
  EyeRenderer renderer(k, {}, 1);
  Board board(0.9, 0.9, 0.0);
  cv::Mat image;
  renderer.render(std::span(&board.plane, 1), Eigen::Isometry3d::Identity(), image);
  EXPECT_LT(max_corner_error(image, board.corners, k), 0.3);
  // And the same corners are far from where an ideal pinhole would put them.
  CameraIntrinsics ideal = k;
  ideal.distortion = {};
  EXPECT_GT(max_corner_error(image, board.corners, ideal), 3.0);
}

TEST(EyeRenderer, PlaneBehindTheCameraIsInvisible) {
  CameraIntrinsics k;
  EyeRenderer renderer(k, {.empty_bgr = cv::Scalar(7, 7, 7)}, 1);
  Board board(-1.0, 0.8, 0.0);
  cv::Mat image;
  renderer.render(std::span(&board.plane, 1), Eigen::Isometry3d::Identity(), image);
  EXPECT_EQ(cv::countNonZero(image.reshape(1) != 7), 0);
}

TEST(EyeRenderer, NearerPlaneOccludesWhateverTheOrder) {
  const TexturePyramid white = TexturePyramid::build(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(255)));
  const TexturePyramid black = TexturePyramid::build(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(0)));
  TexturedPlane near_plane{
      &black, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY(), 0.2,
      0.2};
  TexturedPlane far_plane{
      &white, Eigen::Vector3d(0, 0, 3), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY(), 10,
      10};
  CameraIntrinsics k;
  EyeRenderer renderer(k, {}, 1);
  for (bool near_first : {true, false}) {
    std::array<TexturedPlane, 2> planes{near_first ? near_plane : far_plane,
                                        near_first ? far_plane : near_plane};
    cv::Mat image;
    renderer.render(planes, Eigen::Isometry3d::Identity(), image);
    EXPECT_EQ(image.at<cv::Vec3b>(240, 320), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(image.at<cv::Vec3b>(10, 10), cv::Vec3b(255, 255, 255));
    // 0.2 m at 1 m with f = 534 px spans 106.8 px.
    cv::Mat blue;
    cv::extractChannel(image.row(240), blue, 0);
    EXPECT_NEAR(cv::countNonZero(blue < 128), 106.8, 2.0);
  }
}

TEST(EyeRenderer, NoiseIsSeededAndHasTheRequestedSpread) {
  const TexturePyramid grey = TexturePyramid::build(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(128)));
  TexturedPlane wall{
      &grey, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY(), 20, 20};
  CameraIntrinsics k;
  const ImageEffects effects{.noise_sigma = 5.0};
  cv::Mat a, b, c;
  EyeRenderer(k, effects, 42).render(std::span(&wall, 1), Eigen::Isometry3d::Identity(), a);
  EyeRenderer(k, effects, 42).render(std::span(&wall, 1), Eigen::Isometry3d::Identity(), b);
  EyeRenderer(k, effects, 43).render(std::span(&wall, 1), Eigen::Isometry3d::Identity(), c);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(a.reshape(1), mean, stddev);
  EXPECT_NEAR(mean[0], 128.0, 0.5);
  EXPECT_NEAR(stddev[0], 5.0, 0.3);
}

// The renderer tests and samples only the pixels a plane can reach (from its corners): a plane
// partly out of view, tilted, through a strongly distorting lens covers exactly the pixels whose
// rays hit it, as an independent ray cast from OpenCV's undistortion says.
TEST(EyeRenderer, APlaneCoversExactlyThePixelsWhoseRaysHitIt) {
  CameraIntrinsics k;
  k.distortion = {-0.3, 0.1, 0.0, 0.0, 0.0};
  const TexturePyramid white = TexturePyramid::build(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(255)));
  const double yaw = 35.0 * CV_PI / 180.0;
  const TexturedPlane plane{&white,
                            Eigen::Vector3d(0.45, 0.3, 1.0),
                            Eigen::Vector3d(std::cos(yaw), 0.0, std::sin(yaw)),
                            -Eigen::Vector3d::UnitY(),
                            0.5,
                            0.4};
  EyeRenderer renderer(k, {.empty_bgr = cv::Scalar(0, 0, 0)}, 1);
  cv::Mat image;
  renderer.render(std::span(&plane, 1), Eigen::Isometry3d::Identity(), image);

  std::vector<cv::Point2f> pixels, rays;
  for (int v = 0; v < k.height_px; ++v)
    for (int u = 0; u < k.width_px; ++u) pixels.emplace_back(u, v);
  cv::undistortPoints(pixels, rays, cv::Mat(k.camera_matrix()),
                      cv::Mat(1, 5, CV_64F, k.distortion.data()));
  const Eigen::Vector3d normal = plane.right_unit.cross(plane.up_unit);
  int hits = 0, wrong = 0;
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    const Eigen::Vector3d ray(rays[i].x, rays[i].y, 1.0);
    const double s = normal.dot(plane.center_m) / normal.dot(ray);
    const Eigen::Vector3d offset = s * ray - plane.center_m;
    const bool hit = s > 0.0 && std::abs(offset.dot(plane.right_unit)) < plane.width_m / 2 &&
                     std::abs(offset.dot(plane.up_unit)) < plane.height_m / 2;
    const cv::Vec3b px = image.at<cv::Vec3b>(cvRound(pixels[i].y), cvRound(pixels[i].x));
    hits += hit;
    wrong += hit != (px[0] > 0);
  }
  ASSERT_GT(hits, 20000);                         // a good part of the plane is in view...
  ASSERT_LT(hits, k.width_px * k.height_px / 3);  // ...and a good part out of it
  // Pixels on the plane's edge may fall either way (float against double); measured: none. (Before
  // the last 1/16 texel was kept clear of the border, the last half-texel column and row were
  // empty: 1536 pixels here.)
  EXPECT_LE(wrong, 20) << "of " << hits << " pixels the plane covers";
}

TEST(EyeRenderer, NoiseDiffersFromFrameToFrame) {
  const TexturePyramid grey = TexturePyramid::build(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(128)));
  TexturedPlane wall{
      &grey, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY(), 20, 20};
  CameraIntrinsics k;
  EyeRenderer renderer(k, {.noise_sigma = 3.0}, 7);
  std::vector<cv::Mat> frames(4);
  for (cv::Mat& f : frames) renderer.render(std::span(&wall, 1), Eigen::Isometry3d::Identity(), f);
  for (std::size_t i = 1; i < frames.size(); ++i) {
    cv::Mat diff;
    cv::absdiff(frames[i], frames[i - 1], diff);
    // Independent noise of sigma 3 in both: their difference has a spread of 3 sqrt(2).
    cv::Scalar mean, stddev;
    cv::meanStdDev(frames[i].reshape(1) - frames[i - 1].reshape(1) + 128, mean, stddev);
    EXPECT_NEAR(stddev[0], 3.0 * std::sqrt(2.0), 0.5) << "frame " << i;
  }
}

TEST(EyeRenderer, BlurSoftensEdges) {
  Board board(1.0, 0.8, 0.0);
  CameraIntrinsics k;
  cv::Mat sharp, blurred;
  EyeRenderer(k, {}, 1).render(std::span(&board.plane, 1), Eigen::Isometry3d::Identity(), sharp);
  EyeRenderer(k, {.blur_sigma_px = 2.0}, 1)
      .render(std::span(&board.plane, 1), Eigen::Isometry3d::Identity(), blurred);
  cv::Mat gs, gb;
  cv::Laplacian(sharp, gs, CV_32F);
  cv::Laplacian(blurred, gb, CV_32F);
  EXPECT_LT(cv::norm(gb), 0.5 * cv::norm(gs));
}

TEST(EyeRenderer, NonBgrTextureIsSkippedAndOutputStaysBgr) {
  const TexturePyramid grey = TexturePyramid::build(cv::Mat(8, 8, CV_8UC1, cv::Scalar(200)));
  TexturedPlane wall{
      &grey, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY(), 20, 20};
  cv::Mat image;
  EyeRenderer(CameraIntrinsics{}, {}, 1)
      .render(std::span(&wall, 1), Eigen::Isometry3d::Identity(), image);
  EXPECT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(cv::countNonZero(image.reshape(1)), 0);
}

TEST(EyeRenderer, RejectsBadIntrinsics) {
  CameraIntrinsics k;
  k.fx_px = -1.0;
  EXPECT_THROW(EyeRenderer(k, {}, 1), std::invalid_argument);
  EXPECT_THROW(EyeRenderer(CameraIntrinsics{}, {.noise_sigma = -1.0}, 1), std::invalid_argument);
}

}  // namespace
}  // namespace fovea::hal::sim
