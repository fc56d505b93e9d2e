#include "hal/real/capture_stereo_camera.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace fovea::hal::real {
namespace {

constexpr std::int64_t kMs = 1'000'000;
const std::string kData = FOVEA_OPENCV_DATA;

class TempDir {
 public:
  TempDir()
      : path_(std::filesystem::temp_directory_path() /
              ("fovea_cam_" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Frame i is a flat grey of level 30 i with a white bar: decoded values show the order.
std::string write_numbered_video(const TempDir& dir, const std::string& name, int frames,
                                 cv::Size size) {
  const std::string path = dir / name;
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, size);
  EXPECT_TRUE(writer.isOpened()) << path;
  for (int i = 0; i < frames; ++i)
    writer.write(cv::Mat(size, CV_8UC3, cv::Scalar::all(30 * i + 20)));
  return path;
}

double mean_grey(const cv::Mat& bgr) { return cv::mean(bgr)[0]; }

CaptureCameraConfig files(const std::string& left, const std::string& right) {
  CaptureCameraConfig c;
  c.left = parse_capture_source(left);
  c.right = parse_capture_source(right);
  return c;
}

TEST(ParseCaptureSource, KnownPrefixes) {
  EXPECT_EQ(parse_capture_source("v4l2:2").index, 2);
  EXPECT_EQ(parse_capture_source("v4l2:/dev/video1").location, "/dev/video1");
  EXPECT_EQ(parse_capture_source("gst:videotestsrc ! appsink").kind,
            CaptureSource::Kind::gstreamer);
  EXPECT_EQ(parse_capture_source("firewire:0").kind, CaptureSource::Kind::firewire);
  EXPECT_EQ(parse_capture_source("file:/a.avi").kind, CaptureSource::Kind::video_file);
  EXPECT_EQ(parse_capture_source("glob:/d/*.png").kind, CaptureSource::Kind::image_glob);
  try {
    parse_capture_source("usb:0");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("valid prefixes: v4l2:, gst:, firewire:, file:, glob:"),
              std::string::npos);
  }
  EXPECT_THROW(parse_capture_source("file:"), std::invalid_argument);
}

TEST(CaptureStereoCamera, ImageSequencesDecodeInOrderAndLoop) {
  CaptureStereoCamera camera(
      files("glob:" + kData + "/left0*.jpg", "glob:" + kData + "/right0*.jpg"));
  EXPECT_EQ(camera.info().width_px, 640);
  EXPECT_EQ(camera.info().height_px, 480);
  EXPECT_EQ(camera.info().cv_type, CV_8UC3);
  StereoFrame frame;
  std::int64_t previous = -1;
  for (int i = 0; i < 11; ++i) {  // nine pairs, then the loop starts again
    ASSERT_TRUE(camera.grab(i * 40 * kMs, frame)) << camera.status().message;
    const int n = i % 9 + 1;
    const cv::Mat expected = cv::imread(kData + "/right0" + std::to_string(n) + ".jpg");
    EXPECT_EQ(cv::norm(frame.right, expected, cv::NORM_INF), 0.0) << "pair " << i;
    EXPECT_GT(frame.left_stamp_ns, previous);
    EXPECT_EQ(frame.sequence, static_cast<std::uint64_t>(i));
    previous = frame.left_stamp_ns;
  }
  EXPECT_EQ(camera.status().health, CameraHealth::ok);
}

TEST(CaptureStereoCamera, VideoPairStampsByFramePeriodAndStopsWithoutLoop) {
  TempDir dir;
  const std::string a = write_numbered_video(dir, "a.avi", 5, {320, 240});
  CaptureCameraConfig c = files("file:" + a, "file:" + a);
  c.loop = false;
  CaptureStereoCamera camera(c);
  StereoFrame frame;
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(camera.grab(1000 * kMs, frame)) << camera.status().message;
    EXPECT_NEAR(mean_grey(frame.left), 30 * i + 20, 3.0);
    EXPECT_EQ(frame.left_stamp_ns, 1000 * kMs + i * 40 * kMs);  // 25 fps from the file
  }
  EXPECT_FALSE(camera.grab(2000 * kMs, frame));
  EXPECT_EQ(camera.status().health, CameraHealth::lost);
  EXPECT_NE(camera.status().message.find("end of stream"), std::string::npos);
  EXPECT_FALSE(camera.grab(100'000 * kMs, frame));
  EXPECT_EQ(camera.status().reopen_attempts, 0u);  // an ended file is not retried
}

TEST(CaptureStereoCamera, VideoLoops) {
  TempDir dir;
  const std::string a = write_numbered_video(dir, "a.avi", 3, {320, 240});
  CaptureStereoCamera camera(files("file:" + a, "file:" + a));
  StereoFrame frame;
  for (int i = 0; i < 7; ++i) {
    ASSERT_TRUE(camera.grab(i * kMs, frame)) << camera.status().message;
    EXPECT_NEAR(mean_grey(frame.right), 30 * (i % 3) + 20, 3.0) << i;
  }
}

TEST(CaptureStereoCamera, SideBySideIsSplitInHalves) {
  TempDir dir;
  const cv::Mat left = cv::imread(kData + "/left01.jpg");
  const cv::Mat right = cv::imread(kData + "/right01.jpg");
  cv::Mat both;
  cv::hconcat(left, right, both);
  cv::imwrite(dir / "sbs_0.png", both);
  CaptureCameraConfig c;
  c.layout = CaptureCameraConfig::Layout::side_by_side;
  c.left = parse_capture_source("glob:" + (dir / "sbs_*.png"));
  CaptureStereoCamera camera(c);
  EXPECT_EQ(camera.info().width_px, 640);
  StereoFrame frame;
  ASSERT_TRUE(camera.grab(0, frame));
  EXPECT_EQ(cv::norm(frame.left, left, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(frame.right, right, cv::NORM_INF), 0.0);
}

TEST(CaptureStereoCamera, MissingDeviceIsLostAndRetriedWithBackoff) {
  CaptureCameraConfig c;
  c.left = parse_capture_source("v4l2:/dev/video-fovea-none0");
  c.right = parse_capture_source("v4l2:/dev/video-fovea-none1");
  c.width_px = 640;
  c.height_px = 480;
  c.initial_backoff_ns = 100 * kMs;
  c.max_backoff_ns = 400 * kMs;
  CaptureStereoCamera camera(c);
  EXPECT_EQ(camera.status().health, CameraHealth::lost);
  StereoFrame frame;
  // Attempts at 0, then after 200, 400, 400 ms of backoff (doubling from 100, capped).
  std::vector<std::int64_t> attempts;
  for (std::int64_t t = 0; t <= 1200 * kMs; t += 10 * kMs) {
    const auto before = camera.status().reopen_attempts;
    EXPECT_FALSE(camera.grab(t, frame));
    if (camera.status().reopen_attempts != before) attempts.push_back(t / kMs);
  }
  EXPECT_EQ(attempts, (std::vector<std::int64_t>{0, 200, 600, 1000}));
  EXPECT_EQ(camera.status().health, CameraHealth::retrying);
  EXPECT_NE(camera.status().message.find("video-fovea-none0"), std::string::npos)
      << camera.status().message;
  // Without a size to declare, a camera that cannot open is a configuration error.
  c.width_px = c.height_px = 0;
  EXPECT_THROW(CaptureStereoCamera{c}, std::runtime_error);
}

TEST(CaptureStereoCamera, LostSequenceRecoversWhenFilesReturn) {
  TempDir dir;
  const cv::Mat image = cv::imread(kData + "/left01.jpg");
  for (const char* name : {"l_0.png", "r_0.png"}) cv::imwrite(dir / name, image);
  CaptureCameraConfig c = files("glob:" + (dir / "l_*.png"), "glob:" + (dir / "r_*.png"));
  c.initial_backoff_ns = 50 * kMs;
  CaptureStereoCamera camera(c);
  StereoFrame frame;
  ASSERT_TRUE(camera.grab(0, frame));
  std::filesystem::remove(dir / "l_0.png");
  EXPECT_FALSE(camera.grab(10 * kMs, frame));
  EXPECT_EQ(camera.status().health, CameraHealth::lost);
  EXPECT_FALSE(camera.grab(70 * kMs, frame));  // retry finds nothing
  EXPECT_EQ(camera.status().health, CameraHealth::retrying);
  cv::imwrite(dir / "l_0.png", image);
  bool recovered = false;
  for (std::int64_t t = 80 * kMs; t < 2000 * kMs && !recovered; t += 10 * kMs)
    recovered = camera.grab(t, frame);
  EXPECT_TRUE(recovered);
  EXPECT_EQ(camera.status().health, CameraHealth::ok);
  EXPECT_EQ(camera.status().failed_reads, 1u);
}

TEST(CaptureStereoCamera, PairsTooFarApartAreRegrabbed) {
  TempDir dir;
  const std::string a = write_numbered_video(dir, "a.avi", 10, {320, 240});
  // Stamped by a clock as devices are: the first left grab is 20 ms before the right one,
  // so the left side is grabbed again and the pair is 1 ms apart.
  std::vector<std::int64_t> clock_ms{0, 20, 21, 60, 61};
  std::size_t tick = 0;
  CaptureCameraConfig c = files("file:" + a, "file:" + a);
  c.stamps = CaptureCameraConfig::Stamps::clock;
  c.clock = [&] { return clock_ms[std::min(tick++, clock_ms.size() - 1)] * kMs; };
  c.max_pair_skew_ns = 5 * kMs;
  CaptureStereoCamera camera(c);
  StereoFrame frame;
  ASSERT_TRUE(camera.grab(0, frame));
  EXPECT_EQ(camera.skew_regrabs(), 1u);
  EXPECT_EQ(frame.left_stamp_ns, 21 * kMs);
  EXPECT_EQ(frame.right_stamp_ns, 20 * kMs);
  EXPECT_NEAR(mean_grey(frame.left), 50.0, 3.0);  // the left stream moved on one frame
  EXPECT_NEAR(mean_grey(frame.right), 20.0, 3.0);
  ASSERT_TRUE(camera.grab(1, frame));
  EXPECT_EQ(camera.skew_regrabs(), 1u);  // 60 and 61 ms: close enough
}

TEST(CaptureStereoCamera, CalibrationFileUndistortsFrames) {
  TempDir dir;
  StereoCalibration calibration;
  calibration.image_size = {640, 480};
  calibration.K1 = calibration.K2 = (cv::Mat_<double>(3, 3) << 534, 0, 320, 0, 534, 240, 0, 0, 1);
  calibration.D1 = calibration.D2 = (cv::Mat_<double>(1, 5) << -0.3, 0.1, 0, 0, 0);
  calibration.R = cv::Mat::eye(3, 3, CV_64F);
  calibration.T = (cv::Mat_<double>(3, 1) << -0.1, 0, 0);
  write_calibration(dir / "calib.yaml", calibration);
  CaptureCameraConfig c = files("glob:" + kData + "/left01.jpg", "glob:" + kData + "/right01.jpg");
  c.calibration_file = dir / "calib.yaml";
  CaptureStereoCamera camera(c);
  EXPECT_TRUE(camera.info().has_intrinsics);
  EXPECT_DOUBLE_EQ(camera.info().left.fx_px, 534.0);
  EXPECT_EQ(camera.info().left.distortion[0], 0.0);  // frames leave undistorted
  StereoFrame frame;
  ASSERT_TRUE(camera.grab(0, frame));
  cv::Mat expected;
  Undistorter(calibration).apply(true, cv::imread(kData + "/left01.jpg"), expected);
  EXPECT_EQ(cv::norm(frame.left, expected, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(frame.left, cv::imread(kData + "/left01.jpg"), cv::NORM_L1), 0.0);
}

TEST(CaptureStereoCamera, SteadyStateGrabReusesTheFrameBuffers) {
  CaptureStereoCamera camera(
      files("glob:" + kData + "/left0*.jpg", "glob:" + kData + "/right0*.jpg"));
  StereoFrame frame;
  ASSERT_TRUE(camera.grab(0, frame));
  const uchar* left = frame.left.data;
  const uchar* right = frame.right.data;
  for (int i = 1; i < 5; ++i) ASSERT_TRUE(camera.grab(i * kMs, frame));
  EXPECT_EQ(frame.left.data, left);
  EXPECT_EQ(frame.right.data, right);
}

}  // namespace
}  // namespace fovea::hal::real
