// The scenario suite through the real CLI: `fovea experiment scenario-suite` writes 3 scenarios,
// `fovea experiment suite-run` plays them in lockstep through config/sim_tracking.xml (real loader,
// plug-ins and DDS) and writes a scoreboard of 3 rows of finite metrics. No bound on how well the
// controller does: that is the closed-loop tests' business.
//
// The scenarios are --plain (target and background only) until the simulator reads issue 10's
// scene elements (<head>, <object>: the `sim` branch); then drop --plain.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.hpp"

namespace fovea {
namespace {

TEST(SuiteRun, ThreeGeneratedScenariosInLockstepMakeAScoreboard) {
  test::TempDir dir;
  const std::string suite = dir.path() + "/suite", out = dir.path() + "/out";
  const auto generated = test::run_command(
      test::fovea_cli() + " experiment scenario-suite --seed 7 --count 3 --out " + suite);
  ASSERT_EQ(generated.exit_code, 0) << generated.output;
  const auto run = test::run_command("cd " FOVEA_SOURCE_DIR " && " + test::fovea_cli() +
                                     " experiment suite-run --suite " + suite + " --out " + out +
                                     " --clock lockstep --domain 195");
  std::cout << run.output;
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("suite: 3 of 3 scenarios ran (lockstep)"), std::string::npos);

  std::ifstream in(out + "/scoreboard.json");
  ASSERT_TRUE(in) << "no scoreboard.json";
  const nlohmann::json board = nlohmann::json::parse(in);
  ASSERT_EQ(board["rows"].size(), 3u);
  for (const auto& row : board["rows"]) {
    EXPECT_TRUE(row["ran"].get<bool>()) << row;
    EXPECT_GT(row["evaluated_frames"].get<double>(), 150) << row;  // 6-10 s at 30 Hz
    for (const char* m : {"acquire_s", "gaze_error_deg_rms_tracking", "gaze_error_deg_max_tracking",
                          "target_in_fovea_fraction_tracking", "vergence_error_deg_rms_tracking",
                          "gaze_error_deg_rms", "jumps", "losses"}) {
      ASSERT_TRUE(row[m].is_number()) << m << " in " << row;
      EXPECT_TRUE(std::isfinite(row[m].get<double>())) << m << " in " << row;
    }
    // Each run's own report and plots.
    char name[8];
    std::snprintf(name, sizeof name, "/%03d", row["index"].get<int>());
    EXPECT_TRUE(std::filesystem::exists(out + name + "/report.json")) << name;
    EXPECT_TRUE(std::filesystem::exists(out + name + "/gaze.png")) << name;
  }
  EXPECT_TRUE(std::filesystem::exists(out + "/scoreboard.csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/scoreboard.png"));
}

TEST(SuiteRun, BadSuitesAreNamedByFileLineAndField) {
  test::TempDir dir;
  const std::string suite = dir.path() + "/suite";
  ASSERT_EQ(test::run_command(test::fovea_cli() +
                              " experiment scenario-suite --seed 1 --count 2 --out " + suite)
                .exit_code,
            0);
  const std::string run = test::fovea_cli() + " experiment suite-run --suite " + suite + " --out " +
                          dir.path() + "/out --graph " FOVEA_SOURCE_DIR "/config/sim_tracking.xml";
  {
    std::ofstream(suite + "/suite.csv", std::ios::app) << "2,002.xml,5,6.5,\"not there\"\n";
    const auto r = test::run_command(run);
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("suite.csv:4: field 'file' = '002.xml': no such file"),
              std::string::npos)
        << r.output;
  }
  {
    std::ofstream(suite + "/suite.csv", std::ios::trunc)
        << "index,file,seed,duration_s,description\n0,000.xml,five,6,\"x\"\n";
    const auto r = test::run_command(run);
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("suite.csv:2: field 'seed' = 'five'"), std::string::npos) << r.output;
  }
  {
    std::ofstream(suite + "/suite.csv", std::ios::trunc)
        << "index,file,seed,duration_s,description\n0,000.xml,5,6,\"x\"\n";
    const auto r = test::run_command(run + " --only 0,4");
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("--only '0,4': '4' is not the index of a scenario"), std::string::npos)
        << r.output;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.path() + "/out"));  // nothing was run or written
}

}  // namespace
}  // namespace fovea
