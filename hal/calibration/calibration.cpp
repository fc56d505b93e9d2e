#include "hal/calibration/calibration.hpp"

#include <tinyxml2.h>
#include <cmath>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal {
namespace {

CameraIntrinsics intrinsics_of(const cv::Mat& k, const cv::Mat& d, cv::Size size) {
  CameraIntrinsics in;
  in.width_px = size.width;
  in.height_px = size.height;
  in.fx_px = k.at<double>(0, 0);
  in.fy_px = k.at<double>(1, 1);
  in.cx_px = k.at<double>(0, 2);
  in.cy_px = k.at<double>(1, 2);
  for (int i = 0; i < 5 && i < static_cast<int>(d.total()); ++i)
    in.distortion[static_cast<std::size_t>(i)] = d.at<double>(i);
  return in;
}

bool find_corners(const cv::Mat& grey, cv::Size board, std::vector<cv::Point2f>& corners) {
  if (!cv::findChessboardCorners(grey, board, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return false;
  cv::cornerSubPix(grey, corners, {11, 11}, {-1, -1},
                   {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01});
  return true;
}

cv::Mat read_grey(const std::string& file) {
  cv::Mat grey = cv::imread(file, cv::IMREAD_GRAYSCALE);
  if (grey.empty())
    throw std::invalid_argument("calibration image '" + file + "' could not be read");
  return grey;
}

}  // namespace

CameraIntrinsics StereoCalibration::left_intrinsics() const {
  return intrinsics_of(K1, D1, image_size);
}
CameraIntrinsics StereoCalibration::right_intrinsics() const {
  return intrinsics_of(K2, D2, image_size);
}

StereoCalibration stereo_calibrate(const std::vector<std::string>& left_files,
                                   const std::vector<std::string>& right_files, int board_cols,
                                   int board_rows, double square_m) {
  if (left_files.size() != right_files.size()) {
    std::ostringstream m;
    m << "parameter 'right_files' has " << right_files.size()
      << " entries; it must match left_files (" << left_files.size() << ")";
    throw std::invalid_argument(m.str());
  }
  detail::require_in("board_cols", board_cols, 2, 100);
  detail::require_in("board_rows", board_rows, 2, 100);
  detail::require_positive("square_m", square_m);

  const cv::Size board(board_cols, board_rows);
  std::vector<cv::Point3f> model;
  for (int r = 0; r < board_rows; ++r)
    for (int c = 0; c < board_cols; ++c)
      model.emplace_back(static_cast<float>(c * square_m), static_cast<float>(r * square_m), 0.0f);

  StereoCalibration result;
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> left_points, right_points;
  for (std::size_t i = 0; i < left_files.size(); ++i) {
    const cv::Mat left = read_grey(left_files[i]);
    const cv::Mat right = read_grey(right_files[i]);
    if (result.image_size.empty()) result.image_size = left.size();
    if (left.size() != result.image_size || right.size() != result.image_size)
      throw std::invalid_argument("calibration image '" + left_files[i] + "' or '" +
                                  right_files[i] + "' differs in size from the first image");
    std::vector<cv::Point2f> l, r;
    if (!find_corners(left, board, l) || !find_corners(right, board, r)) continue;
    object_points.push_back(model);
    left_points.push_back(std::move(l));
    right_points.push_back(std::move(r));
  }
  result.pairs_used = static_cast<int>(object_points.size());
  if (result.pairs_used < 3) {
    std::ostringstream m;
    m << "the " << board_cols << "x" << board_rows << " board was found in both images of only "
      << result.pairs_used << " of " << left_files.size() << " pairs; at least 3 are needed";
    throw std::invalid_argument(m.str());
  }

  // Each camera alone first: stereoCalibrate converges far better from good intrinsics.
  std::vector<cv::Mat> rvecs, tvecs;
  cv::calibrateCamera(object_points, left_points, result.image_size, result.K1, result.D1, rvecs,
                      tvecs);
  cv::calibrateCamera(object_points, right_points, result.image_size, result.K2, result.D2, rvecs,
                      tvecs);
  cv::Mat essential, fundamental;
  result.rms_px = cv::stereoCalibrate(
      object_points, left_points, right_points, result.K1, result.D1, result.K2, result.D2,
      result.image_size, result.R, result.T, essential, fundamental, cv::CALIB_USE_INTRINSIC_GUESS,
      {cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-6});
  return result;
}

void write_calibration(const std::string& path, const StereoCalibration& c) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened())
    throw std::runtime_error(path + ": cannot open the calibration file for writing");
  fs << "image_width" << c.image_size.width << "image_height" << c.image_size.height;
  fs << "K1" << c.K1 << "D1" << c.D1 << "K2" << c.K2 << "D2" << c.D2;
  fs << "R" << c.R << "T" << c.T << "rms" << c.rms_px << "pairs_used" << c.pairs_used;
}

namespace {

StereoCalibration read_calibration_storage(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open the calibration file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Debian's OpenCV 4.6 XML parser dereferences NULL on NUL bytes inside the text (found by
  // calibration_fuzz: a segfault); a calibration file is text, so they are refused before OpenCV
  // sees them, and OpenCV parses the text read here.
  if (const auto nul = text.find('\0'); nul != std::string::npos) {
    throw std::runtime_error(path + ": not a text file (a NUL byte at offset " +
                             std::to_string(nul) + ")");
  }
  // The same parser crashes on XML that is not well formed (calibration_fuzz: an unterminated
  // "<?xml" inside an element's text, a NULL read). XML (OpenCV writes it for a name ending .xml)
  // is checked by tinyxml2 first, which reports where it breaks; YAML goes to OpenCV as it is.
  if (const auto first = text.find_first_not_of(" \t\r\n"); first != std::string::npos &&
                                                               text[first] == '<') {
    tinyxml2::XMLDocument doc;
    if (doc.Parse(text.data(), text.size()) != tinyxml2::XML_SUCCESS) {
      throw std::runtime_error(path + ": not well-formed XML at line " +
                               std::to_string(doc.ErrorLineNum()) + " (" + doc.ErrorName() + ")");
    }
  }
  cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  if (!fs.isOpened()) throw std::runtime_error(path + ": not a calibration file OpenCV can read");
  StereoCalibration c;
  auto matrix = [&](const char* key, int rows, int cols) {
    auto not_a_matrix = [&] {
      std::ostringstream msg;
      msg << path << ": key '" << key << "' is missing or not a " << rows << "x" << cols
          << " matrix";
      return std::runtime_error(msg.str());
    };
    // OpenCV allocates what the header's rows and cols say before it reads the data: check them
    // first (calibration_fuzz: <cols>(</cols> asked for gigabytes and timed out zeroing them).
    const cv::FileNode node = fs[key];
    if (node.isMap()) {
      const cv::FileNode r = node["rows"], c = node["cols"];
      if (!r.isInt() || !c.isInt() || static_cast<int>(r) < 1 || static_cast<int>(c) < 1 ||
          static_cast<long long>(static_cast<int>(r)) * static_cast<int>(c) > rows * cols) {
        throw not_a_matrix();
      }
    }
    cv::Mat m;
    node >> m;
    if (m.empty() || m.channels() != 1 || m.rows * m.cols != rows * cols) throw not_a_matrix();
    m.convertTo(m, CV_64F);
    if (!cv::checkRange(m)) {
      throw std::runtime_error(path + ": key '" + key + "' holds a value that is not a finite number");
    }
    return m.reshape(1, rows);
  };
  c.K1 = matrix("K1", 3, 3);
  c.D1 = matrix("D1", 1, 5);
  c.K2 = matrix("K2", 3, 3);
  c.D2 = matrix("D2", 1, 5);
  c.R = matrix("R", 3, 3);
  c.T = matrix("T", 3, 1);
  if (fs["rms"].empty() || fs["image_width"].empty() || fs["image_height"].empty())
    throw std::runtime_error(path + ": keys 'rms', 'image_width' and 'image_height' are required");
  fs["rms"] >> c.rms_px;
  fs["image_width"] >> c.image_size.width;
  fs["image_height"] >> c.image_size.height;
  if (!fs["pairs_used"].empty()) fs["pairs_used"] >> c.pairs_used;
  if (c.image_size.width <= 0 || c.image_size.height <= 0)
    throw std::runtime_error(path + ": image_width and image_height must be positive");
  if (!std::isfinite(c.rms_px) || c.rms_px < 0)
    throw std::runtime_error(path + ": rms must be a finite number >= 0");
  return c;
}

}  // namespace

StereoCalibration read_calibration(const std::string& path) {
  // OpenCV reports a file it cannot parse (empty, truncated, not YAML/XML/JSON) and a node of the
  // wrong kind with cv::Exception, and its YAML parser let std::length_error out on a mangled
  // matrix (calibration_fuzz); the contract here is std::runtime_error naming the file.
  try {
    return read_calibration_storage(path);
  } catch (const std::runtime_error& e) {
    if (std::string_view(e.what()).rfind(path + ": ", 0) == 0) throw;  // this reader's own
    throw std::runtime_error(path + ": not a calibration file OpenCV can read (" + e.what() + ")");
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": not a calibration file OpenCV can read (" + e.err + ")");
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": not a calibration file OpenCV can read (" + e.what() + ")");
  }
}

Undistorter::Undistorter(const StereoCalibration& c) : size_(c.image_size) {
  if (size_.empty()) detail::throw_out_of_range("image_size", "empty", "(width, height > 0)");
  const cv::Mat k[2] = {c.K1, c.K2};
  const cv::Mat d[2] = {c.D1, c.D2};
  for (int i = 0; i < 2; ++i)
    cv::initUndistortRectifyMap(k[i], d[i], cv::Mat(), k[i], size_, CV_16SC2, map1_[i], map2_[i]);
}

bool Undistorter::apply(bool left, const cv::Mat& in, cv::Mat& out) const noexcept {
  if (in.size() != size_ || in.data == out.data) return false;
  const std::size_t i = left ? 0 : 1;
  try {
    cv::remap(in, out, map1_[i], map2_[i], cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  } catch (const cv::Exception&) {
    return false;  // an unsupported pixel type; the caller reports it
  }
  return true;
}

}  // namespace fovea::hal
