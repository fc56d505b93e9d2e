#include "hal/sim/sim_head.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace fovea::hal::sim
