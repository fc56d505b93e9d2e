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

// A scenario with a static target (line 3), then `body` from line 4 on: objects and a <head>.
std::string scene(const std::string& body, const std::string& seed = "5") {
  return "<scenario name=\"t\" seed=\"" + seed +
         "\">\n"
         "  <background texture=\"checkerboard:2x2\" distance_m=\"5\" width_m=\"10\" "
         "height_m=\"7\"/>\n"
         "  <target texture=\"checkerboard:2x2\" width_m=\"0.3\" height_m=\"0.3\" "
         "depth_m=\"1.0\"/>\n" +
         body + "</scenario>\n";
}

std::string object(const std::string& name, const std::string& attrs = "depth_m=\"2\"",
                   const std::string& motions = "") {
  return "  <object name=\"" + name +
         "\" texture=\"checkerboard:2x2\" width_m=\"0.4\" height_m=\"0.3\" " + attrs + ">" +
         motions + "</object>\n";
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

// Reproduced through tests/fuzz/scenario_fuzz (a timeout): each walk was bounded, the file was not.
TEST(Scenario, RandomWalksAreBoundedInAllNotOnlyEach) {
  const std::string walk =
      "    <random_walk field=\"azimuth_deg\" end_s=\"400000\" step_std=\"1\" interval_s=\"1\"/>\n";
  EXPECT_NO_THROW(parse(with_target(walk + walk)));  // 800 000 increments
  const std::string e = error_of(with_target(walk + walk + walk));
  EXPECT_NE(e.find("test.xml:6: <random_walk>: the scenario's random walks have more than 1e6 "
                   "increments in all"),
            std::string::npos)
      << e;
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

TEST(Scenario, ObjectsHaveTheTargetsAttributesAndMotions) {
  const Scenario s = parse(
      scene(object("box", "azimuth_deg=\"-10\" elevation_deg=\"2\" depth_m=\"2.5\"",
                   "<sinusoid field=\"azimuth_deg\" start_s=\"0\" end_s=\"8\" amplitude=\"5\" "
                   "period_s=\"4\"/>") +
            object("post", "depth_m=\"0.7\"", "<step at_s=\"1\" azimuth_deg=\"3\"/>")));
  ASSERT_EQ(s.objects.size(), 2u);
  EXPECT_EQ(s.objects[0].name, "box");
  EXPECT_EQ(s.objects[0].line, 4);
  EXPECT_FALSE(s.objects[0].plane.image.empty());
  EXPECT_DOUBLE_EQ(s.objects[0].plane.width_m, 0.4);
  EXPECT_DOUBLE_EQ(s.objects[0].at(0).azimuth_deg, -10.0);
  EXPECT_NEAR(s.objects[0].at(kS).azimuth_deg, -5.0, 1e-9);  // quarter period: +amplitude
  EXPECT_DOUBLE_EQ(s.objects[0].at(kS).elevation_deg, 2.0);
  EXPECT_DOUBLE_EQ(s.objects[0].at(kS).range_m, 2.5);
  EXPECT_DOUBLE_EQ(s.objects[1].at(kS - 1).azimuth_deg, 0.0);
  EXPECT_DOUBLE_EQ(s.objects[1].at(kS).azimuth_deg, 3.0);
  EXPECT_DOUBLE_EQ(s.target_at(kS).azimuth_deg, 0.0);  // the target's script is its own
  EXPECT_EQ(s.target.name, "target");
  // A file without objects or <head> stays valid and has none.
  const Scenario plain = parse(scene(""));
  EXPECT_TRUE(plain.objects.empty());
  for (double q : plain.start_joints_deg) EXPECT_EQ(q, 0.0);
}

TEST(Scenario, HeadSetsTheStartJointsFromVersionAndVergence) {
  const Scenario s = parse(
      scene("  <head pan_deg=\"4\" tilt_deg=\"-2\" version_deg=\"1\" vergence_deg=\"8\"/>\n"));
  EXPECT_DOUBLE_EQ(s.start_joints_deg[index(Joint::pan)], 4.0);
  EXPECT_DOUBLE_EQ(s.start_joints_deg[index(Joint::tilt)], -2.0);
  EXPECT_DOUBLE_EQ(s.start_joints_deg[index(Joint::left_eye)], 5.0);
  EXPECT_DOUBLE_EQ(s.start_joints_deg[index(Joint::right_eye)], -3.0);
  const Scenario partial = parse(scene("  <head vergence_deg=\"6\"/>\n"));
  EXPECT_DOUBLE_EQ(partial.start_joints_deg[index(Joint::pan)], 0.0);
  EXPECT_DOUBLE_EQ(partial.start_joints_deg[index(Joint::left_eye)], 3.0);
}

TEST(Scenario, BadObjectsAndHeadsAreReportedWithTheirLine) {
  struct Case {
    std::string xml;
    std::string line;
    std::string says;
  };
  std::string seven;
  for (int i = 0; i < 7; ++i) seven += object("o" + std::to_string(i));
  const std::vector<Case> cases{
      {scene("  <object texture=\"checkerboard:2x2\" width_m=\"1\" height_m=\"1\" "
             "depth_m=\"2\"/>\n"),
       "test.xml:4:", "<object>: missing attribute 'name' (unique among the objects)"},
      {scene(object("a") + object("a")),
       "test.xml:5:", "<object>: name 'a' is already used by the object of line 4"},
      {scene(seven), "test.xml:10:",
       "<object>: more than 6 objects; the renderer draws at most 8 planes (the background, the "
       "target and 6 objects)"},
      {scene(object("a", "depth_m=\"2\" colour=\"red\"")), "test.xml:4:",
       "unknown attribute 'colour'; valid attributes: name, texture, width_m, height_m, "
       "azimuth_deg, elevation_deg, depth_m"},
      {scene(object("a", "azimuth_deg=\"5\"")),
       "test.xml:4:", "<object>: missing attribute 'depth_m'"},
      {scene(object("a", "depth_m=\"2\"", "<spin at_s=\"1\"/>")), "test.xml:4:",
       "unknown element <spin> in <object>; valid elements: step, ramp, sinusoid, random_walk"},
      {scene(object("a", "depth_m=\"2\"",
                    "<ramp start_s=\"1\" end_s=\"3\" depth_m=\"2\"/><step at_s=\"2\" "
                    "depth_m=\"1\"/>")),
       "test.xml:4:", "starts before the ramp of line 4 ends"},
      {scene("  <head vergence_deg=\"70\"/>\n"), "test.xml:4:",
       "<head>: left eye (version_deg + vergence_deg / 2) = 35 is outside the joint limits [-30, "
       "30] deg"},
      {scene("  <head pan_deg=\"-61\"/>\n"),
       "test.xml:4:", "<head>: pan_deg = -61 is outside the joint limits [-60, 60] deg"},
      {scene("  <head version_deg=\"-25\" vergence_deg=\"12\"/>\n"),
       "test.xml:4:", "right eye (version_deg - vergence_deg / 2) = -31 is outside"},
      {scene("  <head yaw_deg=\"1\"/>\n"), "test.xml:4:",
       "<head>: unknown attribute 'yaw_deg'; valid attributes: pan_deg, tilt_deg, version_deg, "
       "vergence_deg"},
      {scene("  <head/>\n  <head/>\n"), "test.xml:5:", "<head>: given twice (first on line 4)"},
      {scene("  <thing/>\n"), "test.xml:4:",
       "unknown element <thing> in <scenario>; valid elements: background, head, target, object"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.xml);
    EXPECT_EQ(e.rfind(c.line, 0), 0u) << e;
    EXPECT_NE(e.find(c.says), std::string::npos) << "expected '" << c.says << "' in: " << e;
  }
  EXPECT_EQ(parse(scene(seven.substr(0, seven.rfind("  <object")))).objects.size(), 6u);
}

TEST(Scenario, TargetJumpsCountStepsThatMoveItsDirection) {
  const Scenario s =
      parse(with_target("    <step at_s=\"1\" azimuth_deg=\"10\"/>\n"    // a jump
                        "    <step at_s=\"2\" depth_m=\"0.6\"/>\n"       // nearer, same direction
                        "    <step at_s=\"3\" azimuth_deg=\"10.3\"/>\n"  // 0.3 deg: not a jump
                        "    <step at_s=\"4\" azimuth_deg=\"4\" elevation_deg=\"3\"/>\n"  // one
                        "    <ramp start_s=\"5\" end_s=\"6\" azimuth_deg=\"-20\"/>\n"));  // smooth
  EXPECT_EQ(s.target_jumps_at(0), 0u);
  EXPECT_EQ(s.target_jumps_at(kS - 1), 0u);
  EXPECT_EQ(s.target_jumps_at(kS), 1u);
  EXPECT_EQ(s.target_jumps_at(3 * kS + kS / 2), 1u);
  EXPECT_EQ(s.target_jumps_at(4 * kS), 2u);
  EXPECT_EQ(s.target_jumps_at(10 * kS), 2u);
}

TEST(Scenario, RandomWalksOfSeveralObjectsAreIndependentAndRepeat) {
  const std::string walk =
      "<random_walk field=\"azimuth_deg\" start_s=\"0\" end_s=\"2\" step_std=\"0.5\" "
      "interval_s=\"0.1\"/>";
  const std::string body = object("a", "depth_m=\"2\"", walk) + object("b", "depth_m=\"2\"", walk);
  const Scenario x = parse(scene(body)), y = parse(scene(body)), z = parse(scene(body, "6"));
  double ab = 0.0, seeds = 0.0;
  for (std::int64_t t = 0; t <= 2 * kS; t += kS / 20) {
    for (std::size_t i = 0; i < 2; ++i)
      EXPECT_DOUBLE_EQ(x.objects[i].at(t).azimuth_deg, y.objects[i].at(t).azimuth_deg);
    ab = std::max(ab, std::abs(x.objects[0].at(t).azimuth_deg - x.objects[1].at(t).azimuth_deg));
    seeds =
        std::max(seeds, std::abs(x.objects[0].at(t).azimuth_deg - z.objects[0].at(t).azimuth_deg));
  }
  EXPECT_GT(ab, 0.1);     // the two objects draw from their own streams
  EXPECT_GT(seeds, 0.1);  // and the streams come from the scenario's seed
  // The target keeps the walk it had before objects were added: stream 0 is its own.
  const std::string target_walk =
      "<scenario name=\"t\" seed=\"5\">\n"
      "  <background texture=\"checkerboard:2x2\" distance_m=\"5\" width_m=\"10\" "
      "height_m=\"7\"/>\n"
      "  <target texture=\"checkerboard:2x2\" width_m=\"0.3\" height_m=\"0.3\" "
      "depth_m=\"1.0\">" +
      walk + "</target>\n";
  const Scenario alone = parse(target_walk + "</scenario>\n");
  const Scenario with = parse(target_walk + body + "</scenario>\n");
  for (std::int64_t t = 0; t <= 2 * kS; t += kS / 10)
    EXPECT_DOUBLE_EQ(alone.target_at(t).azimuth_deg, with.target_at(t).azimuth_deg);
}

TEST(Scenario, LoadsTheShippedExamples) {
  for (const char* name : {"static.xml", "depth_steps.xml", "pursuit.xml", "occluder.xml"}) {
    const Scenario s = load_scenario(std::string(FOVEA_SOURCE_DIR) + "/hal/sim/scenarios/" + name);
    EXPECT_FALSE(s.name.empty()) << name;
  }
  EXPECT_THROW(load_scenario("/nonexistent/scenario.xml"), ScenarioError);
}

}  // namespace
}  // namespace fovea::hal::sim
