#include "hal/calibration/calibration.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/eye_renderer.hpp"
#include "hal/sim/scenario.hpp"

namespace fovea::hal {
namespace {

std::vector<std::string> chessboard_files(const char* side) {
  std::vector<std::string> files;
  for (int i : {1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14}) {
    char name[32];
    std::snprintf(name, sizeof name, "/%s%02d.jpg", side, i);
    files.push_back(std::string(FOVEA_OPENCV_DATA) + name);
  }
  return files;
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("fovea_hal_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

const StereoCalibration& opencv_doc_calibration() {
  static const StereoCalibration c =
      stereo_calibrate(chessboard_files("left"), chessboard_files("right"), 9, 6, 0.025);
  return c;
}

TEST(StereoCalibrate, OpenCvDocChessboardPairs) {
  const StereoCalibration& c = opencv_doc_calibration();
  std::printf("rms %.4f px, pairs %d, f1 %.1f %.1f, f2 %.1f %.1f, |T| %.4f m\n", c.rms_px,
              c.pairs_used, c.K1.at<double>(0, 0), c.K1.at<double>(1, 1), c.K2.at<double>(0, 0),
              c.K2.at<double>(1, 1), cv::norm(c.T));
  EXPECT_EQ(c.image_size, cv::Size(640, 480));
  EXPECT_GE(c.pairs_used, 10);
  EXPECT_LT(c.rms_px, 1.0);
  for (const cv::Mat* k : {&c.K1, &c.K2}) {
    EXPECT_NEAR(k->at<double>(0, 0), 534.0, 20.0);
    EXPECT_NEAR(k->at<double>(1, 1), 534.0, 20.0);
  }
  // A side-by-side rig: the right camera sits along -x of the left one.
  EXPECT_GT(std::abs(c.T.at<double>(0)), 3.0 * std::abs(c.T.at<double>(1)));
  EXPECT_NEAR(cv::determinant(c.R), 1.0, 1e-9);
}

TEST(StereoCalibrate, YamlRoundTrip) {
  const StereoCalibration& c = opencv_doc_calibration();
  const std::string path = temp_path("calib.yaml");
  write_calibration(path, c);
  std::ifstream text(path);
  const std::string yaml((std::istreambuf_iterator<char>(text)), {});
  for (const char* key : {"K1:", "D1:", "K2:", "D2:", "R:", "T:", "rms:", "image_width:"})
    EXPECT_NE(yaml.find(key), std::string::npos) << key;
  const StereoCalibration back = read_calibration(path);
  std::filesystem::remove(path);
  EXPECT_EQ(cv::norm(back.K1, c.K1, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(back.D2, c.D2, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(back.T, c.T, cv::NORM_INF), 0.0);
  EXPECT_DOUBLE_EQ(back.rms_px, c.rms_px);
  EXPECT_EQ(back.image_size, c.image_size);
  EXPECT_NEAR(back.left_intrinsics().fx_px, c.K1.at<double>(0, 0), 0.0);
}

TEST(StereoCalibrate, ReadNamesTheMissingKey) {
  const std::string path = temp_path("broken.yaml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "K1" << cv::Mat::eye(3, 3, CV_64F);
  }
  try {
    read_calibration(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'D1' is missing"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
  EXPECT_THROW(read_calibration("/nonexistent/calib.yaml"), std::runtime_error);
}

// Found by tests/fuzz/calibration_fuzz: OpenCV's own cv::Exception escaped for a file it cannot
// parse, and non-finite numbers were accepted.
TEST(StereoCalibrate, ReadRejectsUnparsableFilesAndNonFiniteValuesNamingTheFile) {
  const std::string path = temp_path("unparsable.yaml");
  for (const char* text : {"", "%YAML:1.0\n---\nK1: [1, 2\n", "<?xml version=\"1.0\"?>\n<opencv_storage><K1>"}) {
    std::ofstream(path) << text;
    try {
      read_calibration(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path + ": "), std::string::npos) << e.what();
    }
  }
  StereoCalibration c = opencv_doc_calibration();
  c.K1 = c.K1.clone();  // a cv::Mat copy shares its data: the NaN would go into the shared one
  c.K1.at<double>(0, 2) = std::numeric_limits<double>::quiet_NaN();
  write_calibration(path, c);
  try {
    read_calibration(path);
    ADD_FAILURE() << "accepted a NaN in K1";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": key 'K1' holds a value that is not a finite number"),
              std::string::npos)
        << e.what();
  }
  c = opencv_doc_calibration();
  c.rms_px = std::numeric_limits<double>::infinity();
  write_calibration(path, c);
  EXPECT_THROW(read_calibration(path), std::runtime_error);
  std::filesystem::remove(path);
}

// Found by tests/fuzz/calibration_fuzz (a fresh clone's bounded run, session 13): OpenCV 4.6's
// YAML parser threw std::length_error (basic_string::_M_create), which is no cv::Exception, out of
// cv::FileStorage's constructor on a mangled matrix ("   :csol 3", "T: !!e-03 ]").
TEST(StereoCalibrate, ReadTurnsEveryParserFailureIntoAnErrorNamingTheFile) {
  const std::string path = std::string(FOVEA_SOURCE_DIR) +
                           "/tests/fuzz/regressions/calibration_fuzz/yaml_tag_length_error.yaml";
  try {
    read_calibration(path);
    ADD_FAILURE() << "accepted " << path;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": not a calibration file OpenCV can read"),
              std::string::npos)
        << e.what();
  }
}

// Found by tests/fuzz/calibration_fuzz (a timeout): OpenCV allocated and zeroed what a matrix
// header asked for before reading its data.
TEST(StereoCalibrate, ReadChecksMatrixHeadersBeforeOpenCvAllocates) {
  const std::string path = temp_path("header.yaml");
  const auto with_k1 = [](const std::string& rows, const std::string& cols, const std::string& dt,
                          const std::string& data) {
    return "%YAML:1.0\n---\nK1: !!opencv-matrix\n   rows: " + rows + "\n   cols: " + cols +
           "\n   dt: " + dt + "\n   data: [ " + data + " ]\n";
  };
  for (const std::string& text :
       {with_k1("1", "\"(\"", "d", "1"), with_k1("3", "100000000", "d", "1"),
        with_k1("1", "3", "\"3d\"", "1, 0, 0, 0, 1, 0, 0, 0, 1"), with_k1("-3", "-3", "d", "1")}) {
    std::ofstream(path) << text;
    try {
      read_calibration(path);
      ADD_FAILURE() << "accepted:\n" << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path + ": key 'K1' is missing or not a 3x3 matrix"),
                std::string::npos)
          << e.what() << "\n" << text;
    }
  }
  std::filesystem::remove(path);
}

// Found by tests/fuzz/calibration_fuzz: OpenCV 4.6's XML parser segfaulted on NUL bytes.
TEST(StereoCalibrate, ReadRefusesNulBytesBeforeOpenCvParses) {
  const std::string path = temp_path("nul.xml");
  std::ofstream(path, std::ios::binary) << std::string("<?xml version=\0\0\0\"1.0\"?>\n<opencv_s\x01\0\0\0", 31);
  try {
    read_calibration(path);
    ADD_FAILURE() << "accepted a file with NUL bytes";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": not a text file (a NUL byte at offset 14)"),
              std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

// Found by tests/fuzz/calibration_fuzz: OpenCV 4.6's XML parser read NULL on an unterminated
// "<?xml" inside an element. XML is checked by tinyxml2 first, which names the line; a
// well-formed XML calibration (OpenCV writes one for a name ending .xml) is still read.
TEST(StereoCalibrate, ReadRefusesMalformedXmlBeforeOpenCvParsesAndReadsWellFormedXml) {
  const std::string path = temp_path("broken.xml");
  std::ofstream(path) << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
                         "<K1 type_id=\"opencv-matrix\"><?xml version=\n";
  try {
    read_calibration(path);
    ADD_FAILURE() << "accepted malformed XML";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not well-formed XML at line 4"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
  // The same calibration written as XML by OpenCV reads as the YAML one does.
  const StereoCalibration& c = opencv_doc_calibration();
  const std::string xml = temp_path("good.xml");
  write_calibration(xml, c);
  const StereoCalibration back = read_calibration(xml);
  EXPECT_EQ(back.image_size, c.image_size);
  EXPECT_LT(cv::norm(back.K1, c.K1), 1e-9);
  std::filesystem::remove(xml);
}

TEST(StereoCalibrate, RejectsBadInput) {
  EXPECT_THROW(stereo_calibrate({"a.jpg"}, {}, 9, 6, 0.025), std::invalid_argument);
  EXPECT_THROW(stereo_calibrate({}, {}, 1, 6, 0.025), std::invalid_argument);
  // The board is not 7x7, so no pair is usable.
  EXPECT_THROW(stereo_calibrate(chessboard_files("left"), chessboard_files("right"), 7, 7, 0.025),
               std::invalid_argument);
}

// Largest distance of a corner from the straight line fitted through its board row.
double row_curvature_px(const cv::Mat& image, int cols, int rows) {
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(grey, {cols, rows}, corners)) return 1e9;
  cv::cornerSubPix(grey, corners, {5, 5}, {-1, -1},
                   {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 0.001});
  double worst = 0.0;
  for (int r = 0; r < rows; ++r) {
    std::vector<cv::Point2f> row(corners.begin() + r * cols, corners.begin() + (r + 1) * cols);
    cv::Vec4f line;
    cv::fitLine(row, line, cv::DIST_L2, 0, 0.01, 0.01);
    for (const cv::Point2f& p : row)
      worst = std::max(worst, static_cast<double>(
                                  std::abs((p.x - line[2]) * line[1] - (p.y - line[3]) * line[0])));
  }
  return worst;
}

TEST(Undistorter, StraightensASyntheticallyDistortedGrid) {
  constexpr int kCols = 11, kRows = 8;
  CameraIntrinsics k;
  k.distortion = {-0.3, 0.1, 0.0, 0.0, 0.0};
  const sim::TexturePyramid board =
      sim::TexturePyramid::build(sim::make_checkerboard(kCols, kRows, 40));
  sim::TexturedPlane plane{&board,
                           Eigen::Vector3d(0, 0, 0.75),
                           Eigen::Vector3d::UnitX(),
                           -Eigen::Vector3d::UnitY(),
                           1.0,
                           1.0 * board.levels[0].rows / board.levels[0].cols};
  cv::Mat distorted;
  sim::EyeRenderer(k, {}, 1).render(std::span(&plane, 1), Eigen::Isometry3d::Identity(), distorted);

  StereoCalibration c;
  c.image_size = {k.width_px, k.height_px};
  c.K1 = c.K2 = cv::Mat(k.camera_matrix()).clone();
  c.D1 = c.D2 = cv::Mat(1, 5, CV_64F, k.distortion.data()).clone();
  const Undistorter undistorter(c);
  cv::Mat straight;
  ASSERT_TRUE(undistorter.apply(true, distorted, straight));
  const double before = row_curvature_px(distorted, kCols, kRows);
  const double after = row_curvature_px(straight, kCols, kRows);
  std::printf("row curvature: distorted %.3f px, undistorted %.3f px\n", before, after);
  EXPECT_GT(before, 3.0);
  EXPECT_LT(after, 0.3);
  // Steady state reuses the output buffer.
  const uchar* data = straight.data;
  ASSERT_TRUE(undistorter.apply(false, distorted, straight));
  EXPECT_EQ(straight.data, data);
  EXPECT_FALSE(undistorter.apply(true, distorted(cv::Rect(0, 0, 320, 240)), straight));
}

}  // namespace
}  // namespace fovea::hal
