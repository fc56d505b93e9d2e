#include "hal/sim/scenario.hpp"

#include <gtest/gtest.h>

#include <string>

namespace fovea::hal::sim {
namespace {

constexpr std::int64_t kS = 1'000'000'000;

Scenario parse(const std::string& xml) { return parse_scenario(xml, "test.xml", "."); }

std::string with_target(const std::string& motions,
                        const std::string& target_attrs = "depth_m=\"1.0\"") {
  return "<scenario name=\"t\" seed=\"5\">\n"
         "  <background texture=\"building.jpg\" distance_m=\"5\" width_m=\"10\" height_m=\"7\"/>\n"
         "  <target texture=\"baboon.jpg\" width_m=\"0.3\" height_m=\"0.3\" " +
         target_attrs + ">\n" + motions + "  </target>\n</scenario>\n";
}

std::string error_of(const std::string& xml) {
  try {
    parse(xml);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Scenario, StaticTargetStaysPut) {
  const Scenario s =
      parse(with_target("", "azimuth_deg=\"5\" elevation_deg=\"-2\" depth_m=\"1.5\""));
  EXPECT_FALSE(s.target.plane.image.empty());
  EXPECT_FALSE(s.background.image.empty());
  for (std::int64_t t : {std::int64_t{0}, 3 * kS, 100 * kS}) {
    EXPECT_DOUBLE_EQ(s.target_at(t).azimuth_deg, 5.0);
    EXPECT_DOUBLE_EQ(s.target_at(t).elevation_deg, -2.0);
    EXPECT_DOUBLE_EQ(s.target_at(t).range_m, 1.5);
  }
}

TEST(Scenario, StepsRampsSinusoidsCompose) {
  const Scenario s =
      parse(with_target("    <step at_s=\"1\" depth_m=\"0.5\"/>\n"
                        "    <step at_s=\"2\" azimuth_deg=\"10\" elevation_deg=\"4\"/>\n"
                        "    <ramp start_s=\"3\" end_s=\"5\" azimuth_deg=\"-10\"/>\n"
                        "    <sinusoid field=\"elevation_deg\" start_s=\"6\" end_s=\"10\" "
                        "amplitude=\"2\" period_s=\"4\"/>\n"));
  EXPECT_DOUBLE_EQ(s.target_at(kS / 2).range_m, 1.0);
  EXPECT_DOUBLE_EQ(s.target_at(kS).range_m, 0.5);
  EXPECT_DOUBLE_EQ(s.target_at(2 * kS - 1).azimuth_deg, 0.0);
  EXPECT_DOUBLE_EQ(s.target_at(2 * kS).azimuth_deg, 10.0);
  EXPECT_DOUBLE_EQ(s.target_at(2 * kS).elevation_deg, 4.0);
  EXPECT_NEAR(s.target_at(4 * kS).azimuth_deg, 0.0, 1e-9);  // half way down the ramp
  EXPECT_DOUBLE_EQ(s.target_at(5 * kS).azimuth_deg, -10.0);
  EXPECT_NEAR(s.target_at(7 * kS).elevation_deg, 6.0, 1e-9);  // quarter period: +amplitude
  EXPECT_NEAR(s.target_at(9 * kS).elevation_deg, 2.0, 1e-9);
  EXPECT_DOUBLE_EQ(s.target_at(11 * kS).elevation_deg, 4.0);
}

TEST(Scenario, RandomWalkIsDeterministicGivenTheSeed) {
  const std::string walk =
      "    <random_walk field=\"azimuth_deg\" start_s=\"0\" end_s=\"2\" step_std=\"0.5\" "
      "interval_s=\"0.1\"/>\n";
  const Scenario a = parse(with_target(walk));
  const Scenario b = parse(with_target(walk));
  std::string other = with_target(walk);
  other.replace(other.find("seed=\"5\""), 8, "seed=\"6\"");
  const Scenario c = parse(other);
  double moved = 0.0, differs = 0.0;
  for (std::int64_t t = 0; t <= 3 * kS; t += kS / 20) {
    EXPECT_DOUBLE_EQ(a.target_at(t).azimuth_deg, b.target_at(t).azimuth_deg);
    moved = std::max(moved, std::abs(a.target_at(t).azimuth_deg));
    differs = std::max(differs, std::abs(a.target_at(t).azimuth_deg - c.target_at(t).azimuth_deg));
  }
  EXPECT_GT(moved, 0.1);
  EXPECT_GT(differs, 0.1);
  EXPECT_DOUBLE_EQ(a.target_at(2 * kS).azimuth_deg, a.target_at(3 * kS).azimuth_deg);  // held
  // Continuous: no jump larger than a few step_std within one interval.
  EXPECT_LT(std::abs(a.target_at(kS + kS / 100).azimuth_deg - a.target_at(kS).azimuth_deg), 0.5);
}

TEST(Scenario, CheckerboardTextureIsGenerated) {
  const Scenario s =
      parse(with_target("", "depth_m=\"1\"")
                .replace(with_target("").find("baboon.jpg"), 10, "checkerboard:9x6"));
  EXPECT_EQ(s.target.plane.image.cols, (9 + 3) * 40);
  EXPECT_EQ(s.target.plane.image.rows, (6 + 3) * 40);
}

TEST(Scenario, BadFieldNamesLineAndValidValues) {
  const std::string e =
      error_of(with_target("    <sinusoid field=\"azimth\" amplitude=\"2\" period_s=\"1\"/>\n"));
  EXPECT_NE(e.find("test.xml:4:"), std::string::npos) << e;
  EXPECT_NE(e.find("'field' = 'azimth'"), std::string::npos) << e;
  EXPECT_NE(e.find("valid values: azimuth_deg, elevation_deg, depth_m"), std::string::npos) << e;
}

TEST(Scenario, ErrorsNameTheProblem) {
  struct Case {
    std::string xml;
    std::string line;
    std::string says;
  };
  const std::vector<Case> cases{
      {with_target("    <step at_s=\"1\" depth=\"2\"/>\n"), "test.xml:4:",
       "unknown attribute 'depth'; valid attributes: at_s, azimuth_deg, elevation_deg, depth_m"},
      {with_target("    <spin at_s=\"1\"/>\n"), "test.xml:4:",
       "unknown element <spin> in <target>; valid elements: step, ramp, sinusoid, random_walk"},
      {with_target("    <ramp start_s=\"3\" end_s=\"2\" depth_m=\"2\"/>\n"),
       "test.xml:4:", "'end_s' = 2 must be greater than start_s = 3"},
      {with_target("    <step at_s=\"x1\" depth_m=\"2\"/>\n"),
       "test.xml:4:", "'at_s' = 'x1' is not a finite number"},
      {with_target("    <step at_s=\"1\" depth_m=\"-2\"/>\n"),
       "test.xml:4:", "'depth_m' = -2 is out of range [0.05, 1000]"},
      {with_target("    <step at_s=\"1\"/>\n"), "test.xml:4:", "needs at least one of"},
      {with_target("    <ramp start_s=\"1\" end_s=\"3\" depth_m=\"2\"/>\n    <step at_s=\"2\" "
                   "depth_m=\"1\"/>\n"),
       "test.xml:5:", "starts before the ramp of line 4 ends"},
      {with_target("", "depth_m=\"1\" texture_scale=\"2\""),
       "test.xml:3:", "unknown attribute 'texture_scale'"},
      {with_target("").replace(with_target("").find("baboon.jpg"), 10, "nosuch.jpg"),
       "test.xml:3:", "'texture' = 'nosuch.jpg' could not be read; looked in:"},
      {"<scenario>\n  <background texture=\"building.jpg\"\n</scenario>\n",
       "test.xml:", "XML syntax error"},
      {"<scene/>", "test.xml:1:", "the root element must be <scenario>"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.xml);
    EXPECT_EQ(e.rfind(c.line, 0), 0u) << e;
    EXPECT_NE(e.find(c.says), std::string::npos) << "expected '" << c.says << "' in: " << e;
  }
}

TEST(Scenario, LoadsTheShippedExamples) {
  for (const char* name : {"static.xml", "depth_steps.xml", "pursuit.xml"}) {
    const Scenario s = load_scenario(std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/" + name);
    EXPECT_FALSE(s.name.empty()) << name;
  }
  EXPECT_THROW(load_scenario("/nonexistent/scenario.xml"), ScenarioError);
}

}  // namespace
}  // namespace fovea::hal::sim
