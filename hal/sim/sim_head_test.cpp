#include "hal/sim/sim_head.hpp"

#include <chrono>
#include <thread>

#include "hal/sim/render_worker.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <opencv2/imgproc.hpp>

namespace fovea::hal::sim {
namespace {

constexpr std::int64_t kMs = 1'000'000;

SimHeadConfig config_for(const char* scenario) {
  SimHeadConfig c;
  c.scenario_path = std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/" + scenario;
  return c;
}

// Drives every joint toward the ground-truth fixation until `until_ns`, commanding at 100 Hz
// as a gaze controller would.
void fixate(SimHead& head, std::int64_t from_ns, std::int64_t until_ns) {
  for (std::int64_t t = from_ns; t <= until_ns; t += kMs) {
    if (t % (10 * kMs) == 0) {
      const GroundTruth truth = head.ground_truth(t);
      for (Joint j : kAllJoints)
        head.motors().command_position(j, truth.fixation.joints_deg[index(j)], t);
    }
    head.motors().update(t);
  }
}

double centre_match(const cv::Mat& a, const cv::Mat& b, int shift_px) {
  const cv::Rect roi(320 - 30, 240 - 30, 60, 60);
  cv::Mat ga, gb, score;
  cv::cvtColor(a(roi), ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b(roi + cv::Point(shift_px, 0)), gb, cv::COLOR_BGR2GRAY);
  cv::matchTemplate(ga, gb, score, cv::TM_CCOEFF_NORMED);
  return score.at<float>(0, 0);
}

TEST(SimHead, FixatingTheGroundTruthGivesZeroDisparityAtTheCentre) {
  SimHead head(config_for("depth_steps.xml"));
  StereoFrame frame;
  fixate(head, 0, 1500 * kMs);
  ASSERT_TRUE(head.camera().grab(1500 * kMs, frame));
  EXPECT_EQ(frame.left.size(), cv::Size(640, 480));
  EXPECT_EQ(frame.left_stamp_ns, 1500 * kMs);
  // The target (fruits) is at the centre of both eyes: the centres match each other...
  EXPECT_GT(centre_match(frame.left, frame.right, 0), 0.95);
  // ...and not when the head verges on the background instead.
  for (Joint j : {Joint::left_eye, Joint::right_eye})
    head.motors().command_position(j, 0.0, 1500 * kMs);
  for (std::int64_t t = 1501 * kMs; t <= 1800 * kMs; t += kMs) head.motors().update(t);
  ASSERT_TRUE(head.camera().grab(1800 * kMs, frame));
  EXPECT_LT(centre_match(frame.left, frame.right, 0), 0.6);
}

// On the system clock sim_head renders on a RenderWorker with the joints read at the exposure:
// the frames are those the camera renders itself from the same joints, in the order submitted,
// whatever the motors do meanwhile.
TEST(SimHead, TheRenderWorkerRendersWithTheJointsOfTheExposureInOrder) {
  SimHeadConfig c = config_for("sinusoid.xml");
  c.camera.effects.noise_sigma = 2.0;  // the noise streams must advance in the same order
  SimHead on_worker(c), in_place(c);
  fixate(on_worker, 0, 400 * kMs);
  std::vector<PerJoint<double>> joints;
  std::vector<StereoFrame> frames(3), expected(3);
  {
    RenderWorker worker(on_worker.camera(), 2);
    std::uint64_t last = 0;
    for (int i = 0; i < 3; ++i) {
      joints.push_back(positions_deg(on_worker.motors().state()));
      std::uint64_t n = 0;
      while ((n = worker.submit((400 + 33 * i) * kMs, joints.back(), frames[i])) == 0)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));  // two wait at most
      EXPECT_EQ(n, last + 1);
      last = n;
      // The head moves on while the frame renders.
      fixate(on_worker, (401 + 33 * i) * kMs, (433 + 33 * i) * kMs);
    }
    while (worker.completed() < 3) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  for (int i = 0; i < 3; ++i) {
    in_place.camera().render((400 + 33 * i) * kMs, joints[i], expected[i]);
    EXPECT_EQ(cv::norm(frames[i].left, expected[i].left, cv::NORM_INF), 0.0) << i;
    EXPECT_EQ(cv::norm(frames[i].right, expected[i].right, cv::NORM_INF), 0.0) << i;
  }
  EXPECT_GT(cv::norm(frames[0].left, frames[2].left, cv::NORM_INF), 0.0);
  EXPECT_THROW(RenderWorker(in_place.camera(), 0), std::invalid_argument);
}

TEST(SimHead, GroundTruthFollowsTheScript) {
  SimHead head(config_for("depth_steps.xml"));
  EXPECT_DOUBLE_EQ(head.ground_truth(1000 * kMs).target.range_m, 1.2);
  EXPECT_DOUBLE_EQ(head.ground_truth(3000 * kMs).target.range_m, 0.6);
  EXPECT_GT(head.ground_truth(3000 * kMs).fixation.vergence_deg,
            head.ground_truth(1000 * kMs).fixation.vergence_deg);
  EXPECT_DOUBLE_EQ(head.ground_truth(7000 * kMs).target.azimuth_deg, 10.0);
  EXPECT_GT(head.ground_truth(7000 * kMs).fixation.joints_deg[index(Joint::pan)], 9.0);
}

TEST(SimHead, RunsDeterministicallyFasterThanRealTime) {
  auto run = [] {
    SimHeadConfig c = config_for("pursuit.xml");
    c.camera.effects.noise_sigma = 3.0;
    SimHead head(c);
    StereoFrame frame;
    for (std::int64_t t = 0; t <= 500 * kMs; t += 10 * kMs) {
      fixate(head, t, t + 9 * kMs);
      head.camera().grab(t + 9 * kMs, frame);
    }
    return std::make_pair(frame.left.clone(), frame.sequence);
  };
  const auto [a, seq_a] = run();
  const auto [b, seq_b] = run();
  EXPECT_EQ(seq_a, 50u);
  EXPECT_EQ(seq_b, 50u);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

// A scene of plain colours: grey background, red target at 1 m straight ahead, and `objects`.
Scenario plain_scene(const std::string& objects, const std::string& target_motions = "") {
  Scenario s = parse_scenario(
      "<scenario name=\"occlusion\" duration_s=\"4\">\n"
      "  <background texture=\"checkerboard:2x2\" distance_m=\"5\" width_m=\"12\" "
      "height_m=\"9\"/>\n"
      "  <target texture=\"checkerboard:2x2\" width_m=\"0.3\" height_m=\"0.3\" depth_m=\"1\">" +
          target_motions + "</target>\n" + objects + "</scenario>\n",
      "occlusion.xml", ".");
  s.background.image = cv::Mat(32, 32, CV_8UC3, cv::Scalar(128, 128, 128));
  s.target.plane.image = cv::Mat(32, 32, CV_8UC3, cv::Scalar(0, 0, 255));
  const std::array<cv::Scalar, 2> colours{cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
  for (std::size_t i = 0; i < s.objects.size(); ++i)
    s.objects[i].plane.image = cv::Mat(32, 32, CV_8UC3, colours[i % 2]);
  return s;
}

// The head fixating the target at t = 0 (a static target: it stays fixated).
std::unique_ptr<SimHead> fixated_on_target(Scenario scenario) {
  SimHeadConfig c;
  const GroundTruth g = ground_truth(scenario, HeadKinematics(c.geometry), 0, {});
  c.servo.initial_position_deg = g.fixation.joints_deg;
  return std::make_unique<SimHead>(c, std::move(scenario));
}

int pixels_of(const cv::Mat& image, const cv::Vec3b& colour) {
  cv::Mat mask;
  cv::inRange(image, colour, colour, mask);
  return cv::countNonZero(mask);
}

const cv::Vec3b kRed(0, 0, 255), kGreen(0, 255, 0), kBlue(255, 0, 0);

TEST(SimHead, StartsAtTheScenariosHeadPoseWhenAsked) {
  Scenario s = parse_scenario(
      "<scenario name=\"pose\">\n"
      "  <background texture=\"checkerboard:2x2\" distance_m=\"5\" width_m=\"12\" "
      "height_m=\"9\"/>\n"
      "  <head pan_deg=\"4\" tilt_deg=\"-2\" version_deg=\"1\" vergence_deg=\"8\"/>\n"
      "  <target texture=\"checkerboard:2x2\" width_m=\"0.3\" height_m=\"0.3\" "
      "depth_m=\"1\"/>\n"
      "</scenario>\n",
      "pose.xml", ".");
  SimHeadConfig c;
  c.start_at_scenario_pose = true;
  c.servo.initial_position_deg = {9, 9, 9, 9};  // ignored
  SimHead head(c, s);
  const HeadState state = head.motors().state();
  EXPECT_DOUBLE_EQ(state.joints[index(Joint::pan)].position_deg, 4.0);
  EXPECT_DOUBLE_EQ(state.joints[index(Joint::tilt)].position_deg, -2.0);
  EXPECT_DOUBLE_EQ(state.joints[index(Joint::left_eye)].position_deg, 5.0);
  EXPECT_DOUBLE_EQ(state.joints[index(Joint::right_eye)].position_deg, -3.0);
  c.start_at_scenario_pose = false;  // the default: the servo's own initial position
  SimHead other(c, s);
  EXPECT_DOUBLE_EQ(other.motors().state().joints[index(Joint::pan)].position_deg, 9.0);
}

TEST(SimHead, TheOccluderExampleHidesTheTargetWhileTheBarPassesAndCountsTheJump) {
  SimHeadConfig c = config_for("occluder.xml");
  c.start_at_scenario_pose = true;
  SimHead head(c);
  ASSERT_EQ(head.scenario().objects.size(), 2u);
  int occluded = 0;
  for (int ms = 0; ms <= 7000; ms += 10) {
    const GroundTruth g = head.ground_truth(ms * kMs);
    EXPECT_EQ(g.target_jumps, ms >= 5000 ? 1u : 0u) << ms;
    if (!g.target_occluded) continue;
    ++occluded;
    EXPECT_GT(ms, 2000);  // the bar is still far left before its ramp
    EXPECT_LT(ms, 4000);  // and far right after it; the box is behind the target
  }
  EXPECT_GT(occluded, 20);
}

TEST(SimHead, AnObjectInFrontOfTheTargetHidesItInBothEyes) {
  // The eyes are 0.14 m above the base origin: their lines of sight to the target pass 0.06 m
  // high at 0.6 m, and +-0.04 m to the side. The object is centred on them.
  auto head = fixated_on_target(plain_scene(
      "  <object name=\"front\" texture=\"checkerboard:2x2\" width_m=\"0.12\" height_m=\"0.12\" "
      "elevation_deg=\"5.7\" depth_m=\"0.6\"/>\n"));
  StereoFrame frame;
  ASSERT_TRUE(head->camera().grab(0, frame));
  for (const cv::Mat* eye : {&frame.left, &frame.right}) {
    EXPECT_EQ(eye->at<cv::Vec3b>(240, 320), kGreen);  // the fixated point is on the object
    EXPECT_GT(pixels_of(*eye, kRed), 2000);           // the target shows around it
    EXPECT_GT(pixels_of(*eye, kGreen), 2000);
  }
  EXPECT_TRUE(head->ground_truth(0).target_occluded);
}

TEST(SimHead, AnObjectBehindTheTargetIsHiddenByIt) {
  const std::string behind =
      "  <object name=\"behind\" texture=\"checkerboard:2x2\" width_m=\"0.2\" height_m=\"0.2\" "
      "depth_m=\"1.6\"/>\n";
  auto head = fixated_on_target(plain_scene(behind));
  StereoFrame frame;
  ASSERT_TRUE(head->camera().grab(0, frame));
  for (const cv::Mat* eye : {&frame.left, &frame.right}) {
    EXPECT_EQ(eye->at<cv::Vec3b>(240, 320), kRed);
    EXPECT_EQ(pixels_of(*eye, kGreen), 0);  // not one pixel of it
  }
  EXPECT_FALSE(head->ground_truth(0).target_occluded);
  // The same object with the target out of the way is there to be seen: the test above can fail.
  Scenario moved = plain_scene(behind, "<step at_s=\"1\" azimuth_deg=\"40\"/>");
  auto alone = fixated_on_target(std::move(moved));
  ASSERT_TRUE(alone->camera().grab(1000 * kMs, frame));
  for (const cv::Mat* eye : {&frame.left, &frame.right}) {
    EXPECT_EQ(eye->at<cv::Vec3b>(240, 320), kGreen);
    EXPECT_EQ(pixels_of(*eye, kRed), 0);
  }
}

TEST(SimHead, GroundTruthSaysWhenAPassingObjectOccludesTheTargetAndCountsItsJumps) {
  // An occluder crosses in front of the target from left to right between 1 s and 3 s; the target
  // steps 8 deg right at 3.5 s and 0.3 deg more at 4 s (not a jump: below 0.5 deg).
  auto head = fixated_on_target(plain_scene(
      "  <object name=\"bar\" texture=\"checkerboard:2x2\" width_m=\"0.15\" height_m=\"0.5\" "
      "azimuth_deg=\"-30\" depth_m=\"0.5\"><ramp start_s=\"1\" end_s=\"3\" "
      "azimuth_deg=\"30\"/></object>\n",
      "<step at_s=\"3.5\" azimuth_deg=\"8\"/><step at_s=\"4\" azimuth_deg=\"8.3\"/>"));
  int occluded = 0, first = -1, last = -1;
  for (int ms = 0; ms <= 4500; ms += 10) {
    const GroundTruth g = head->ground_truth(ms * kMs);
    EXPECT_EQ(g.target_jumps, ms >= 3500 ? 1u : 0u) << ms;
    if (!g.target_occluded) continue;
    ++occluded;
    if (first < 0) first = ms;
    last = ms;
  }
  // The bar (0.15 m at 0.5 m) hides the target from the left eye (0.1 m left of the centre line)
  // at azimuths of about -15 to 2 deg, from the right eye at -2 to 15 deg: one passage from 1.5 s
  // to 2.5 s. At 30 deg, where it stops, it hides the target at 8 deg from neither eye.
  EXPECT_NEAR(first, 1500, 60);
  EXPECT_NEAR(last, 2500, 60);
  EXPECT_EQ(last - first, (occluded - 1) * 10);  // one passage, no gaps
}

}  // namespace
}  // namespace fovea::hal::sim
