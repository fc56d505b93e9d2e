#pragma once
// Real and recorded stereo cameras through OpenCV's VideoCapture: V4L2 devices, GStreamer
// pipelines, FireWire/IIDC (where OpenCV was built with it), video files and image
// sequences. Two sources paired by timestamp, or one side-by-side source split in halves.
// grab() never throws: a lost source is reported in status() and reopened with backoff.

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "fovea/hal/stereo_camera.hpp"
#include "hal/calibration/calibration.hpp"

namespace fovea::hal::real {

struct CaptureSource {
  enum class Kind { v4l2, gstreamer, firewire, video_file, image_glob };
  Kind kind = Kind::v4l2;
  std::string location;  ///< device path, pipeline, file path or glob pattern
  int index = 0;         ///< device number for v4l2 / firewire when location is empty
};

/// Parses "v4l2:0", "v4l2:/dev/video0", "gst:<pipeline ending in appsink>", "firewire:0",
/// "file:<video>", "glob:<pattern, e.g. /data/left*.png>". Throws std::invalid_argument
/// naming the valid prefixes.
CaptureSource parse_capture_source(const std::string& uri);

struct CaptureCameraConfig {
  enum class Layout { pair, side_by_side };
  Layout layout = Layout::pair;
  CaptureSource left;
  CaptureSource right;  ///< unused for side_by_side
  int width_px = 0;     ///< per eye; 0 = take the source's size at construction
  int height_px = 0;
  double fps = 0.0;  ///< requested from devices; 0 = their default
  /// Device pairs: the two images of a pair may be at most this far apart; otherwise the
  /// older side is grabbed again (up to max_pair_attempts).
  std::int64_t max_pair_skew_ns = 10'000'000;
  int max_pair_attempts = 3;
  bool loop = true;                  ///< files: start again at the end
  std::int64_t frame_period_ns = 0;  ///< files: 0 = from the file's fps, else 1/30 s
  std::int64_t initial_backoff_ns = 100'000'000;
  std::int64_t max_backoff_ns = 5'000'000'000;
  std::string calibration_file;  ///< YAML from write_calibration; empty = none
  /// How frames are stamped. automatic: files by frame period, devices by the clock.
  /// frame_period: first grab's now_ns + n * period, so replays are deterministic.
  /// clock: `clock` read right after each grab (and pairs are checked for skew).
  enum class Stamps { automatic, clock, frame_period };
  Stamps stamps = Stamps::automatic;
  /// Clock for device frames (ns); default std::chrono::steady_clock.
  std::function<std::int64_t()> clock;
};

class CaptureStereoCamera final : public StereoCamera {
 public:
  /// Opens the sources. Throws std::invalid_argument for bad parameters, and
  /// std::runtime_error when the image size is not configured and the sources cannot be
  /// opened to learn it; with a configured size a missing source starts as lost instead.
  explicit CaptureStereoCamera(const CaptureCameraConfig& config);
  ~CaptureStereoCamera() override;

  const StereoCameraInfo& info() const noexcept override { return info_; }
  bool grab(std::int64_t now_ns, StereoFrame& frame) noexcept override;
  const CameraStatus& status() const noexcept override { return status_; }

  /// Pairs re-grabbed because their two images were too far apart.
  std::uint64_t skew_regrabs() const noexcept { return skew_regrabs_; }

  class Source;  // one VideoCapture or image sequence (internal)

 private:
  bool open_sources() noexcept;
  void lose(std::int64_t now_ns, const std::string& why) noexcept;
  bool read_pair(StereoFrame& frame) noexcept;
  void deliver(const cv::Mat& raw, bool left, cv::Mat& out) noexcept;

  CaptureCameraConfig config_;
  StereoCameraInfo info_;
  CameraStatus status_;
  std::unique_ptr<Source> left_;
  std::unique_ptr<Source> right_;
  std::optional<Undistorter> undistorter_;
  std::int64_t backoff_ns_ = 0;
  std::int64_t first_stamp_ns_ = -1;
  std::uint64_t skew_regrabs_ = 0;
  bool synthetic_stamps_ = false;
  cv::Mat raw_left_, raw_right_, converted_, resized_;
};

}  // namespace fovea::hal::real
