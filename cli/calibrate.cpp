// fovea calibrate: stereo calibration from chessboard pairs (report section 5: the Sheeku head's
// radial distortion), written as OpenCV FileStorage YAML that real_head's `calibration` reads.
#include <glob.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "commands.hpp"
#include "hal/calibration/calibration.hpp"

namespace fovea::cli {
namespace {

// The files a shell-style pattern names, sorted (glob(3) sorts them).
std::vector<std::string> expand(const std::string& pattern) {
  glob_t g{};
  std::vector<std::string> files;
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0) {
    for (std::size_t i = 0; i < g.gl_pathc; ++i) files.emplace_back(g.gl_pathv[i]);
  }
  globfree(&g);
  return files;
}

}  // namespace

bool parse_board(const std::string& text, int& cols, int& rows) {
  char x = 0;
  char rest = 0;
  return std::sscanf(text.c_str(), "%d%c%d%c", &cols, &x, &rows, &rest) == 3 && (x == 'x' || x == 'X') &&
         cols >= 2 && rows >= 2;
}

int calibrate(const CalibrateArgs& a) {
  int cols = 0, rows = 0;
  if (!parse_board(a.board, cols, rows)) {
    std::cerr << "--board '" << a.board << "': expected COLSxROWS inner corners, each at least 2 (e.g. 9x6)\n";
    return 2;
  }
  if (!(a.square_m > 0) || a.square_m > 1) {
    std::cerr << "--square " << a.square_m << ": the square size is in metres, in (0, 1]\n";
    return 2;
  }
  const auto left = expand(a.left), right = expand(a.right);
  if (left.empty() || right.empty()) {
    std::cerr << (left.empty() ? "--left '" + a.left : "--right '" + a.right) << "': no files match\n";
    return 2;
  }
  if (left.size() != right.size()) {
    std::cerr << "--left matches " << left.size() << " files but --right matches " << right.size()
              << "; the pairs are matched in sorted order, so the counts must agree\n";
    return 2;
  }
  hal::StereoCalibration result;
  try {
    result = hal::stereo_calibrate(left, right, cols, rows, a.square_m);
  } catch (const std::exception& e) {
    std::cerr << "fovea calibrate: " << e.what() << "\n";
    return 1;
  }
  // Written next to the target and renamed, so a failed write never leaves half a file.
  // The temporary name keeps the extension: FileStorage picks the format from it.
  const std::filesystem::path out(a.out);
  const std::string tmp = (out.parent_path() / (".tmp-" + out.filename().string())).string();
  try {
    hal::write_calibration(tmp, result);
    std::filesystem::rename(tmp, a.out);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    std::cerr << "fovea calibrate: cannot write " << a.out << ": " << e.what() << "\n";
    return 1;
  }
  std::cout << "pairs used: " << result.pairs_used << " of " << left.size() << "\n"
            << "RMS reprojection error: " << result.rms_px << " px\n"
            << "focal lengths: left " << result.K1.at<double>(0, 0) << " px, right " << result.K2.at<double>(0, 0)
            << " px; baseline " << cv::norm(result.T) << " m\n"
            << "written: " << a.out << "\n";
  return 0;
}

}  // namespace fovea::cli
