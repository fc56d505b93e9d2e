#include "hal/real/capture_stereo_camera.hpp"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/videoio/registry.hpp>
#include <stdexcept>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::real {
namespace {

bool is_file(CaptureSource::Kind kind) {
  return kind == CaptureSource::Kind::video_file || kind == CaptureSource::Kind::image_glob;
}

std::string describe(const CaptureSource& s) {
  switch (s.kind) {
    case CaptureSource::Kind::v4l2:
      return "v4l2:" + (s.location.empty() ? std::to_string(s.index) : s.location);
    case CaptureSource::Kind::gstreamer:
      return "gst:" + s.location;
    case CaptureSource::Kind::firewire:
      return "firewire:" + std::to_string(s.index);
    case CaptureSource::Kind::video_file:
      return "file:" + s.location;
    case CaptureSource::Kind::image_glob:
      return "glob:" + s.location;
  }
  return "?";
}

enum class Read { ok, end, error };

}  // namespace

CaptureSource parse_capture_source(const std::string& uri) {
  const auto colon = uri.find(':');
  const std::string prefix = uri.substr(0, colon);
  const std::string rest = colon == std::string::npos ? "" : uri.substr(colon + 1);
  CaptureSource s;
  auto number_or_path = [&](CaptureSource::Kind kind) {
    s.kind = kind;
    if (!rest.empty() && std::all_of(rest.begin(), rest.end(), ::isdigit)) {
      s.index = std::stoi(rest);
    } else {
      s.location = rest;
    }
  };
  if (prefix == "v4l2") {
    number_or_path(CaptureSource::Kind::v4l2);
  } else if (prefix == "firewire") {
    number_or_path(CaptureSource::Kind::firewire);
    if (!s.location.empty())
      throw std::invalid_argument("capture source '" + uri +
                                  "': firewire takes a camera number, e.g. firewire:0");
  } else if (prefix == "gst") {
    s.kind = CaptureSource::Kind::gstreamer;
    s.location = rest;
  } else if (prefix == "file") {
    s.kind = CaptureSource::Kind::video_file;
    s.location = rest;
  } else if (prefix == "glob") {
    s.kind = CaptureSource::Kind::image_glob;
    s.location = rest;
  } else {
    throw std::invalid_argument(
        "capture source '" + uri +
        "' has no valid prefix; valid prefixes: v4l2:, gst:, firewire:, file:, glob:");
  }
  if (colon == std::string::npos || (rest.empty() && s.kind != CaptureSource::Kind::v4l2))
    throw std::invalid_argument("capture source '" + uri +
                                "' names no device, pipeline or file after '" + prefix + ":'");
  return s;
}

class CaptureStereoCamera::Source {
 public:
  Source(CaptureSource spec, const CaptureCameraConfig& config, int width_px)
      : spec_(std::move(spec)), config_(config), width_px_(width_px) {}

  bool file() const { return is_file(spec_.kind); }
  const CaptureSource& spec() const { return spec_; }

  bool open(std::string& why) {
    close();
    if (spec_.kind == CaptureSource::Kind::image_glob) {
      try {
        cv::glob(spec_.location, files_, false);
      } catch (const cv::Exception&) {
        files_.clear();
      }
      std::sort(files_.begin(), files_.end());
      if (files_.empty()) {
        why = describe(spec_) + ": no file matches";
        return false;
      }
      next_ = 0;
      return true;
    }
    int api = cv::CAP_ANY;
    switch (spec_.kind) {
      case CaptureSource::Kind::v4l2:
        api = cv::CAP_V4L2;
        break;
      case CaptureSource::Kind::gstreamer:
        api = cv::CAP_GSTREAMER;
        break;
      case CaptureSource::Kind::firewire:
        api = cv::CAP_FIREWIRE;
        break;
      default:
        break;
    }
    if (api != cv::CAP_ANY &&
        !cv::videoio_registry::hasBackend(static_cast<cv::VideoCaptureAPIs>(api))) {
      why = describe(spec_) + ": this OpenCV build has no " +
            cv::videoio_registry::getBackendName(static_cast<cv::VideoCaptureAPIs>(api)) +
            " backend";
      return false;
    }
    std::error_code ignored;
    if (spec_.kind == CaptureSource::Kind::video_file &&
        !std::filesystem::is_regular_file(spec_.location, ignored)) {
      why = describe(spec_) + ": no such file";
      return false;
    }
    if (spec_.kind == CaptureSource::Kind::v4l2 && !spec_.location.empty() &&
        !std::filesystem::exists(spec_.location, ignored)) {
      why = describe(spec_) + ": no such device";
      return false;
    }
    try {
      const bool by_index = spec_.location.empty();
      const bool ok = by_index ? cap_.open(spec_.index, api) : cap_.open(spec_.location, api);
      if (ok && !file()) {
        if (width_px_ > 0) cap_.set(cv::CAP_PROP_FRAME_WIDTH, width_px_);
        if (config_.height_px > 0) cap_.set(cv::CAP_PROP_FRAME_HEIGHT, config_.height_px);
        if (config_.fps > 0.0) cap_.set(cv::CAP_PROP_FPS, config_.fps);
      }
    } catch (const cv::Exception& e) {
      why = describe(spec_) + ": " + e.what();
      return false;
    }
    if (!cap_.isOpened()) {
      why = describe(spec_) + ": cannot be opened";
      return false;
    }
    return true;
  }

  void close() {
    if (cap_.isOpened()) cap_.release();
  }

  /// Size of the frames, reading the first one if needed (construction only).
  cv::Size native_size() {
    if (spec_.kind == CaptureSource::Kind::image_glob)
      return files_.empty() ? cv::Size() : cv::imread(files_.front()).size();
    return {static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH)),
            static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT))};
  }

  double fps() const {
    return spec_.kind == CaptureSource::Kind::image_glob ? 0.0 : cap_.get(cv::CAP_PROP_FPS);
  }

  Read grab(std::string& why) {
    try {
      if (spec_.kind == CaptureSource::Kind::image_glob) {
        if (next_ >= files_.size()) {
          if (!config_.loop) return Read::end;
          next_ = 0;
        }
        image_ = cv::imread(files_[next_], cv::IMREAD_UNCHANGED);
        if (image_.empty()) {
          why = describe(spec_) + ": '" + files_[next_] + "' could not be read";
          return Read::error;
        }
        ++next_;
        return Read::ok;
      }
      if (cap_.grab()) return Read::ok;
      if (spec_.kind == CaptureSource::Kind::video_file) {
        if (!config_.loop) return Read::end;
        // Seeking back is not reliable across backends; reopening is.
        std::string ignored;
        if (open(ignored) && cap_.grab()) return Read::ok;
      }
      why = describe(spec_) + ": no frame";
    } catch (const cv::Exception& e) {
      why = describe(spec_) + ": " + e.what();
    }
    return Read::error;
  }

  bool retrieve(cv::Mat& out, std::string& why) {
    try {
      if (spec_.kind == CaptureSource::Kind::image_glob) {
        out = image_;
        return true;
      }
      if (cap_.retrieve(out) && !out.empty()) return true;
      why = describe(spec_) + ": frame could not be decoded";
    } catch (const cv::Exception& e) {
      why = describe(spec_) + ": " + e.what();
    }
    return false;
  }

 private:
  CaptureSource spec_;
  const CaptureCameraConfig& config_;
  int width_px_;
  cv::VideoCapture cap_;
  std::vector<std::string> files_;
  std::size_t next_ = 0;
  cv::Mat image_;
};

CaptureStereoCamera::CaptureStereoCamera(const CaptureCameraConfig& config) : config_(config) {
  const bool side_by_side = config.layout == CaptureCameraConfig::Layout::side_by_side;
  if (config.width_px != 0 || config.height_px != 0) {
    detail::require_in("width_px", config.width_px, 16, 8192);
    detail::require_in("height_px", config.height_px, 16, 8192);
  }
  detail::require_in<std::int64_t>("max_pair_skew_ns", config.max_pair_skew_ns, 0, 1'000'000'000);
  detail::require_in("max_pair_attempts", config.max_pair_attempts, 1, 100);
  detail::require_non_negative("frame_period_ns", config.frame_period_ns);
  detail::require_in<std::int64_t>("initial_backoff_ns", config.initial_backoff_ns, 1'000'000,
                                   60'000'000'000);
  detail::require_in<std::int64_t>("max_backoff_ns", config.max_backoff_ns,
                                   config.initial_backoff_ns, 600'000'000'000);
  if (!config_.clock) {
    config_.clock = [] {
      return std::chrono::duration_cast<std::chrono::nanoseconds>(
                 std::chrono::steady_clock::now().time_since_epoch())
          .count();
    };
  }
  synthetic_stamps_ =
      config.stamps == CaptureCameraConfig::Stamps::automatic
          ? is_file(config.left.kind) && (side_by_side || is_file(config.right.kind))
          : config.stamps == CaptureCameraConfig::Stamps::frame_period;

  cv::Size size(config.width_px, config.height_px);
  if (!config.calibration_file.empty()) {
    const StereoCalibration calibration = read_calibration(config.calibration_file);
    if (!size.empty() && size != calibration.image_size)
      detail::throw_out_of_range("width_px x height_px",
                                 std::to_string(size.width) + "x" + std::to_string(size.height),
                                 "(must match the calibration's image size)");
    size = calibration.image_size;
    undistorter_.emplace(calibration);
    info_.has_intrinsics = true;
    // Frames leave undistorted, so their model is the pinhole K with no distortion.
    info_.left = calibration.left_intrinsics();
    info_.right = calibration.right_intrinsics();
    info_.left.distortion = {};
    info_.right.distortion = {};
  }

  const int source_width = size.empty() ? 0 : (side_by_side ? 2 * size.width : size.width);
  left_ = std::make_unique<Source>(config.left, config_, source_width);
  if (!side_by_side) right_ = std::make_unique<Source>(config.right, config_, source_width);

  const bool opened = open_sources();
  if (size.empty()) {
    if (!opened)
      throw std::runtime_error("stereo camera: " + status_.message +
                               " (and width_px/height_px are not set)");
    size = left_->native_size();
    if (side_by_side) size.width /= 2;
    if (size.width < 16 || size.height < 16)
      throw std::runtime_error("stereo camera: " + describe(config.left) +
                               " reports no usable frame size");
  }
  info_.width_px = size.width;
  info_.height_px = size.height;
  info_.cv_type = CV_8UC3;
  info_.encoding = "bgr8";
  if (!info_.has_intrinsics) {
    info_.left.width_px = info_.right.width_px = size.width;
    info_.left.height_px = info_.right.height_px = size.height;
  }
  backoff_ns_ = config_.initial_backoff_ns;
  if (!opened) {
    status_.health = CameraHealth::lost;
    status_.next_retry_ns = 0;  // retry on the first grab
  }
}

CaptureStereoCamera::~CaptureStereoCamera() = default;

bool CaptureStereoCamera::open_sources() noexcept {
  try {
    std::string why;
    if (!left_->open(why) || (right_ && !right_->open(why))) {
      left_->close();
      if (right_) right_->close();
      status_.message = why;
      return false;
    }
  } catch (const std::exception& e) {
    status_.message = e.what();
    return false;
  }
  return true;
}

void CaptureStereoCamera::lose(std::int64_t now_ns, const std::string& why) noexcept {
  ++status_.failed_reads;
  status_.health = CameraHealth::lost;
  status_.message = why;
  left_->close();
  if (right_) right_->close();
  backoff_ns_ = config_.initial_backoff_ns;
  status_.next_retry_ns = now_ns + backoff_ns_;
}

void CaptureStereoCamera::deliver(const cv::Mat& raw, bool left, cv::Mat& out) noexcept {
  const cv::Mat* image = &raw;
  if (raw.type() != CV_8UC3) {
    const int channels = raw.channels();
    cv::Mat eight = raw;
    if (raw.depth() != CV_8U) {
      raw.convertTo(resized_, CV_8U, raw.depth() == CV_16U ? 1.0 / 256.0 : 1.0);
      eight = resized_;
    }
    if (channels == 1) {
      cv::cvtColor(eight, converted_, cv::COLOR_GRAY2BGR);
    } else if (channels == 4) {
      cv::cvtColor(eight, converted_, cv::COLOR_BGRA2BGR);
    } else {
      eight.copyTo(converted_);
    }
    image = &converted_;
  }
  const cv::Size size(info_.width_px, info_.height_px);
  if (image->size() != size) {
    // A device that refused the requested mode still feeds the declared size.
    cv::resize(*image, resized_, size, 0, 0, cv::INTER_AREA);
    image = &resized_;
  }
  if (!undistorter_ || !undistorter_->apply(left, *image, out)) image->copyTo(out);
}

bool CaptureStereoCamera::read_pair(StereoFrame& frame) noexcept {
  std::string why;
  try {
    if (!right_) {
      const Read r = left_->grab(why);
      if (r != Read::ok) {
        status_.message = r == Read::end ? "end of stream (loop is off)" : why;
        return false;
      }
      const std::int64_t t = config_.clock();
      if (!left_->retrieve(raw_left_, why)) {
        status_.message = why;
        return false;
      }
      const int half = raw_left_.cols / 2;
      deliver(raw_left_(cv::Rect(0, 0, half, raw_left_.rows)), true, frame.left);
      deliver(raw_left_(cv::Rect(half, 0, half, raw_left_.rows)), false, frame.right);
      frame.left_stamp_ns = frame.right_stamp_ns = t;
      return true;
    }
    // Grab both first, decode after: grab() is cheap, so the two exposures are as close
    // in time as the devices allow (OpenCV's recommended multi-camera pattern).
    Read rl = left_->grab(why);
    std::int64_t tl = config_.clock();
    Read rr = rl == Read::ok ? right_->grab(why) : rl;
    std::int64_t tr = config_.clock();
    for (int attempt = 1;
         !synthetic_stamps_ && rl == Read::ok && rr == Read::ok &&
         std::abs(tl - tr) > config_.max_pair_skew_ns && attempt < config_.max_pair_attempts;
         ++attempt) {
      ++skew_regrabs_;
      if (tl < tr) {
        rl = left_->grab(why);
        tl = config_.clock();
      } else {
        rr = right_->grab(why);
        tr = config_.clock();
      }
    }
    if (rl != Read::ok || rr != Read::ok) {
      status_.message = (rl == Read::end || rr == Read::end) ? "end of stream (loop is off)" : why;
      return false;
    }
    if (!left_->retrieve(raw_left_, why) || !right_->retrieve(raw_right_, why)) {
      status_.message = why;
      return false;
    }
    deliver(raw_left_, true, frame.left);
    deliver(raw_right_, false, frame.right);
    frame.left_stamp_ns = tl;
    frame.right_stamp_ns = tr;
    return true;
  } catch (const std::exception& e) {
    status_.message = e.what();
    return false;
  }
}

bool CaptureStereoCamera::grab(std::int64_t now_ns, StereoFrame& frame) noexcept {
  if (status_.health != CameraHealth::ok) {
    if (now_ns < status_.next_retry_ns) return false;
    ++status_.reopen_attempts;
    if (!open_sources()) {
      status_.health = CameraHealth::retrying;
      backoff_ns_ = std::min(2 * backoff_ns_, config_.max_backoff_ns);
      status_.next_retry_ns = now_ns + backoff_ns_;
      return false;
    }
    status_.health = CameraHealth::ok;
    status_.message.clear();
    status_.next_retry_ns = 0;
    backoff_ns_ = config_.initial_backoff_ns;
  }
  frame.allocate(info_);
  if (!read_pair(frame)) {
    const bool ended = status_.message.starts_with("end of stream");
    const std::string why = status_.message;
    lose(now_ns, why);
    if (ended) status_.next_retry_ns = std::numeric_limits<std::int64_t>::max();
    return false;
  }
  if (synthetic_stamps_) {
    if (first_stamp_ns_ < 0) first_stamp_ns_ = now_ns;
    std::int64_t period = config_.frame_period_ns;
    if (period == 0) {
      const double fps = left_->fps();
      period = fps > 0.0 && fps < 1000.0 ? static_cast<std::int64_t>(1e9 / fps) : 33'333'333;
    }
    frame.left_stamp_ns = frame.right_stamp_ns =
        first_stamp_ns_ + static_cast<std::int64_t>(status_.frames) * period;
  }
  frame.sequence = status_.frames++;
  return true;
}

}  // namespace fovea::hal::real
