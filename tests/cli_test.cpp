// The fovea CLI as a user runs it: plugins, check, run in one and in two OS processes, signals.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "test_util.hpp"

namespace fovea {
namespace {

using test::read_json;

TEST(Cli, PluginsListsEveryPluginAndDocumentsOne) {
  auto r = test::run_command(test::fovea_cli() + " plugins");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  for (const char* name :
       {"test_pattern_camera", "test_image_sink", "test_faulty", "test_clock_source"}) {
    EXPECT_NE(r.output.find(name), std::string::npos) << r.output;
  }
  r = test::run_command(test::fovea_cli() + " plugins test_pattern_camera");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("stereo          fovea::msg::StereoImage"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("fps                   double  30          Hz      [0.1, 2000]"),
            std::string::npos)
      << r.output;
  // A user's list holds only the real plug-ins: the tests' own come from FOVEA_PLUGIN_PATH.
  r = test::run_command(test::fovea_cli_without_test_plugins() + " plugins");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("test_"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("sim_head"), std::string::npos) << r.output;
  r = test::run_command(test::fovea_cli() + " plugins no_such_plugin");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("no plug-in named 'no_such_plugin'"), std::string::npos);
}

TEST(Cli, CheckExitsZeroOnAValidGraphAndOneWithEveryError) {
  auto r = test::run_command(test::fovea_cli() + " check " + test::graphs_dir() +
                             "/pipeline.xml --arg fps=10");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("graph 'pipeline' is valid: 2 processes, 2 components"),
            std::string::npos)
      << r.output;

  const std::string broken = test::graphs_dir() + "/broken/params.xml";
  r = test::run_command(test::fovea_cli() + " check " + broken);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find(
                broken + ":4: component 'camera': parameter 'fps' = 'fast' is not a finite number"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(broken + ":10: component 'sink': parameter 'check'"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("4 errors in " + broken + "; nothing was started"), std::string::npos)
      << r.output;

  r = test::run_command(test::fovea_cli() + " check " + test::graphs_dir() +
                        "/pipeline.xml --arg fsp=10");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("unknown arg 'fsp'; declared args: fps, frames"), std::string::npos)
      << r.output;
}

TEST(Cli, RunsAGraphSplitAcrossTwoOsProcesses) {
  test::TempDir dir;
  const std::string graph = test::graphs_dir() + "/pipeline.xml";
  const std::string cli = test::fovea_cli();
  // The sink process starts first and outlives the camera process, which publishes 60 frames.
  const std::string script =
      cli + " run " + graph + " --process sink --domain 45 --for 9 --report " + dir.path() +
      "/sink.json & sleep 1; " + cli + " run " + graph +
      " --process cam --domain 45 --arg fps=20 --arg frames=60 --for 5 --report " + dir.path() +
      "/cam.json; wait";
  auto r = test::run_command("bash -c '" + script + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto sink = read_json(dir.path() + "/sink.json");
  const auto cam = read_json(dir.path() + "/cam.json");
  ASSERT_TRUE(sink.is_object() && cam.is_object()) << "no report of each process in " << dir.path();
  EXPECT_EQ(sink["process"], "sink");
  EXPECT_EQ(cam["process"], "cam");
  EXPECT_EQ(cam["components"]["camera"]["published"].get<int>(), 60);
  EXPECT_FALSE(sink["components"].contains("camera"));
  // Discovery across processes may miss the first frames (up to about a second of them);
  // everything after arrives whole.
  EXPECT_GE(sink["metrics"]["sink_frames"].get<double>(), 40) << sink.dump(2);
  EXPECT_EQ(sink["metrics"]["sink_corrupt"].get<double>(), 0);
  EXPECT_EQ(sink["metrics"]["sink_zero_copy"].get<double>(),
            1);  // read in the other process's pool
}

TEST(Cli, SigtermAndSigintShutDownCleanlyLeavingNothingInDevShm) {
  for (const char* sig : {"TERM", "INT"}) {
    test::TempDir dir;
    const std::string report = dir.path() + "/report.json";
    const std::string script = test::fovea_cli() + " run " + test::graphs_dir() +
                               "/pipeline.xml --domain 46 --report " + report +
                               " & pid=$!; sleep 2; kill -" + sig + " $pid; wait $pid";
    test::CommandResult r;
    std::vector<std::string> leftover;
    if (!test::run_with_private_shm(script, r, leftover)) {
      GTEST_SKIP()
          << "cannot make a mount namespace here (unshare --mount): /dev/shm is shared with "
             "whatever else runs, so what fovea leaves in it cannot be told apart";
    }
    EXPECT_EQ(r.exit_code, 0) << sig << "\n" << r.output;
    EXPECT_NE(r.output.find("shutting down"), std::string::npos) << r.output;
    const auto j = read_json(report);
    ASSERT_TRUE(j.is_object()) << sig << ": no report at " << report;
    EXPECT_GT(j["metrics"]["sink_frames"].get<double>(), 0) << sig;
    for (const auto& f : leftover) ADD_FAILURE() << sig << ": left in /dev/shm: " << f;
  }
}

TEST(Cli, AGraphThatFailsToStartLeavesNothingInDevShm) {
  // A camera, and a component that fails to configure (line 6).
  const std::string file = test::graphs_dir() + "/configure_fails.xml";
  test::CommandResult r;
  std::vector<std::string> leftover;
  if (!test::run_with_private_shm(test::fovea_cli() + " run " + file + " --domain 47 --for 1", r,
                                  leftover)) {
    GTEST_SKIP() << "cannot make a mount namespace here (unshare --mount)";
  }
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("configure failed: configured to fail"), std::string::npos) << r.output;
  for (const auto& f : leftover) ADD_FAILURE() << "left in /dev/shm: " << f;
}

TEST(Cli, AGraphThatFailsToStartExitsOneAndSaysWhy) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="fails">
  <process name="p">
    <component name="faulty" plugin="test_faulty">
      <param name="fail_configure" value="true"/>
      <input port="stereo" topic="x" external="true"/>
    </component>
  </process>
</graph>
)");
  auto r = test::run_command(test::fovea_cli() + " run " + file + " --domain 47 --for 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(
      r.output.find(
          file +
          ":3: component 'faulty' (plug-in 'test_faulty'): configure failed: configured to fail"),
      std::string::npos)
      << r.output;
}

TEST(Cli, CalibrateWritesTheStereoCalibrationOfTheChessboardPairs) {
  test::TempDir dir;
  const std::string data = FOVEA_OPENCV_DATA;
  const std::string out = dir.path() + "/stereo.yml";
  const std::string pairs =
      " --left '" + data + "/left[0-9][0-9].jpg' --right '" + data + "/right[0-9][0-9].jpg'";
  auto r = test::run_command(test::fovea_cli() + " calibrate" + pairs +
                             " --board 9x6 --square 0.025 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("pairs used: 13 of 13"), std::string::npos) << r.output;
  const auto at = r.output.find("RMS reprojection error: ");
  ASSERT_NE(at, std::string::npos);
  const double rms = std::stod(r.output.substr(at + 24));
  EXPECT_GT(rms, 0.1);
  EXPECT_LT(rms, 1.0);
  cv::FileStorage fs(out, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  for (const char* key : {"K1", "D1", "K2", "D2", "R", "T", "rms"})
    EXPECT_FALSE(fs[key].empty()) << key;
  cv::Mat k1;
  fs["K1"] >> k1;
  EXPECT_NEAR(k1.at<double>(0, 0), 534, 20);  // anchors.md: f about 534 px

  r = test::run_command(test::fovea_cli() + " calibrate" + pairs +
                        " --board 9by6 --square 0.025 --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--board '9by6': expected COLSxROWS"), std::string::npos) << r.output;
  r = test::run_command(test::fovea_cli() + " calibrate --left '" + data +
                        "/left0[1-3].jpg' --right '" + data +
                        "/right0*.jpg' --board 9x6 --square 0.025 --out " + dir.path() + "/x.yml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--left matches 3 files but --right matches 9"), std::string::npos)
      << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path() + "/x.yml"));
}

TEST(Cli, StatusShowsTheComponentsRunningOnADomain) {
  const std::string script = test::fovea_cli() + " run " + test::graphs_dir() +
                             "/pipeline.xml --domain 62 --for 5 >/dev/null 2>&1 & sleep 2; " +
                             test::fovea_cli() + " status --domain 62 --for 1.5; wait";
  auto r = test::run_command("bash -c '" + script + "'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("pipeline/cam/camera               test_pattern_camera   active"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("pipeline/sink/sink                test_image_sink       active"),
            std::string::npos)
      << r.output;
  r = test::run_command(test::fovea_cli() + " status --domain 63 --for 0.5");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("no fovea component published its status on domain 63"),
            std::string::npos)
      << r.output;
}

TEST(Cli, EveryShippedGraphIsValidInEveryVariant) {
  const std::string config = std::string(FOVEA_SOURCE_DIR) + "/config/";
  const std::vector<std::string> variants = {
      "sim_vergence.xml",
      "sim_vergence.xml --arg clock=lockstep",
      "sim_vergence.xml --arg hal=real",
      "sim_tracking.xml",
      "sim_tracking.xml --arg clock=lockstep --arg mode=reactive",
      "sim_tracking.xml --arg clock=lockstep --arg target=centroid",
      "sim_tracking.xml --arg hal=real",
      "baltazar.xml --arg calibration=stereo.yml",
  };
  for (const auto& v : variants) {
    const auto r = test::run_command(test::fovea_cli() + " check " + config + v);
    EXPECT_EQ(r.exit_code, 0) << v << "\n" << r.output;
  }
  // The tracking graph splits into the two processes the issue names.
  auto r =
      test::run_command(test::fovea_cli() + " check " + config + "sim_tracking.xml --process head");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = test::run_command(test::fovea_cli() + " check " + config +
                        "sim_tracking.xml --process vision");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // An arg outside its choices names the file, the line of its <arg> and the values allowed.
  r = test::run_command(test::fovea_cli() + " check " + config +
                        "sim_tracking.xml --arg target=centriod");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("sim_tracking.xml:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("arg 'target' = 'centriod' is not one of: patch, centroid"),
            std::string::npos)
      << r.output;
}

}  // namespace
}  // namespace fovea
