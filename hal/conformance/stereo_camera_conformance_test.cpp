// Every StereoCamera that can run on this machine is held to the same contract.

#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <opencv2/core.hpp>

#include "fovea/hal/stereo_camera.hpp"
#include "hal/real/capture_stereo_camera.hpp"
#include "hal/sim/sim_head.hpp"

namespace fovea::hal {
namespace {

constexpr std::int64_t kMs = 1'000'000;
const std::string kData = FOVEA_OPENCV_DATA;

// Owns whatever a camera needs (a simulated head, say) besides the camera.
struct CameraRig {
  virtual ~CameraRig() = default;
  virtual StereoCamera& camera() = 0;
  virtual void advance_to(std::int64_t) {}
};

struct SimRig final : CameraRig {
  explicit SimRig(sim::SimCameraConfig camera_config) {
    sim::SimHeadConfig c;
    c.scenario_path = std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/pursuit.xml";
    c.camera = camera_config;
    head = std::make_unique<sim::SimHead>(c);
  }
  StereoCamera& camera() override { return head->camera(); }
  void advance_to(std::int64_t t) override { head->motors().update(t); }
  std::unique_ptr<sim::SimHead> head;
};

struct CaptureRig final : CameraRig {
  explicit CaptureRig(const real::CaptureCameraConfig& c) : capture(c) {}
  StereoCamera& camera() override { return capture; }
  real::CaptureStereoCamera capture;
};

struct CameraCase {
  std::string name;
  std::function<std::unique_ptr<CameraRig>()> make;
};

real::CaptureCameraConfig capture_config(const std::string& left, const std::string& right) {
  real::CaptureCameraConfig c;
  c.left = real::parse_capture_source(left);
  c.right = real::parse_capture_source(right);
  return c;
}

void PrintTo(const CameraCase& c, std::ostream* os) { *os << c.name; }

std::vector<CameraCase> cameras() {
  return {
      {"sim", [] { return std::make_unique<SimRig>(sim::SimCameraConfig{}); }},
      {"sim_noise_blur_distortion",
       [] {
         sim::SimCameraConfig c;
         c.left.width_px = c.right.width_px = 320;
         c.left.height_px = c.right.height_px = 240;
         c.left.cx_px = c.right.cx_px = 159.5;
         c.left.cy_px = c.right.cy_px = 119.5;
         c.left.fx_px = c.right.fx_px = c.left.fy_px = c.right.fy_px = 267.0;
         c.left.distortion = c.right.distortion = {-0.2, 0.05, 0.0, 0.0, 0.0};
         c.effects = {.blur_sigma_px = 1.0, .noise_sigma = 4.0};
         c.seed = 11;
         return std::make_unique<SimRig>(c);
       }},
      {"file_image_sequences",
       [] {
         return std::make_unique<CaptureRig>(
             capture_config("glob:" + kData + "/left*.jpg", "glob:" + kData + "/right*.jpg"));
       }},
      {"file_videos",
       [] {
         return std::make_unique<CaptureRig>(
             capture_config("file:" + kData + "/vtest.avi", "file:" + kData + "/vtest.avi"));
       }},
  };
}

class StereoCameraConformance : public testing::TestWithParam<CameraCase> {
 protected:
  void SetUp() override { rig_ = GetParam().make(); }
  StereoCamera& camera() { return rig_->camera(); }
  bool grab(std::int64_t t, StereoFrame& frame) {
    rig_->advance_to(t);
    return camera().grab(t, frame);
  }
  std::unique_ptr<CameraRig> rig_;
};

TEST_P(StereoCameraConformance, GrabDeliversTheDeclaredSizeAndEncoding) {
  const StereoCameraInfo info = camera().info();
  EXPECT_GE(info.width_px, 16);
  EXPECT_GE(info.height_px, 16);
  EXPECT_EQ(info.cv_type, CV_8UC3);
  EXPECT_EQ(info.encoding, "bgr8");
  StereoFrame frame;
  ASSERT_TRUE(grab(33 * kMs, frame)) << camera().status().message;
  for (const cv::Mat* image : {&frame.left, &frame.right}) {
    EXPECT_EQ(image->cols, info.width_px);
    EXPECT_EQ(image->rows, info.height_px);
    EXPECT_EQ(image->type(), info.cv_type);
    cv::Scalar mean, stddev;
    cv::meanStdDev(*image, mean, stddev);
    EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 10.0) << "a blank image";
  }
  if (info.has_intrinsics) {
    EXPECT_EQ(info.left.width_px, info.width_px);
    EXPECT_EQ(info.right.height_px, info.height_px);
    EXPECT_GT(info.left.fx_px, 0.0);
  }
}

TEST_P(StereoCameraConformance, TimestampsIncreaseAndPairsAreSynchronised) {
  StereoFrame frame;
  std::int64_t previous = std::numeric_limits<std::int64_t>::min();
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(grab((i + 1) * 33 * kMs, frame)) << camera().status().message;
    EXPECT_GT(frame.left_stamp_ns, previous);
    EXPECT_LE(std::abs(frame.left_stamp_ns - frame.right_stamp_ns), 10 * kMs);
    EXPECT_EQ(frame.sequence, static_cast<std::uint64_t>(i));
    previous = frame.left_stamp_ns;
  }
  EXPECT_EQ(camera().status().health, CameraHealth::ok);
  EXPECT_EQ(camera().status().frames, 8u);
}

TEST_P(StereoCameraConformance, SteadyStateWritesIntoTheCallersBuffers) {
  StereoFrame frame;
  ASSERT_TRUE(grab(33 * kMs, frame));
  const uchar* left = frame.left.data;
  const uchar* right = frame.right.data;
  for (int i = 2; i < 6; ++i) ASSERT_TRUE(grab(i * 33 * kMs, frame));
  EXPECT_EQ(frame.left.data, left);
  EXPECT_EQ(frame.right.data, right);
}

TEST_P(StereoCameraConformance, WrongSizedBuffersAreReplaced) {
  StereoFrame frame;
  frame.left.create(10, 10, CV_8UC1);
  frame.right.create(10, 10, CV_8UC1);
  ASSERT_TRUE(grab(33 * kMs, frame));
  EXPECT_EQ(frame.left.size(), cv::Size(camera().info().width_px, camera().info().height_px));
  EXPECT_EQ(frame.right.type(), CV_8UC3);
}

TEST_P(StereoCameraConformance, ConsecutiveFramesChange) {
  StereoFrame frame;
  ASSERT_TRUE(grab(33 * kMs, frame));
  const cv::Mat first = frame.left.clone();
  for (int i = 2; i < 5; ++i) ASSERT_TRUE(grab(i * 200 * kMs, frame));
  EXPECT_GT(cv::norm(first, frame.left, cv::NORM_L1), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Hal, StereoCameraConformance, testing::ValuesIn(cameras()),
                         [](const testing::TestParamInfo<CameraCase>& info) {
                           return info.param.name;
                         });

}  // namespace
}  // namespace fovea::hal
