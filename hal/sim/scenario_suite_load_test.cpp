// The simulator loads what the suite's generator writes: 40 generated files through
// load_scenario, with their distractors, occluders and start poses (the scenario format of
// issue 10 section 1, which the simulator gains on the `sim` branch).
#include <gtest/gtest.h>

#include <filesystem>

#include "hal/sim/scenario.hpp"
#include "hal/sim/scenario_suite.hpp"

namespace fovea::hal::sim {
namespace {

TEST(ScenarioSuiteLoad, TheSimulatorLoadsFortyGeneratedScenarios) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / "fovea-suite-load-test").string();
  std::filesystem::remove_all(dir);
  write_suite(dir, 10, 40);
  for (const SuiteEntry& e : read_suite(dir)) {
    const std::string path = dir + "/" + e.file;
    try {
      const Scenario s = load_scenario(path);
      EXPECT_DOUBLE_EQ(s.duration_s, e.duration_s) << path;
      EXPECT_EQ(s.seed, e.seed) << path;
      EXPECT_FALSE(s.target.plane.image.empty()) << path;
    } catch (const ScenarioError& error) {
      ADD_FAILURE() << e.description << ": " << error.what();
    }
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fovea::hal::sim
