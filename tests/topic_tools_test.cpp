// fovea topics / echo / hz / view / status: the real `fovea` binary against running graphs, through
// real DDS. Domains 205-209.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "plugins/pattern.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

using Graph = test::FoveaProcess;  // `fovea` in its own process, stopped with SIGINT

std::string cli() { return test::fovea_cli(); }
std::string pipeline(const std::string& args = "") {
  return test::graphs_dir() + "/pipeline.xml" + args;
}

std::vector<nlohmann::json> json_lines(const std::string& text) {
  std::vector<nlohmann::json> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '{') out.push_back(nlohmann::json::parse(line));
  }
  return out;
}

TEST(TopicTools, TopicsListsEveryTopicWithItsTypeAndWhoPublishesAndSubscribes) {
  Graph graph({"run", pipeline(), "--domain", "205", "--for", "60"});
  const auto r = test::run_command(cli() + " topics --domain 205 --json --for 4");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto topics = nlohmann::json::parse(r.output);
  const nlohmann::json* stereo = nullptr;
  for (const auto& t : topics) {
    if (t["name"] == "fovea/test/stereo") stereo = &t;
  }
  ASSERT_NE(stereo, nullptr) << r.output;
  EXPECT_EQ((*stereo)["type"], "fovea::msg::StereoImage");
  EXPECT_TRUE((*stereo)["described"].get<bool>());
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  ASSERT_EQ((*stereo)["writers"].size(), 1u) << r.output;
  ASSERT_EQ((*stereo)["readers"].size(), 1u) << r.output;
  EXPECT_EQ((*stereo)["writers"][0]["component"], "camera");
  EXPECT_EQ((*stereo)["writers"][0]["process"], "fovea/pipeline");
  EXPECT_EQ((*stereo)["writers"][0]["host"], host);
  EXPECT_EQ((*stereo)["readers"][0]["component"], "sink");
  // The text form names them too.
  const auto text = test::run_command(cli() + " topics --domain 205 --for 3");
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_NE(text.output.find("fovea/test/stereo  [fovea::msg::StereoImage]"), std::string::npos)
      << text.output;
  EXPECT_NE(text.output.find("  pub  " + std::string(host) + "  fovea/pipeline  camera"),
            std::string::npos)
      << text.output;
  EXPECT_NE(text.output.find("  sub  " + std::string(host) + "  fovea/pipeline  sink"),
            std::string::npos)
      << text.output;
}

TEST(TopicTools, EchoPrintsOneJsonLinePerSampleWithImagesSummarised) {
  Graph graph({"run", pipeline(), "--process", "cam", "--domain", "206", "--for", "60"});
  const auto r =
      test::run_command(cli() + " echo fovea/test/stereo --domain 206 --count 3 --wait 20");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto lines = json_lines(r.output);
  ASSERT_EQ(lines.size(), 3u) << r.output;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& s = lines[i];
    EXPECT_EQ(s["width"], 640);
    EXPECT_EQ(s["height"], 480);
    EXPECT_EQ(s["left"]["size"], 921600);
    // The pattern's mean over the rows of frame `seq` (every row one byte value).
    const std::uint64_t seq = s["hdr"]["seq"].get<std::uint64_t>();
    double sum = 0;
    for (std::size_t row = 0; row < 480; ++row) sum += test::pattern_byte(seq, row, false);
    EXPECT_NEAR(s["left"]["mean"].get<double>(), sum / 480, 1e-9);
    if (i > 0) {
      EXPECT_GT(seq, lines[i - 1]["hdr"]["seq"].get<std::uint64_t>());
    }
  }
  // Small types print whole: the status of the camera.
  const auto status =
      test::run_command(cli() + " echo fovea/status --domain 206 --count 1 --wait 20");
  ASSERT_EQ(status.exit_code, 0) << status.output;
  const auto st = json_lines(status.output);
  ASSERT_EQ(st.size(), 1u) << status.output;
  EXPECT_EQ(st[0]["component_name"], "camera");
  EXPECT_EQ(st[0]["graph_name"], "pipeline");
}

TEST(TopicTools, EchoAndHzNameAMissingTopicAndWhatIsPublished) {
  Graph graph({"run", pipeline(), "--process", "cam", "--domain", "207", "--for", "60"});
  std::this_thread::sleep_for(2s);
  for (const std::string tool : {"echo", "hz"}) {
    const auto r = test::run_command(cli() + " " + tool + " no/such/topic --domain 207 --wait 3");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("no publisher of topic 'no/such/topic' on domain 207 within 3 s"),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("fovea/test/stereo"), std::string::npos) << r.output;
  }
  const auto bad = test::run_command(cli() + " hz fovea/test/stereo --domain 999");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("--domain"), std::string::npos) << bad.output;
}

// The camera publishes at a rate the test sets; hz measures it from another process.
void expect_rate(int domain, double fps) {
  Graph graph({"run", pipeline(), "--process", "cam", "--domain", std::to_string(domain), "--arg",
               "fps=" + std::to_string(fps), "--for", "60"});
  const auto r = test::run_command(cli() + " hz fovea/test/stereo --domain " +
                                   std::to_string(domain) + " --for 5 --json --wait 20");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto lines = json_lines(r.output);
  ASSERT_EQ(lines.size(), 1u) << r.output;
  const auto& j = lines[0];
  SCOPED_TRACE(j.dump());
  EXPECT_NEAR(j["rate_hz"].get<double>(), fps, 0.1 * fps);
  const double bytes = 921600.0 * 2 + 4 + 64;  // about one StereoImage
  EXPECT_NEAR(j["bandwidth_bytes_s"].get<double>(), fps * bytes, 0.2 * fps * bytes);
  EXPECT_LT(j["jitter_ms"].get<double>(), 1000.0 / fps);
  EXPECT_GT(j["max_interval_ms"].get<double>(), 1000.0 / fps * 0.5);
  // Best effort on one host: a lost sample is possible on 2 busy cores, many are not.
  EXPECT_LE(j["lost"].get<double>(), 0.05 * fps * 5);
  EXPECT_GE(j["samples"].get<double>(), 0.8 * fps * 4);
}

TEST(TopicTools, HzMeasuresAStereoCameraAt30HzAnd100Hz) {
  expect_rate(208, 30);
  expect_rate(208, 100);
}

TEST(TopicTools, ViewDrawsAStereoPairSideBySideAndBlended) {
  Graph graph({"run", pipeline(), "--process", "cam", "--domain", "209", "--for", "60"});
  test::TempDir dir;
  const auto r = test::run_command(cli() + " view fovea/test/stereo --domain 209 --wait 20 --out " +
                                   dir.path() + "/pair.png");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const cv::Mat pair = cv::imread(dir.path() + "/pair.png");
  ASSERT_EQ(pair.cols, 1280);
  ASSERT_EQ(pair.rows, 480);
  // The test pattern: every row one value, the right eye's 101 above the left's (mod 256).
  int good = 0;
  for (int row = 0; row < 480; ++row) {
    const auto l = pair.at<cv::Vec3b>(row, 10)[0], r2 = pair.at<cv::Vec3b>(row, 640 + 10)[0];
    if (static_cast<std::uint8_t>(l + 101) == r2 && pair.at<cv::Vec3b>(row, 630)[1] == l) ++good;
  }
  EXPECT_EQ(good, 480);
  const auto b =
      test::run_command(cli() + " view fovea/test/stereo --blend --domain 209 --wait 20 --out " +
                        dir.path() + "/blend.png");
  ASSERT_EQ(b.exit_code, 0) << b.output;
  const cv::Mat blend = cv::imread(dir.path() + "/blend.png");
  EXPECT_EQ(blend.cols, 640);
  EXPECT_EQ(blend.rows, 480);
  // Not an image topic: a clear refusal.
  const auto status = test::run_command(cli() + " view fovea/status --domain 209 --wait 20 --out " +
                                        dir.path() + "/status.png");
  EXPECT_EQ(status.exit_code, 2) << status.output;
  EXPECT_NE(status.output.find("carries fovea::msg::ComponentStatus"), std::string::npos)
      << status.output;
}

TEST(TopicTools, ViewBackProjectsALogPolarPairAndDrawsAZdfMaskOverTheImage) {
  test::TempDir dir;
  const std::string graph_file = dir.write("zdf.xml", R"(<graph name="zdf_view">
  <process name="vision">
    <component name="camera" plugin="test_shifted_image">
      <param name="image" value="/usr/share/doc/opencv-doc/examples/data/fruits.jpg"/>
      <param name="shift_px" value="0"/>
      <param name="fps" value="10"/>
      <output port="stereo" topic="fovea/test/stereo"/>
    </component>
    <component name="retina" plugin="logpolar">
      <input port="stereo" topic="fovea/test/stereo"/>
      <output port="logpolar" topic="fovea/test/logpolar"/>
    </component>
    <component name="zdf" plugin="zdf">
      <input port="logpolar" topic="fovea/test/logpolar"/>
      <output port="mask" topic="fovea/test/mask"/>
    </component>
  </process>
</graph>)");
  Graph graph({"run", graph_file, "--domain", "209", "--for", "60"});
  const auto pair = test::run_command(
      cli() + " view fovea/test/stereo --domain 209 --wait 20 --out " + dir.path() + "/pair.png");
  ASSERT_EQ(pair.exit_code, 0) << pair.output;
  const auto lp =
      test::run_command(cli() + " view fovea/test/logpolar --domain 209 --wait 20 --out " +
                        dir.path() + "/logpolar.png");
  ASSERT_EQ(lp.exit_code, 0) << lp.output;
  const cv::Mat camera = cv::imread(dir.path() + "/pair.png");
  const cv::Mat view = cv::imread(dir.path() + "/logpolar.png");
  ASSERT_EQ(view.cols, 1280) << lp.output;
  ASSERT_GT(view.rows, 480);
  // The back-projection is the photograph seen through the retina: near it in the fovea's
  // neighbourhood, where cells are about a pixel.
  const cv::Rect centre(320 - 40, 240 - 40, 80, 80);
  const double diff = cv::norm(view(centre), camera(centre), cv::NORM_L1) / (centre.area() * 3.0);
  EXPECT_LT(diff, 12.0) << "mean absolute difference per channel";
  const auto mask = test::run_command(
      cli() + " view fovea/test/mask --over fovea/test/stereo --domain 209 --wait 20 --out " +
      dir.path() + "/mask.png");
  ASSERT_EQ(mask.exit_code, 0) << mask.output;
  const cv::Mat m = cv::imread(dir.path() + "/mask.png");
  ASSERT_EQ(m.size(), cv::Size(640, 480));
  // With no disparity the filter marks the photograph's vertical edges: some pixels red-tinted
  // (the image where unmarked).
  int tinted = 0, same = 0;
  for (int y = 0; y < 480; y += 2) {
    for (int x = 0; x < 640; x += 2) {
      const auto a = m.at<cv::Vec3b>(y, x), c = camera.at<cv::Vec3b>(y, x);
      if (a == c) {
        ++same;
      } else if (a[2] >= c[2] && a[2] >= 127) {
        ++tinted;
      }
    }
  }
  EXPECT_GT(tinted, 100);
  EXPECT_GT(same, 100);
}

TEST(TopicTools, StatusReadsComponentStatusThroughTheObservationApi) {
  Graph graph({"run", pipeline(), "--domain", "207", "--for", "60"});
  bool seen = false;
  std::string out;
  for (int i = 0; i < 10 && !seen; ++i) {
    const auto r = test::run_command(cli() + " status --domain 207 --for 2");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    out = r.output;
    seen = r.output.find("test_pattern_camera") != std::string::npos;
  }
  EXPECT_TRUE(seen) << out;
  EXPECT_NE(out.find("test_pattern_camera"), std::string::npos) << out;
  EXPECT_NE(out.find("active"), std::string::npos) << out;
}

}  // namespace
}  // namespace fovea
