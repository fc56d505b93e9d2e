// Every class of graph error is reported at its line, all of them at once.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <regex>

#include "fovea/access.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

struct Expectation {
  int line;
  std::string text;
};

// Each broken graph marks the errors it must produce with <!-- expect: TEXT --> on the line the
// error must be reported at.
std::vector<Expectation> expectations(const std::string& file) {
  std::vector<Expectation> out;
  std::ifstream in(file);
  std::string line;
  const std::regex marker(R"(<!-- expect: (.*) -->)");
  for (int n = 1; std::getline(in, line); ++n) {
    std::smatch m;
    if (std::regex_search(line, m, marker)) out.push_back({n, m[1]});
  }
  return out;
}

class BrokenGraph : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() {
    registry_ = new PluginRegistry();
    test::load_plugins(*registry_);
  }
  static void TearDownTestSuite() { delete registry_; }
  static PluginRegistry* registry_;
};
PluginRegistry* BrokenGraph::registry_ = nullptr;

TEST_P(BrokenGraph, ReportsEveryErrorAtItsLine) {
  const std::string file = test::graphs_dir() + "/broken/" + GetParam();
  std::vector<Diagnostic> diagnostics;
  GraphSpec graph = read_graph(file, {}, diagnostics);
  if (diagnostics.empty()) validate_graph(graph, *registry_, {}, "", diagnostics);
  const auto expected = expectations(file);
  ASSERT_FALSE(expected.empty()) << file << " has no expect markers";
  std::string all;
  for (const auto& d : diagnostics) all += "  " + d.str() + "\n";
  EXPECT_EQ(diagnostics.size(), expected.size()) << "diagnostics:\n" << all;
  for (const auto& e : expected) {
    const std::string prefix = file + ":" + std::to_string(e.line) + ": ";
    const bool found =
        std::any_of(diagnostics.begin(), diagnostics.end(), [&](const Diagnostic& d) {
          const std::string s = d.str();
          return s.rfind(prefix, 0) == 0 && s.find(e.text) != std::string::npos;
        });
    EXPECT_TRUE(found) << "expected at line " << e.line << ": " << e.text << "\ngot:\n" << all;
  }
}

INSTANTIATE_TEST_SUITE_P(Graphs, BrokenGraph,
                         ::testing::Values("syntax.xml", "params.xml", "missing_param.xml",
                                           "plugins_ports.xml", "topics.xml", "structure.xml",
                                           "vision_params.xml", "heads.xml", "restart.xml"),
                         [](const auto& info) {
                           std::string n = info.param;
                           return n.substr(0, n.find('.'));
                         });

TEST(Graph, RestartPolicies) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"xml(<graph name="g">
  <arg name="policy" default="on-failure"/>
  <process name="a" restart="$(arg policy)" restart_backoff_ms="250" max_restarts="3">
    <component name="probe" plugin="test_periodic_probe" restart_after_errors="5" nice="7"/>
  </process>
  <process name="b">
    <component name="probe_b" plugin="test_periodic_probe"/>
  </process>
</graph>)xml");
  std::vector<Diagnostic> diagnostics;
  GraphSpec g = read_graph(file, {{"policy", "always"}}, diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.front().str();
  const ProcessSpec* a = g.find_process("a");
  const ProcessSpec* b = g.find_process("b");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->restart.policy, RestartPolicy::kAlways);
  EXPECT_EQ(a->restart.backoff_ms, 250);
  EXPECT_EQ(a->restart.max_restarts, 3);
  EXPECT_EQ(a->restart.where.line, 3);
  EXPECT_EQ(a->components.at(0).restart_after_errors, 5);
  EXPECT_EQ(a->components.at(0).nice, 7);
  EXPECT_EQ(b->restart.policy, RestartPolicy::kNever);  // the defaults
  EXPECT_EQ(b->restart.backoff_ms, 500);
  EXPECT_EQ(b->restart.max_restarts, 10);
  EXPECT_EQ(b->components.at(0).restart_after_errors, 0);
  EXPECT_EQ(b->components.at(0).nice, 0);
  EXPECT_STREQ(to_string(RestartPolicy::kOnFailure), "on-failure");

  // An included file may add components to a process, not change how it is supervised.
  dir.write("inc.xml", R"xml(<graph name="inc">
  <process name="a" restart="never">
    <component name="probe_c" plugin="test_periodic_probe"/>
  </process>
</graph>)xml");
  const std::string top = dir.write("top.xml", R"xml(<graph name="top">
  <process name="a" restart="always">
    <component name="probe" plugin="test_periodic_probe"/>
  </process>
  <include file="inc.xml"/>
</graph>)xml");
  diagnostics.clear();
  read_graph(top, {}, diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_EQ(diagnostics[0].str(), dir.path() + "/inc.xml:2: process 'a': restart attributes belong where the process is first declared (" + top + ":2)");
}

TEST(Graph, ArgsSubstituteAndIncludesMerge) {
  std::vector<Diagnostic> diagnostics;
  GraphSpec g =
      read_graph(test::graphs_dir() + "/with_include.xml", {{"use_second", "true"}}, diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.front().str();
  ASSERT_EQ(g.processes.size(), 2u);
  const ProcessSpec* sink = g.find_process("sink");
  ASSERT_NE(sink, nullptr);
  ASSERT_EQ(sink->components.size(), 2u);
  EXPECT_EQ(sink->components[0].name, "sink_inc");
  EXPECT_EQ(sink->components[1].name, "sink_second");
  EXPECT_EQ(sink->components[1].inputs[0].topic, "fovea/test/stereo");
  EXPECT_NE(sink->components[1].where.file.find("included_sink.xml"), std::string::npos);

  diagnostics.clear();
  g = read_graph(test::graphs_dir() + "/with_include.xml", {{"use_second", "false"}}, diagnostics);
  ASSERT_TRUE(diagnostics.empty());
  EXPECT_EQ(g.find_process("sink")->components.size(), 1u);
}

TEST(Graph, ConditionsSelectComponentsParamsAndPorts) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="g">
  <arg name="hal" default="sim"/>
  <process name="p">
    <component name="head" plugin="test_pattern_camera" if="$(arg hal)==sim">
      <param name="fps" value="60" unless="$(arg hal)!=sim"/>
      <output port="stereo" topic="sim/stereo" if="$(arg hal)==sim"/>
    </component>
    <component name="head" plugin="test_image_sink" if="$(arg hal)==real">
      <input port="stereo" topic="real/stereo" external="true"/>
    </component>
    <component name="x" plugin="test_image_sink" if="maybe"/>
  </process>
</graph>
)");
  for (const char* hal : {"sim", "real"}) {
    std::vector<Diagnostic> diagnostics;
    GraphSpec g = read_graph(file, {{"hal", hal}}, diagnostics);
    ASSERT_EQ(diagnostics.size(), 1u);
    EXPECT_EQ(diagnostics[0].str(),
              file + ":11: if = 'maybe' is not a condition (true, false, A==B or A!=B)");
    const auto& comps = g.processes.at(0).components;
    ASSERT_EQ(comps.size(), 1u) << hal;
    EXPECT_EQ(comps[0].name, "head");
    if (std::string(hal) == "sim") {
      EXPECT_EQ(comps[0].plugin, "test_pattern_camera");
      ASSERT_EQ(comps[0].params.size(), 1u);
      EXPECT_EQ(comps[0].outputs.at(0).topic, "sim/stereo");
    } else {
      EXPECT_EQ(comps[0].plugin, "test_image_sink");
    }
  }
}

TEST(Graph, UnknownAndMissingArgsAreErrors) {
  test::TempDir dir;
  const std::string file = dir.write("g.xml", R"(<graph name="g">
  <arg name="hal"/>
  <process name="p"/>
</graph>
)");
  std::vector<Diagnostic> diagnostics;
  read_graph(file, {}, diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_EQ(diagnostics[0].str(),
            file + ":2: arg 'hal' has no default and was not given; pass --arg hal=VALUE");

  diagnostics.clear();
  read_graph(file, {{"hal", "sim"}, {"hall", "real"}}, diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_EQ(diagnostics[0].str(), file + ":1: --arg: unknown arg 'hall'; declared args: hal");
}

TEST(Graph, IncludeCyclesAreErrors) {
  test::TempDir dir;
  dir.write("a.xml", "<graph name=\"a\">\n  <include file=\"b.xml\"/>\n</graph>\n");
  const std::string b =
      dir.write("b.xml", "<graph name=\"b\">\n  <include file=\"a.xml\"/>\n</graph>\n");
  std::vector<Diagnostic> diagnostics;
  read_graph(dir.path() + "/a.xml", {}, diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_EQ(diagnostics[0].where.file, b);
  EXPECT_EQ(diagnostics[0].where.line, 2);
  EXPECT_NE(diagnostics[0].message.find("include cycle"), std::string::npos);
}

// Reproduced through tests/fuzz/graph_fuzz: a path the system refuses (a name longer than
// NAME_MAX) threw std::filesystem::filesystem_error out of read_graph, which never throws.
TEST(Graph, PathsTheSystemRefusesAreErrorsNotExceptions) {
  test::TempDir dir;
  const std::string long_name(300, 'a');
  const std::string file = dir.write(
      "g.xml", "<graph name=\"g\">\n  <include file=\"" + long_name + ".xml\"/>\n  <dds profiles=\"" +
                   long_name + ".xml\"/>\n  <include file=\"g.xml/inner.xml\"/>\n</graph>\n");
  std::vector<Diagnostic> diagnostics;
  EXPECT_NO_THROW(read_graph(file, {}, diagnostics));
  std::string all;
  for (const auto& d : diagnostics) all += d.str() + "\n";
  ASSERT_EQ(diagnostics.size(), 3u) << all;
  EXPECT_EQ(diagnostics[0].str(), file + ":2: graph file '" + dir.path() + "/" + long_name +
                                      ".xml' cannot be read: File name too long");
  EXPECT_EQ(diagnostics[1].str(), file + ":3: <dds> profiles file '" + dir.path() + "/" + long_name +
                                      ".xml' cannot be read: File name too long");
  EXPECT_EQ(diagnostics[2].where.line, 4) << all;
  EXPECT_NE(diagnostics[2].message.find("g.xml/inner.xml'"), std::string::npos) << all;
  diagnostics.clear();
  EXPECT_NO_THROW(read_graph(dir.path() + "/" + long_name + ".xml", {}, diagnostics));
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_NE(diagnostics[0].message.find("cannot be read: File name too long"), std::string::npos);
}

TEST(Graph, ValidGraphResolvesDefaultsAndSelectsAProcess) {
  PluginRegistry registry;
  test::load_plugins(registry);
  std::vector<Diagnostic> diagnostics;
  GraphSpec g = read_graph(test::graphs_dir() + "/pipeline.xml", {{"fps", "60"}}, diagnostics);
  auto all = validate_graph(g, registry, {}, "", diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.front().str();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_DOUBLE_EQ(all[0].rate_hz, 60);
  EXPECT_EQ(std::get<std::int64_t>(all[0].params.at("width")), 640);  // the default
  EXPECT_EQ(all[1].inputs[0].topic, "fovea/test/stereo");

  auto sink_only = validate_graph(g, registry, {}, "sink", diagnostics);
  ASSERT_EQ(sink_only.size(), 1u);
  EXPECT_EQ(sink_only[0].name, "sink");

  validate_graph(g, registry, {}, "vision", diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_NE(diagnostics[0].message.find(
                "--process 'vision' is not in graph 'pipeline'; its processes: cam, sink"),
            std::string::npos);
}

TEST(Graph, QosProfilesAreCheckedByName) {
  test::TempDir dir;
  const std::string profiles = dir.write("qos.xml", R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="fast_images"><qos><reliability><kind>BEST_EFFORT</kind></reliability></qos></data_writer>
  </profiles>
</dds>
)");
  const std::string file = dir.write("g.xml", R"(<graph name="g">
  <dds profiles="qos.xml"/>
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <output port="stereo" topic="t" qos="fast_image"/>
    </component>
  </process>
</graph>
)");
  PluginRegistry registry;
  test::load_plugins(registry);
  std::vector<Diagnostic> diagnostics;
  GraphSpec g = read_graph(file, {}, diagnostics);
  ASSERT_TRUE(diagnostics.empty());
  EXPECT_EQ(g.dds.profiles_file, profiles);
  const QosCatalog qos = read_qos_catalog(g.dds.profiles_file, diagnostics);
  validate_graph(g, registry, qos, "", diagnostics);
  ASSERT_EQ(diagnostics.size(), 1u);
  EXPECT_EQ(
      diagnostics[0].str(),
      file + ":5: component 'camera': QoS profile 'fast_image' is not a data_writer profile in " +
          profiles + "; data_writer profiles: fast_images");
}

// What each process's DDS Security permissions must grant (fovea access, scripts/make-certs
// --graph): the components' bindings and the runtime's own endpoints, namespace in front.
std::vector<std::string> topics(const std::vector<TopicUse>& uses) {
  std::vector<std::string> out;
  for (const auto& u : uses) {
    if (std::find(out.begin(), out.end(), u.topic) == out.end()) out.push_back(u.topic);
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Graph, AccessListsEveryTopicEachProcessOpens) {
  std::vector<Diagnostic> diagnostics;
  const std::string file = std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml";
  GraphSpec g = read_graph(file, {{"clock", "lockstep"}}, diagnostics);
  ASSERT_TRUE(diagnostics.empty()) << diagnostics.front().str();
  g.topic_namespace = "h2";
  EXPECT_EQ(clock_writer_process(g), "head");

  const ProcessAccess head = process_access(g, "head");
  EXPECT_EQ(head.identity, "head");
  EXPECT_EQ(topics(head.publish),
            (std::vector<std::string>{"h2/fovea/clock", "h2/fovea/head/joint_state",
                                      "h2/fovea/head/stereo", "h2/fovea/sim/ground_truth",
                                      "h2/fovea/status"}));
  // The simulator's process reads the other processes' ready handshake.
  EXPECT_EQ(topics(head.subscribe),
            (std::vector<std::string>{"h2/fovea/clock", "h2/fovea/clock/ready",
                                      "h2/fovea/head/joint_command"}));
  const ProcessAccess vision = process_access(g, "vision");
  const auto vision_publish = topics(vision.publish);
  EXPECT_TRUE(
      std::binary_search(vision_publish.begin(), vision_publish.end(), "h2/fovea/clock/ready"));
  EXPECT_TRUE(std::binary_search(vision_publish.begin(), vision_publish.end(),
                                 "h2/fovea/head/joint_command"));
  EXPECT_FALSE(std::binary_search(vision_publish.begin(), vision_publish.end(),
                                  "h2/fovea/head/joint_state"));
  const auto vision_subscribe = topics(vision.subscribe);
  EXPECT_TRUE(
      std::binary_search(vision_subscribe.begin(), vision_subscribe.end(), "h2/fovea/clock"));
  EXPECT_FALSE(
      std::binary_search(vision_subscribe.begin(), vision_subscribe.end(), "h2/fovea/clock/ready"));
  // Each binding at its line, the runtime's endpoints at the element that causes them.
  for (const auto& u : vision.subscribe) {
    EXPECT_EQ(u.where.file, file) << u.topic;
    EXPECT_GT(u.where.line, 0) << u.topic << " (" << u.what << ")";
  }

  // All in one OS process: everything either process opens, and no ready handshake.
  const ProcessAccess all = process_access(g, "");
  EXPECT_EQ(all.identity, "graph");
  auto both = topics(head.publish);
  for (const auto& t : vision_publish) both.push_back(t);
  std::sort(both.begin(), both.end());
  both.erase(std::unique(both.begin(), both.end()), both.end());
  both.erase(std::find(both.begin(), both.end(), "h2/fovea/clock/ready"));
  EXPECT_EQ(topics(all.publish), both);

  // On the system clock there is no clock to read; with statistics, Fast DDS's topics are written.
  g = read_graph(file, {}, diagnostics);
  g.dds.statistics = true;
  const auto realtime = process_access(g, "vision");
  EXPECT_EQ(
      std::count_if(realtime.subscribe.begin(), realtime.subscribe.end(),
                    [](const TopicUse& u) { return u.topic.find("clock") != std::string::npos; }),
      0);
  EXPECT_EQ(realtime.publish.back().topic, "_fastdds_statistics_*");
}

}  // namespace
}  // namespace fovea
