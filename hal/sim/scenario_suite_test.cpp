// The scenario suite's generator: deterministic text, well-formed XML that says what the model
// holds, and issue 10's invariants checked on the model of 200 scenarios.
#include "hal/sim/scenario_suite.hpp"

#include <gtest/gtest.h>
#include <tinyxml2.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace fovea::hal::sim {
namespace {

constexpr int kScenarios = 200;
constexpr std::uint64_t kSeed = 2026;

int count_children(const tinyxml2::XMLElement* e, const char* name) {
  int n = 0;
  for (auto* c = e->FirstChildElement(name); c != nullptr; c = c->NextSiblingElement(name)) ++n;
  return n;
}

double angle_deg(const Direction& a, const Direction& b) {
  const Eigen::Vector3d u = point_from_direction({a.azimuth_deg, a.elevation_deg, 1});
  const Eigen::Vector3d v = point_from_direction({b.azimuth_deg, b.elevation_deg, 1});
  return std::acos(std::clamp(u.dot(v), -1.0, 1.0)) * 180 / M_PI;
}

TEST(ScenarioSuite, SameSeedSameTextOtherSeedOtherText) {
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(generate_scenario(kSeed, i), generate_scenario(kSeed, i));
    EXPECT_NE(generate_scenario(kSeed, i), generate_scenario(kSeed + 1, i));
    EXPECT_NE(generate_scenario(kSeed, i), generate_scenario(kSeed, i + 1));
  }
}

std::uint64_t fnv1a(const std::string& text) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return h;
}

// The draws go through the engine's raw output and our own transforms only, so this text is what
// every platform and standard library writes (a change to the generator changes it on purpose).
TEST(ScenarioSuite, TextIsTheSameOnEveryPlatform) {
  std::string text;
  for (int i = 0; i < 3; ++i) text += generate_scenario(1, i);
  std::cout << generate_scenario(1, 0);
  EXPECT_EQ(fnv1a(text), 0x8c65fc0a4f83d8e5ull) << "fnv1a 0x" << std::hex << fnv1a(text);
}

TEST(ScenarioSuite, EveryFileIsWellFormedAndHoldsTheModel) {
  for (int i = 0; i < kScenarios; ++i) {
    const SuiteScenario s = make_scenario(kSeed, i);
    const std::string xml = scenario_xml(s);
    tinyxml2::XMLDocument doc;
    ASSERT_EQ(doc.Parse(xml.c_str()), tinyxml2::XML_SUCCESS) << xml;
    const auto* root = doc.RootElement();
    ASSERT_STREQ(root->Name(), "scenario");
    EXPECT_DOUBLE_EQ(root->DoubleAttribute("duration_s"), s.duration_s);
    ASSERT_NE(root->FirstChildElement("background"), nullptr);
    ASSERT_NE(root->FirstChildElement("head"), nullptr);
    EXPECT_DOUBLE_EQ(root->FirstChildElement("head")->DoubleAttribute("vergence_deg"),
                     s.vergence_deg);
    const auto* target = root->FirstChildElement("target");
    ASSERT_NE(target, nullptr);
    EXPECT_EQ(count_children(root, "target"), 1);
    EXPECT_EQ(count_children(root, "object"), static_cast<int>(s.objects.size()));
    EXPECT_LE(s.objects.size(), 6u);  // the format's limit
    EXPECT_DOUBLE_EQ(target->DoubleAttribute("depth_m"), s.target.start.range_m);
    EXPECT_EQ(count_children(target, "step") + count_children(target, "ramp"),
              static_cast<int>(s.target.changes.size()));
    EXPECT_EQ(count_children(target, "sinusoid") + count_children(target, "random_walk"),
              static_cast<int>(s.target.oscillations.size()));
    // Each jump is one <step> carrying both direction fields (the simulator counts elements).
    int direction_steps = 0;
    for (auto* e = target->FirstChildElement("step"); e; e = e->NextSiblingElement("step")) {
      direction_steps += e->Attribute("azimuth_deg") != nullptr;
    }
    EXPECT_EQ(direction_steps, static_cast<int>(s.jump_times_s.size()));
    // Every texture is an opencv-doc image that exists.
    for (auto* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
      if (const char* t = e->Attribute("texture")) {
        EXPECT_TRUE(std::filesystem::exists(std::string(FOVEA_OPENCV_DATA) + "/" + t)) << t;
      }
    }
  }
}

TEST(ScenarioSuite, InvariantsOfIssueTen) {
  const SuiteOptions o;
  int with_jumps = 0, with_occluder = 0, with_distractors = 0, with_depth_change = 0, pursuit = 0;
  for (int i = 0; i < kScenarios; ++i) {
    const SuiteScenario s = make_scenario(kSeed, i);
    SCOPED_TRACE(scenario_xml(s));
    EXPECT_GE(s.duration_s, 6);
    EXPECT_LE(s.duration_s, 10);
    EXPECT_GE(s.target.width_m, 0.2);
    EXPECT_LE(s.target.width_m, 0.4);
    EXPECT_GE(s.target.height_m, 0.2);
    EXPECT_LE(s.target.height_m, 0.4);
    EXPECT_GE(s.background_distance_m, 4);
    EXPECT_LE(s.background_distance_m, 8);
    EXPECT_NE(s.background_texture, s.target.texture);

    // The target's path: inside the limits at every time (random walks at their 4-sigma bound),
    // depth within 0.5-3 m, pursuit at most 40 deg/s outside the jumps.
    const double walk_az = walk_bound_deg(s.target, 0), walk_el = walk_bound_deg(s.target, 1);
    const double dt = 0.002;
    double peak_speed = 0;
    Direction previous = nominal_at(s.target, 0);
    for (double t = dt; t <= s.duration_s; t += dt) {
      const Direction d = nominal_at(s.target, t);
      ASSERT_LE(std::abs(d.azimuth_deg) + walk_az, 35) << "t " << t;
      ASSERT_LE(std::abs(d.elevation_deg) + walk_el, 20) << "t " << t;
      ASSERT_GE(d.range_m, 0.5 - 1e-9) << "t " << t;
      ASSERT_LE(d.range_m, 3 + 1e-9) << "t " << t;
      bool at_jump = false;
      for (double j : s.jump_times_s) at_jump |= t >= j - 1e-9 && t - dt < j + 1e-9;
      if (!at_jump) peak_speed = std::max(peak_speed, angle_deg(previous, d) / dt);
      previous = d;
    }
    EXPECT_LE(peak_speed, o.max_pursuit_deg_s + 0.1);
    pursuit += peak_speed >= 5;

    // Jumps: 1-3, at least 1 s apart, 5-20 deg, landing within 20 deg of where the target was.
    if (!s.jump_times_s.empty()) {
      ++with_jumps;
      EXPECT_LE(s.jump_times_s.size(), 3u);
      for (std::size_t k = 0; k < s.jump_times_s.size(); ++k) {
        const double t = s.jump_times_s[k];
        if (k > 0) {
          EXPECT_GE(t - s.jump_times_s[k - 1], 1.0);
        }
        const double size = angle_deg(nominal_at(s.target, t - 1e-6), nominal_at(s.target, t));
        EXPECT_GE(size, 5 - 0.05) << "jump at " << t;
        EXPECT_LE(size, 20 + 0.05) << "jump at " << t;
      }
    }
    for (const SuiteChange& c : s.target.changes) with_depth_change += !std::isnan(c.depth_m);

    // The start pose: 3-15 deg off the target, verged for 0.8-4 m, joints inside their ranges.
    const double off = angle_deg(s.gaze_point, s.target.start);
    EXPECT_GE(off, 3 - 0.01);
    EXPECT_LE(off, 15 + 0.01);
    EXPECT_GE(s.gaze_point.range_m, 0.8);
    EXPECT_LE(s.gaze_point.range_m, 4);
    EXPECT_LE(std::abs(s.pan_deg), 55);
    EXPECT_LE(std::abs(s.tilt_deg), 27);
    EXPECT_LE(std::abs(s.version_deg + s.vergence_deg / 2), 25);
    EXPECT_LE(std::abs(s.version_deg - s.vergence_deg / 2), 25);
    EXPECT_GT(s.vergence_deg, 0);

    // Distractors: farther than 1.3x the target at t = 0, nearer than the background, never
    // covering its centre; the occluder: nearer than the target, smaller than its view, covering
    // its centre <= 0.3 s.
    const std::size_t distractors = s.objects.size() - (s.has_occluder ? 1 : 0);
    EXPECT_LE(distractors, 3u);
    with_distractors += distractors > 0;
    for (std::size_t k = 0; k < distractors; ++k) {
      EXPECT_GE(s.objects[k].start.range_m, 1.3 * s.target.start.range_m);
      EXPECT_LT(s.objects[k].start.range_m, s.background_distance_m);
      EXPECT_NE(s.objects[k].texture, s.target.texture);
      EXPECT_EQ(occlusion_s(s, s.objects[k], o.geometry, 0.01), 0) << s.name << " " << k;
    }
    if (s.has_occluder) {
      ++with_occluder;
      const SuiteObject& occ = s.objects.back();
      EXPECT_EQ(occ.name, "occluder");
      const double covered = occlusion_s(s, occ, o.geometry);
      EXPECT_GT(covered, 0);
      EXPECT_LE(covered, 0.3);
      // It enters (a step from behind the head), crosses (a ramp), and leaves.
      ASSERT_EQ(occ.changes.size(), 3u);
      EXPECT_TRUE(occ.changes[0].is_step());
      EXPECT_FALSE(occ.changes[1].is_step());
      EXPECT_TRUE(occ.changes[2].is_step());
      EXPECT_EQ(occ.changes[2].azimuth_deg, occ.start.azimuth_deg);
      EXPECT_GE(occ.changes[0].start_s, o.occluder_clear_s);
      // No camera sees it while the head acquires; it is seen while it crosses.
      EXPECT_FALSE(seen_while_acquiring(s, occ, o));
      SuiteOptions whole_run = o;
      whole_run.occluder_clear_s = s.duration_s;
      EXPECT_TRUE(seen_while_acquiring(s, occ, whole_run));
      const double t_c = 0.5 * (occ.changes[1].start_s + occ.changes[1].end_s);
      const Direction tc = nominal_at(s.target, t_c);
      EXPECT_LT(occ.start.range_m, tc.range_m);
      EXPECT_LT(occ.width_m / occ.start.range_m, s.target.width_m / tc.range_m);
      EXPECT_LT(occ.height_m / occ.start.range_m, s.target.height_m / tc.range_m);
    }
    EXPECT_FALSE(s.description.empty());
  }
  std::cout << kScenarios << " scenarios: jumps in " << with_jumps << ", occluder in "
            << with_occluder << ", distractors in " << with_distractors << ", pursuit in "
            << pursuit << ", depth changes " << with_depth_change << "\n";
  // About 60 % with jumps, about 30 % with an occluder (a binomial's 4 sigma about 0.14 and 0.13).
  EXPECT_NEAR(with_jumps / double(kScenarios), 0.6, 0.14);
  EXPECT_NEAR(with_occluder / double(kScenarios), 0.3, 0.13);
  EXPECT_GT(with_distractors, kScenarios / 2);
  EXPECT_GT(pursuit, kScenarios / 2);
}

TEST(ScenarioSuite, WritesAndReadsASuite) {
  const std::string dir = (std::filesystem::temp_directory_path() / "fovea-suite-test").string();
  std::filesystem::remove_all(dir);
  write_suite(dir, kSeed, 4);
  const std::vector<SuiteEntry> entries = read_suite(dir);
  ASSERT_EQ(entries.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const SuiteScenario s = make_scenario(kSeed, i);
    EXPECT_EQ(entries[i].index, i);
    EXPECT_EQ(entries[i].seed, s.seed);
    EXPECT_DOUBLE_EQ(entries[i].duration_s, s.duration_s);
    EXPECT_EQ(entries[i].description, s.description);
    std::ifstream in(dir + "/" + entries[i].file);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(text, scenario_xml(s));
  }
  // A bad row names the file, the line and the field; a missing scenario file too.
  std::ofstream(dir + "/suite.csv", std::ios::app) << "4,004.xml,12,x,\"bad\"\n";
  try {
    read_suite(dir);
    ADD_FAILURE() << "a bad duration was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("suite.csv:6: field 'duration_s' = 'x'"),
              std::string::npos)
        << e.what();
  }
  std::filesystem::remove(dir + "/001.xml");
  std::ofstream(dir + "/suite.csv", std::ios::trunc)
      << "index,file,seed,duration_s,description\n0,000.xml,1,6,\"a\"\n1,001.xml,2,7,\"b\"\n";
  try {
    read_suite(dir);
    ADD_FAILURE() << "a missing file was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("suite.csv:3: field 'file' = '001.xml': no such file"),
              std::string::npos)
        << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fovea::hal::sim
