// The vision plug-ins and experiments as a user meets them on the command line: `fovea plugins`,
// `fovea check`, `fovea experiment ...`. Nothing here starts DDS.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "test_util.hpp"

namespace fovea {
namespace {

namespace fs = std::filesystem;

const std::string kData = FOVEA_OPENCV_DATA;

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

std::vector<double> numbers_of(const std::string& csv_line) {
  std::vector<double> out;
  std::stringstream s(csv_line);
  for (std::string field; std::getline(s, field, ',');) out.push_back(std::stod(field));
  return out;
}

TEST(VisionCli, PluginsPrintPortsAndParameterTables) {
  auto r = test::run_command(test::fovea_cli() + " plugins logpolar");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* line :
       {"stereo          fovea::msg::StereoImage           stereo pair, BGR8 or MONO8",
        "logpolar        fovea::msg::LogPolarStereoImage   cell means",
        "sectors               int     128         -       [4, 256]",
        "rho_min_px            double  0           px      [0, 4096]",
        "encoding              string  same        -       one of: same, mono8"}) {
    EXPECT_NE(r.output.find(line), std::string::npos) << line << "\n" << r.output;
  }
  r = test::run_command(test::fovea_cli() + " plugins disparity");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* line :
       {"logpolar        fovea::msg::LogPolarStereoImage   log-polar cell maps of both eyes",
        "disparity       fovea::msg::Disparity",
        "method                string  ncc         -       one of: ncc, ssd1, ssd3",
        "channels              int     60          -       [2, 512]",
        "min_disparity_px      double  -100        px      [-4096, 4096]",
        "eccentricity_sigma_px double  0           px      >= 0"}) {
    EXPECT_NE(r.output.find(line), std::string::npos) << line << "\n" << r.output;
  }
}

TEST(VisionCli, CheckReportsABadMethodAtItsLine) {
  const std::string file = test::graphs_dir() + "/broken/vision_params.xml";
  const auto r = test::run_command(test::fovea_cli() + " check " + file);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find(file + ":14: component 'disparity': parameter 'method' = 'sad' is not "
                                 "one of: ncc, ssd1, ssd3"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("4 errors in " + file + "; nothing was started"), std::string::npos)
      << r.output;
  // The valid pipeline passes.
  const auto ok = test::run_command(test::fovea_cli() + " check " + test::graphs_dir() +
                                    "/vision.xml --arg method=ssd3");
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
}

TEST(VisionCli, DisparitySweepWritesItsCsvAndPlot) {
  test::TempDir dir;
  const std::string out = dir.path() + "/sweep";
  const auto r = test::run_command(test::fovea_cli() + " experiment disparity-sweep --image " +
                                   kData + "/fruits.jpg --from -30 --to 30 --step 30 --size " +
                                   "320x240 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto lines = lines_of(out + "/sweep.csv");
  ASSERT_EQ(lines.size(), 4u) << r.output;
  EXPECT_EQ(lines[0], "true_px,ncc_px,ssd1_px,ssd3_px");
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const auto v = numbers_of(lines[i]);
    ASSERT_EQ(v.size(), 4u) << lines[i];
    EXPECT_EQ(v[0], -30.0 + 30.0 * static_cast<double>(i - 1));
    for (int k = 1; k < 4; ++k) EXPECT_NEAR(v[k], v[0], 1.0) << lines[i];
  }
  EXPECT_FALSE(cv::imread(out + "/sweep.png").empty());
}

TEST(VisionCli, DisparityTimingWritesItsCsvAndChart) {
  test::TempDir dir;
  const auto r =
      test::run_command(test::fovea_cli() + " experiment disparity-timing --image " + kData +
                        "/fruits.jpg --repeat 3 --size 320x240 --out " + dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto lines = lines_of(dir.path() + "/timing.csv");
  ASSERT_EQ(lines.size(), 4u) << r.output;
  EXPECT_EQ(lines[0], "method,repeat,total_s,per_estimate_us");
  EXPECT_EQ(lines[1].rfind("ncc,3,", 0), 0u) << lines[1];
  EXPECT_EQ(lines[2].rfind("ssd1,3,", 0), 0u) << lines[2];
  EXPECT_EQ(lines[3].rfind("ssd3,3,", 0), 0u) << lines[3];
  EXPECT_FALSE(cv::imread(dir.path() + "/timing.png").empty());
}

TEST(VisionCli, DisparityAtMatchesAloeGroundTruth) {
  // aloeGT.png: the left view's disparity in px at full size (0 = unknown). The points are
  // textured and their 15 x 15 neighbourhoods lie on one surface (GT varies by <= 1 px).
  const cv::Mat gt = cv::imread(kData + "/aloeGT.png", cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(gt.empty());
  struct Point {
    int x, y;
    const char* method;
  };
  for (const Point p : {Point{600, 500, "ncc"}, Point{400, 300, "ncc"}, Point{500, 800, "ncc"},
                        Point{300, 400, "ssd3"}}) {
    const std::string at = std::to_string(p.x) + "," + std::to_string(p.y);
    SCOPED_TRACE(at + " " + p.method);
    const auto r = test::run_command(test::fovea_cli() + " experiment disparity-at --left " +
                                     kData + "/aloeL.jpg --right " + kData + "/aloeR.jpg --at " +
                                     at + " --method " + p.method);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    // Exactly one JSON object (parse fails on anything around it).
    const auto j = nlohmann::json::parse(r.output);
    const double truth = gt.at<std::uint8_t>(p.y, p.x);
    ASSERT_GT(truth, 0);
    EXPECT_NEAR(j["disparity_px"].get<double>(), truth, 2.0) << r.output;
    EXPECT_GT(j["confidence"].get<double>(), 0.5) << r.output;
    EXPECT_EQ(j["method"], p.method);
  }
}

TEST(VisionCli, BadInputExitsTwoWithOneLineAndLeavesNoFiles) {
  test::TempDir dir;
  const std::string out = dir.path() + "/out";
  const std::string not_image = dir.write("not_image.jpg", "not an image");
  const std::string fruits = kData + "/fruits.jpg";
  const std::string sweep = " experiment disparity-sweep --out " + out + " ";
  const std::string at =
      " experiment disparity-at --left " + kData + "/aloeL.jpg --right " + kData + "/aloeR.jpg ";
  struct Case {
    std::string args, message;
  };
  const std::vector<Case> cases = {
      {sweep + "--image /no/such.jpg",
       "fovea experiment disparity-sweep: --image '/no/such.jpg': no such file"},
      {sweep + "--image " + not_image, "--image '" + not_image + "': not an image OpenCV can read"},
      {sweep + "--image " + fruits + " --size 640by480",
       "--size '640by480' is not WIDTHxHEIGHT, e.g. 640x480"},
      {sweep + "--image " + fruits + " --from 10 --to -10", "--from 10 is greater than --to -10"},
      {sweep + "--image " + fruits + " --step abc", "--step 'abc' is not a number"},
      {" experiment disparity-timing --out " + out + " --image " + fruits + " --repeat 0",
       "fovea experiment disparity-timing: --repeat '0' is out of range [1, 1000000]"},
      {at + "--at 10:20", "--at '10:20' is not X,Y in pixels, e.g. 320,240"},
      {at + "--at 5000,20", "--at '5000,20' is outside the 1282x1110 image"},
      {at + "--at 10,20 --method sad", "--method 'sad' is not one of ncc, ssd1, ssd3"},
  };
  for (const auto& c : cases) {
    const auto r = test::run_command(test::fovea_cli() + c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
  // A plot that cannot be written (a folder is in its way) takes the CSV written before it along.
  fs::create_directories(out + "/sweep.png");
  const auto r = test::run_command(test::fovea_cli() + sweep + "--image " + fruits +
                                   " --from 0 --to 0 --size 160x120");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--out '" + out + "': "), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out + "/sweep.csv"));
}

}  // namespace
}  // namespace fovea
