#include "finder/finder.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "allocation_counter.hpp"
#include "hal/sim/eye_renderer.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/scenario.hpp"
#include "hal/sim/scenario_suite.hpp"
#include "hal/sim/sim_head_motors.hpp"
#include "hal/sim/sim_stereo_camera.hpp"
#include "serial_opencv.hpp"

namespace fovea::finder {
namespace {

const std::string kData = FOVEA_OPENCV_DATA;

TEST(FinderConfig, RejectsBadParametersByName) {
  const auto message = [](Config c) {
    try {
      Finder f(c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message(Config{.downscale = 0}),
            "finder: parameter 'downscale' = 0 is out of range [1, 8]");
  EXPECT_EQ(
      message(Config{.min_disparity_px = 10, .max_disparity_px = -10}),
      "finder: parameter 'max_disparity_px' = -10 must be greater than min_disparity_px = 10");
  EXPECT_EQ(message(Config{.downscale = 1, .max_disparity_px = 200}),
            "finder: parameter 'max_disparity_px' - 'min_disparity_px' = 328 is more than 256 x "
            "downscale = 256 (the cost volume's disparities at map resolution)");
  EXPECT_EQ(message(Config{.block_px = 8}), "finder: parameter 'block_px' = 8 must be odd");
  EXPECT_EQ(message(Config{.min_area_px = 0}),
            "finder: parameter 'min_area_px' = 0 is out of range [1, 1e+07]");
  EXPECT_EQ(message(Config{.max_extent_fraction = 1.5}),
            "finder: parameter 'max_extent_fraction' = 1.5 is out of range [0.01, 1]");
  EXPECT_EQ(message(Config{.min_size_m = -1}),
            "finder: parameter 'min_size_m' = -1 is out of range [0, 10]");
  EXPECT_EQ(message(Config{.min_edge_width_px = -1}),
            "finder: parameter 'min_edge_width_px' = -1 is out of range [0, 1024]");
  EXPECT_EQ(message(Config{}), "accepted");
}

TEST(Finder, RejectsPairsOfOtherTypesOrSizes) {
  Finder f(Config{});
  const cv::Mat a(480, 640, CV_8UC3, cv::Scalar::all(0)), b(480, 320, CV_8UC3);
  EXPECT_FALSE(f.find(a, b).accepted);
  EXPECT_FALSE(f.find(cv::Mat(480, 640, CV_16UC1), cv::Mat(480, 640, CV_16UC1)).accepted);
  EXPECT_FALSE(f.find(cv::Mat(), cv::Mat()).accepted);
  EXPECT_TRUE(f.find(a, a).accepted);
  EXPECT_FALSE(f.find(a, a).found);  // black: no texture anywhere
  // Another size of the same pixel count (portrait) gets buffers of its own shape.
  const cv::Mat portrait(640, 480, CV_8UC1, cv::Scalar::all(0));
  EXPECT_TRUE(f.find(portrait, portrait).accepted);
}

TEST(Finder, PolicyRanksNearerFirstAndAreaWithinATie) {
  Candidate near{.disparity_px = 20, .area_px = 2000}, far{.disparity_px = -10, .area_px = 90000};
  Candidate near_big{.disparity_px = 21, .area_px = 9000};
  EXPECT_TRUE(ranks_before(near, far, 4));
  EXPECT_FALSE(ranks_before(far, near, 4));
  EXPECT_TRUE(ranks_before(near_big, near, 4));  // 20 and 21 share a step of 4 px
  EXPECT_FALSE(ranks_before(near, near_big, 4));
  EXPECT_TRUE(ranks_before(near_big, near, 0.5));  // not with a step of 0.5 px: nearer first
}

// ---- Rendered scenes: the simulator's head and renderer ---------------------------------------

using hal::sim::TexturedPlane;
using hal::sim::TexturePyramid;

struct Object {
  std::string texture;  // file in opencv-doc's data, or "" for a uniform grey plane
  Eigen::Vector3d centre_m;
  double width_m;
  double pitch_deg = 0.0;  // turned about its horizontal axis, its top edge toward the eyes
};

// What the eyes see of a scene, and where an object's centre falls in each eye.
class Scene {
 public:
  explicit Scene(std::vector<Object> objects) : objects_(std::move(objects)) {
    for (const Object& o : objects_) {
      cv::Mat image = o.texture.empty() ? cv::Mat(240, 240, CV_8UC3, cv::Scalar(128, 128, 128))
                                        : cv::imread(kData + "/" + o.texture, cv::IMREAD_COLOR);
      EXPECT_FALSE(image.empty()) << o.texture;
      textures_.push_back(TexturePyramid::build(image));
    }
    for (std::size_t k = 0; k < objects_.size(); ++k) {
      const cv::Mat& image = textures_[k].levels.front();
      TexturedPlane p;
      p.texture = &textures_[k];
      p.center_m = objects_[k].centre_m;
      p.right_unit = Eigen::Vector3d::UnitX();
      const double pitch = objects_[k].pitch_deg * M_PI / 180.0;
      p.up_unit = Eigen::Vector3d(0, std::cos(pitch), -std::sin(pitch));  // base frame: y up, z on
      p.width_m = objects_[k].width_m;
      p.height_m = objects_[k].width_m * image.rows / image.cols;
      planes_.push_back(p);
    }
  }

  // Renders with the eyes fixating `fixation_m`.
  void render(const Eigen::Vector3d& fixation_m, cv::Mat& left, cv::Mat& right) {
    const hal::sim::Fixation fix = kinematics_.fixation(fixation_m);
    EXPECT_TRUE(fix.reachable);
    joints_ = fix.joints_deg;
    hal::sim::EyeRenderer eye(hal::CameraIntrinsics{}, {.noise_sigma = 1.0}, 7);
    eye.render(planes_, kinematics_.camera_pose(joints_, true), left);
    eye.render(planes_, kinematics_.camera_pose(joints_, false), right);
  }

  // Where a world point falls in one eye, px from the image centre (x right, y down).
  cv::Point2d project(const Eigen::Vector3d& p_m, bool left_eye) const {
    const Eigen::Vector3d c = kinematics_.camera_pose(joints_, left_eye).inverse() * p_m;
    const hal::CameraIntrinsics k;
    return {k.fx_px * c.x() / c.z(), k.fy_px * c.y() / c.z()};
  }

  const Object& object(std::size_t k) const { return objects_[k]; }
  const TexturedPlane& plane(std::size_t k) const { return planes_[k]; }
  double vergence_deg() const {
    return joints_[hal::index(hal::Joint::left_eye)] - joints_[hal::index(hal::Joint::right_eye)];
  }

 private:
  std::vector<Object> objects_;
  std::vector<TexturePyramid> textures_;  // the planes point into it: filled before them
  std::vector<TexturedPlane> planes_;
  hal::sim::HeadKinematics kinematics_{hal::sim::HeadGeometry{}};
  hal::PerJoint<double> joints_{};
};

// The eyes sit 0.15 m above the base origin (tilt axis 0.10 m, eye plane 0.05 m above it).
constexpr double kEyeY = 0.15;

const Object kBackground{"building.jpg", {0, kEyeY, 5.0}, 12.0};

struct Truth {
  cv::Point2d left;
  double disparity_px;
};
Truth truth(const Scene& scene, std::size_t k) {
  const cv::Point2d l = scene.project(scene.object(k).centre_m, true);
  const cv::Point2d r = scene.project(scene.object(k).centre_m, false);
  return {l, l.x - r.x};
}

void print(const char* what, const Result& r, const Truth& t) {
  std::printf("%s: %zu regions, %zu candidates; truth (%.1f, %.1f) d %.2f\n", what, r.regions,
              r.count, t.left.x, t.left.y, t.disparity_px);
  for (std::size_t k = 0; k < r.count; ++k) {
    const Candidate& c = r.candidates[k];
    std::printf("  (%.1f, %.1f) d %.2f area %.0f %.0fx%.0f conf %.2f\n", c.x_px, c.y_px,
                c.disparity_px, c.area_px, c.width_px, c.height_px, c.confidence);
  }
}

// The centre within 10 px (at most 8.1 px measured: the 28 px blocks widen a region by up to half
// a block at its depth edges, not always alike on both sides), the disparity within 2 px (0.3 px
// measured: refined at full resolution).
void expect_found(const Result& r, const Truth& t) {
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(r.best.x_px, t.left.x, 10.0);
  EXPECT_NEAR(r.best.y_px, t.left.y, 10.0);
  EXPECT_NEAR(r.best.disparity_px, t.disparity_px, 2.0);
}

TEST(FinderScene, FindsATargetNearerThanFixationOffCentre) {
  // Target (baboon, 0.3 m) at 1 m, right and below; a distractor (fruits) at 2.5 m on the left;
  // the eyes fixate the building at 3 m, above the target.
  Scene scene({kBackground,
               {"baboon.jpg", {0.12, kEyeY - 0.08, 1.0}, 0.3},
               {"fruits.jpg", {-0.6, kEyeY + 0.1, 2.5}, 0.8}});
  cv::Mat left, right;
  scene.render({0.05, kEyeY + 0.2, 3.0}, left, right);
  Finder f(Config{});
  const Result r = f.find(left, right);
  const Truth t = truth(scene, 1);
  print("nearer", r, t);
  EXPECT_GT(t.disparity_px, 40);
  EXPECT_GT(t.left.x, 20);
  expect_found(r, t);
  // The distractor is found too, ranked after the target.
  ASSERT_GE(r.count, 2u);
  const Truth d = truth(scene, 2);
  bool distractor = false;
  for (std::size_t k = 1; k < r.count; ++k) {
    distractor |= std::abs(r.candidates[k].disparity_px - d.disparity_px) < 2.0 &&
                  std::abs(r.candidates[k].x_px - d.left.x) < 20.0;
  }
  EXPECT_TRUE(distractor);
}

TEST(FinderScene, FindsATargetFartherThanFixation) {
  // Eyes verged at 1 m: the target at 1.8 m (left, above) has negative disparity, the
  // distractor at 3 m and the background more negative still.
  Scene scene({kBackground,
               {"graf1.png", {-0.25, kEyeY + 0.1, 1.8}, 0.4},
               {"fruits.jpg", {0.5, kEyeY - 0.2, 3.0}, 0.8}});
  cv::Mat left, right;
  scene.render({0.0, kEyeY, 1.0}, left, right);
  Finder f(Config{});
  const Result r = f.find(left, right);
  const Truth t = truth(scene, 1);
  print("farther", r, t);
  EXPECT_LT(t.disparity_px, -30);
  expect_found(r, t);
}

TEST(FinderScene, EyesVergedNearFindTheTargetInTheRectifiedPair) {
  // Suite scenario 030: the head starts verged at 15 deg (0.8 m); the target (0.2 m) at 2.2 m is
  // about 90 px beyond fixation, the building at 5 m 110 px at the centre, more than the fixed
  // range's 128 px at the sides, and with vertical disparity in the corners: false matches there
  // (a corner at -3 px) outrank the target. Rectified for the eyes' vergence, the target comes
  // first, and is given back in the eyes' own images.
  Scene scene({kBackground, {"fruits.jpg", {0.05, kEyeY + 0.12, 2.2}, 0.2}});
  cv::Mat left, right;
  scene.render({0.0, kEyeY, 0.8}, left, right);
  EXPECT_NEAR(scene.vergence_deg(), 15.2, 0.3);
  Finder f(Config{.max_disparity_px = 224});  // the patch tracker's range
  const Truth t = truth(scene, 1);
  print("the eyes' pair", f.find(left, right), t);
  const Result r = f.find(left, right, Eyes{scene.vergence_deg(), hal::CameraIntrinsics{}.fx_px});
  print("rectified", r, t);
  EXPECT_LT(t.disparity_px, -60);
  expect_found(r, t);
  const cv::Point2d right_centre = scene.project(scene.object(1).centre_m, false);
  // The right eye sees the centre on another row (vertical disparity): the seed goes there.
  EXPECT_NEAR(r.best.right_y_px - r.best.y_px, right_centre.y - t.left.y, 1.0);
  // A pair seen with parallel eyes needs no rectification: vergence 0 finds what find() does.
  Scene parallel({kBackground, {"fruits.jpg", {0.1, kEyeY, 1.5}, 0.3}});
  parallel.render({0.0, kEyeY, 1e4}, left, right);
  const Result plain = f.find(left, right);
  const Result zero = f.find(left, right, Eyes{0.0, hal::CameraIntrinsics{}.fx_px});
  ASSERT_TRUE(plain.found);
  ASSERT_TRUE(zero.found);
  EXPECT_NEAR(zero.best.x_px, plain.best.x_px, 4.0);
  EXPECT_NEAR(zero.best.disparity_px, plain.best.disparity_px, 1.0);
}

TEST(FinderScene, ANearObjectSeenObliquelyIsCentredInSpaceNotInTheImage) {
  // A card of 0.25 m at 0.6 m, its top turned 25 deg toward the eyes: its upper half is nearer and
  // larger in the image, so its box's centre lies above its own. With the vergence known (the
  // rectified search), or a crop's geometry (ViewGeometry), the plane fitted to its disparities
  // puts the centre back.
  Scene scene({kBackground, {"fruits.jpg", {0.0, kEyeY - 0.05, 0.6}, 0.25, 25.0}});
  const TexturedPlane& card = scene.plane(1);
  cv::Mat left, right;
  scene.render(card.center_m, left, right);
  const Truth t = truth(scene, 1);
  double top = 1e9, bottom = -1e9;  // the box of its image: its corners' projections
  for (const double sx : {-0.5, 0.5}) {
    for (const double sy : {-0.5, 0.5}) {
      const cv::Point2d p = scene.project(
          card.center_m + sx * card.width_m * card.right_unit + sy * card.height_m * card.up_unit,
          true);
      top = std::min(top, p.y);
      bottom = std::max(bottom, p.y);
    }
  }
  const double box_centre_y = 0.5 * (top + bottom);
  EXPECT_LT(box_centre_y - t.left.y, -10.0);  // the box's centre is well above the card's (11.9 px)
  Finder f(Config{.max_disparity_px = 224});
  const double focal = hal::CameraIntrinsics{}.fx_px;
  const Result r = f.find(left, right, Eyes{scene.vergence_deg(), focal});
  print("oblique, rectified", r, t);
  expect_found(r, t);
  // Measured: 5.9 px above (the box's centre 11.9 px above; what is left is the region's widening
  // at its textured edges); the crop below: 4.1 px centred in space, 16.0 px in the image.
  EXPECT_NEAR(r.best.y_px, t.left.y, 7.0);
  // A crop of each eye around the card (the right eye's shifted by nothing: the card is at the
  // fixation point's depth), its geometry known: a point at infinity has disparity -2 f tan(v/2);
  // the eyes' own views, verged: centred in space vertically.
  const cv::Rect win(140, 60, 360, 360);
  const double v = scene.vergence_deg() * M_PI / 180.0;
  const ViewGeometry view{-2.0 * focal * std::tan(v / 2.0),
                          win.x + (win.width - 1) / 2.0 - (left.cols - 1) / 2.0,
                          win.y + (win.height - 1) / 2.0 - (left.rows - 1) / 2.0, true};
  const Result in_space = f.find(left(win), right(win), view);
  const Result in_image = f.find(left(win), right(win));
  ASSERT_TRUE(in_space.found);
  ASSERT_TRUE(in_image.found);
  const double y_space = in_space.best.y_px + view.centre_y_px;
  const double y_image = in_image.best.y_px + view.centre_y_px;
  std::printf("crop: centred in space y %.1f, in the image %.1f; truth %.1f, box %.1f\n", y_space,
              y_image, t.left.y, box_centre_y);
  EXPECT_NEAR(y_space, t.left.y, 7.0);
  EXPECT_LT(y_image - t.left.y, -10.0);
}

TEST(FinderScene, IgnoresASmallNearObjectAndAnUntexturedNearPlane) {
  // A 4 cm patch of texture at 0.7 m (about 30 x 30 px, below min_area_px) and a uniform grey
  // plane of 0.3 m at 0.8 m, both nearer than the target at 1.2 m.
  Scene scene({kBackground,
               {"baboon.jpg", {0.1, kEyeY, 1.2}, 0.3},
               {"fruits.jpg", {-0.15, kEyeY + 0.1, 0.7}, 0.04},
               {"", {-0.25, kEyeY - 0.15, 0.8}, 0.3}});
  cv::Mat left, right;
  scene.render({0.0, kEyeY, 2.0}, left, right);
  Finder f(Config{});
  const Result r = f.find(left, right);
  const Truth t = truth(scene, 1);
  print("small and untextured", r, t);
  expect_found(r, t);
  // Nothing at the small one's or the grey plane's disparity is a candidate at all.
  const double small_px = truth(scene, 2).disparity_px, grey_px = truth(scene, 3).disparity_px;
  EXPECT_GT(small_px, t.disparity_px + 20);
  EXPECT_GT(grey_px, t.disparity_px + 20);
  for (std::size_t k = 0; k < r.count; ++k) {
    EXPECT_GT(std::abs(r.candidates[k].disparity_px - small_px), 10) << k;
    EXPECT_GT(std::abs(r.candidates[k].disparity_px - grey_px), 10) << k;
  }
}

TEST(FinderScene, ASmallCardNearTheEyesIsNotTakenWhenSizesInMetresAreKnown) {
  // A 6 cm card at 0.6 m (about 53 px across, larger than min_area_px once block matching has
  // widened it) before the target, a 0.25 m baboon at 1.3 m. Nearest first, the card is the
  // policy's; with the eyes' baseline the search knows it is 6 cm across, under min_size_m.
  Scene scene({kBackground,
               {"baboon.jpg", {0.1, kEyeY, 1.3}, 0.25},
               {"fruits.jpg", {-0.2, kEyeY + 0.05, 0.6}, 0.06}});
  cv::Mat left, right;
  scene.render({0.0, kEyeY, 2.0}, left, right);
  Finder f(Config{.max_disparity_px = 224, .min_size_m = 0.08});
  const double focal = hal::CameraIntrinsics{}.fx_px;
  const Truth t = truth(scene, 1), card = truth(scene, 2);
  const Result unknown = f.find(left, right, Eyes{scene.vergence_deg(), focal});
  print("small card, baseline unknown", unknown, card);
  ASSERT_TRUE(unknown.found);
  EXPECT_NEAR(unknown.best.disparity_px, card.disparity_px, 4.0);  // the card, nearest
  const Result known = f.find(left, right, Eyes{scene.vergence_deg(), focal, 0.2});
  print("small card, baseline 0.2 m", known, t);
  expect_found(known, t);
  for (std::size_t k = 0; k < known.count; ++k) {
    EXPECT_GT(std::abs(known.candidates[k].disparity_px - card.disparity_px), 10) << k;
  }
}

// The patch tracker's acquisition search (components/patch_tracker: finder_min_area_px,
// finder_min_size_m).
const Config kPatchTrackerSearch{.max_disparity_px = 224, .min_area_px = 1000, .min_size_m = 0.08};

// A generated suite's scenario as the head sees it at t = 0 (the sim camera's noise on): the pair,
// the target's centre in the left image, and the eyes' vergence with the sim head's baseline.
struct SuiteView {
  hal::StereoFrame frame;
  Truth truth;
  Eyes eyes;
};
SuiteView suite_view(std::uint64_t seed, int index) {
  const hal::sim::Scenario scenario = hal::sim::parse_scenario(
      hal::sim::generate_scenario(seed, index),
      "suite " + std::to_string(seed) + "/" + std::to_string(index), kData);
  const hal::sim::HeadKinematics kinematics{hal::sim::HeadGeometry{}};
  const hal::sim::SimHeadMotors motors{hal::sim::ServoConfig{}};
  hal::sim::SimCameraConfig camera_config;
  camera_config.effects.noise_sigma = 1.0;
  hal::sim::SimStereoCamera camera(camera_config, kinematics, scenario, motors);
  const hal::PerJoint<double> joints = scenario.start_joints_deg;
  SuiteView v;
  camera.render(0, joints, v.frame);
  const Eigen::Vector3d target_m = hal::sim::ground_truth(scenario, kinematics, 0, joints).target_m;
  const Eigen::Vector3d c = kinematics.camera_pose(joints, true).inverse() * target_m;
  const hal::CameraIntrinsics k;
  v.truth = {{k.fx_px * c.x() / c.z(), k.fy_px * c.y() / c.z()}, 0.0};
  v.eyes = {joints[hal::index(hal::Joint::left_eye)] - joints[hal::index(hal::Joint::right_eye)],
            k.fx_px, 0.2};
  return v;
}

// Seed 10's scenario 030 of the generated suite at t = 0: a 0.21 m card at 2.2 m, the eyes verged
// on 0.8 m (14 deg) before a 5.1 m wall. At the left image's edge the blocks of a 20 x 72 px piece
// of the wall, half beyond the view, match at 2.2 m's disparity, just nearer than the card: with
// an area limit of 1000 px² the policy took it, and the acquisition took 4.5 s instead of 0.5.
TEST(FinderSuite, ASliverOfTheWallTheImageEdgeCutsIsNotTakenForTheTarget) {
  const SuiteView v = suite_view(10, 30);
  const hal::CameraIntrinsics k;
  Config without = kPatchTrackerSearch;
  without.min_edge_width_px = 0;
  Finder all(without);
  const Result with_sliver = all.find(v.frame.left, v.frame.right, v.eyes);
  print("sliver kept", with_sliver, v.truth);
  ASSERT_TRUE(with_sliver.found);
  EXPECT_LT(with_sliver.best.x_px, -k.width_px / 2.0 + 20);
  EXPECT_LT(with_sliver.best.width_px, Config{}.min_edge_width_px);
  Finder f(kPatchTrackerSearch);
  const Result r = f.find(v.frame.left, v.frame.right, v.eyes);
  print("sliver cut", r, v.truth);
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(r.best.x_px, v.truth.left.x, 10.0);
  EXPECT_NEAR(r.best.y_px, v.truth.left.y, 10.0);
  EXPECT_EQ(r.count + 1, with_sliver.count);  // the sliver alone is gone
}

// Seed 20's scenario 035 at t = 0: a 0.39 m card 0.6 m away, 445 x 436 px, cut by the image's
// top, the eyes verged on 1.6 m before a wall at 6.5 m. Its box covers more than half the view,
// which made it background, and the head never moved (the scene was never acquired). What is
// matched around it lies 195 px farther: it stands out, as the background never does.
TEST(FinderSuite, AnObjectNearEnoughToFillTheViewIsACandidate) {
  const SuiteView v = suite_view(20, 35);
  const hal::CameraIntrinsics k;
  Finder f(kPatchTrackerSearch);
  const Result r = f.find(v.frame.left, v.frame.right, v.eyes);
  print("a card filling the view", r, v.truth);
  ASSERT_TRUE(r.found);
  EXPECT_GE(r.best.width_px * r.best.height_px, 0.5 * k.width_px * k.height_px);
  // Its box holds the card's centre, at the card's disparity, not the wall's.
  EXPECT_LE(std::abs(v.truth.left.x - r.best.x_px), r.best.width_px / 2);
  EXPECT_LE(std::abs(v.truth.left.y - r.best.y_px), r.best.height_px / 2);
  EXPECT_GT(r.best.disparity_px, 100.0);
}

TEST(FinderScene, BackgroundAloneIsNotACandidate) {
  Scene scene({kBackground});
  cv::Mat left, right;
  scene.render({0.1, kEyeY, 1.5}, left, right);
  Finder f(Config{});
  const Result r = f.find(left, right);
  print("background only", r, {{0, 0}, 0});
  EXPECT_FALSE(r.found);
  EXPECT_GT(r.regions, 0u);  // the background was matched, and left out as background
}

TEST(FinderScene, GreyInputGivesTheSameCandidate) {
  Scene scene({kBackground, {"baboon.jpg", {0.0, kEyeY, 1.0}, 0.3}});
  cv::Mat left, right, grey_l, grey_r;
  scene.render({0.0, kEyeY, 2.0}, left, right);
  cv::cvtColor(left, grey_l, cv::COLOR_BGR2GRAY);
  cv::cvtColor(right, grey_r, cv::COLOR_BGR2GRAY);
  Finder f(Config{});
  const Result colour = f.find(left, right);
  const Result grey = f.find(grey_l, grey_r);
  ASSERT_TRUE(colour.found);
  ASSERT_TRUE(grey.found);
  EXPECT_EQ(colour.best.disparity_px, grey.best.disparity_px);
  EXPECT_EQ(colour.best.x_px, grey.best.x_px);
  expect_found(grey, truth(scene, 1));
}

TEST(Finder, FindDoesNotAllocateAfterTheFirstPair) {
  const fovea::test::SerialOpenCv serial;  // every allocation on this thread, and counted
  Scene scene({kBackground, {"baboon.jpg", {0.0, kEyeY, 1.0}, 0.3}});
  cv::Mat left, right;
  scene.render({0.0, kEyeY, 2.0}, left, right);
  Finder f(Config{});
  ASSERT_TRUE(f.find(left, right).found);  // allocates its buffers once
  const long before = fovea::test::allocation_count();
  for (int k = 0; k < 3; ++k)
    ASSERT_TRUE(f.find(k % 2 ? right : left, k % 2 ? left : right).accepted);
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  // Rectified for the eyes' vergence: its view is allocated once too.
  const Eyes eyes{scene.vergence_deg(), hal::CameraIntrinsics{}.fx_px};
  ASSERT_TRUE(f.find(left, right, eyes).found);
  const long rectified = fovea::test::allocation_count();
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(f.find(left, right, eyes).found);
  EXPECT_EQ(fovea::test::allocation_count() - rectified, 0);
  // Centred in space (the plane fitted to each region's disparities) with a view's geometry.
  const ViewGeometry view{-60.0, 0.0, 0.0};
  ASSERT_TRUE(f.find(left, right, view).found);
  const long in_space = fovea::test::allocation_count();
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(f.find(left, right, view).found);
  EXPECT_EQ(fovea::test::allocation_count() - in_space, 0);
}

// ---- Real stereo: Middlebury's Aloe ------------------------------------------------------------

// The ground truth around a point, scaled: the median of the known values (0 is unknown, along
// occlusions) within 7 px.
struct LocalTruth {
  double median_px = 0;
  std::size_t known = 0;
};
LocalTruth local_truth(const cv::Mat& gt, double scale, const Candidate& c) {
  const int x = static_cast<int>(std::lround(c.x_px + (gt.cols - 1) / 2.0));
  const int y = static_cast<int>(std::lround(c.y_px + (gt.rows - 1) / 2.0));
  std::vector<int> known;
  for (int v = std::max(y - 7, 0); v <= std::min(y + 7, gt.rows - 1); ++v)
    for (int u = std::max(x - 7, 0); u <= std::min(x + 7, gt.cols - 1); ++u)
      if (const int g = gt.at<std::uint8_t>(v, u); g > 0) known.push_back(g);
  LocalTruth t;
  t.known = known.size();
  if (known.empty()) return t;
  std::sort(known.begin(), known.end());
  t.median_px = known[known.size() / 2] * scale;
  return t;
}

// Middlebury's Aloe at 640 px wide. The candidates are regions of one disparity on a plant whose
// leaves cross at many depths: at least two thirds of them (and at least 4) have the ground
// truth's disparity at their centre within 2 px. The others' centres lie where leaves cross (the
// 31 px patch mixes two depths); the test prints them.
TEST(FinderAloe, CandidatesHaveTheGroundTruthDisparityAtTheirCentre) {
  cv::Mat left = cv::imread(kData + "/aloeL.jpg", cv::IMREAD_COLOR);
  cv::Mat right = cv::imread(kData + "/aloeR.jpg", cv::IMREAD_COLOR);
  cv::Mat gt = cv::imread(kData + "/aloeGT.png", cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(left.empty() || right.empty() || gt.empty());
  const double scale = 640.0 / left.cols;
  const cv::Size size(640, static_cast<int>(std::lround(left.rows * scale)));
  cv::resize(left, left, size, 0, 0, cv::INTER_AREA);
  cv::resize(right, right, size, 0, 0, cv::INTER_AREA);
  cv::resize(gt, gt, size, 0, 0, cv::INTER_NEAREST);
  Finder f(Config{});
  const Result r = f.find(left, right);
  ASSERT_TRUE(r.found);
  std::size_t agree = 0;
  for (std::size_t k = 0; k < r.count; ++k) {
    const Candidate& c = r.candidates[k];
    const LocalTruth t = local_truth(gt, scale, c);
    const bool ok = t.known >= 50 && std::abs(c.disparity_px - t.median_px) <= 2.0;
    std::printf("candidate %zu (%.0f, %.0f) area %.0f: d %.2f, truth %.2f (%zu known)%s\n", k,
                c.x_px, c.y_px, c.area_px, c.disparity_px, t.median_px, t.known,
                ok ? "" : "  <- off");
    agree += ok;
  }
  EXPECT_GE(agree, 4u);
  EXPECT_GE(3 * agree, 2 * r.count);
  RecordProperty("aloe_candidates", static_cast<int>(r.count));
  RecordProperty("aloe_agree", static_cast<int>(agree));
}

}  // namespace
}  // namespace fovea::finder
