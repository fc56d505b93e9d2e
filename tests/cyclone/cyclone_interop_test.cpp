// Cyclone DDS interop in the suite (issue 11 §4): a fovea graph (interop.xml: the simulated head
// and the disparity estimate) runs through the real loader and Fast DDS on loopback, and the
// Cyclone DDS program cyclone_interop (a separate process on Cyclone's C API, its types generated
// by idlc from idl/fovea/msg) reads its JointState and Disparity and commands its head. The
// program checks what it reads and that the head went where it was told; this side checks that
// the head received those commands and accepted all of them.
#include <gtest/gtest.h>

#include <chrono>
#include <string>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

constexpr int kDomain = 232;  // this brief's range is 230-239; Fast DDS's port mapping ends at 232

// Cyclone on loopback only: the lo interface, the peer 127.0.0.1 (unicast discovery: lo has no
// multicast), and participant indices so that the peers' unicast ports are the well-known ones.
constexpr const char* kCycloneLoopback =
    "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces></General>"
    "<Discovery><Peers><Peer address=\"127.0.0.1\"/></Peers>"
    "<ParticipantIndex>auto</ParticipantIndex></Discovery>";

TEST(CycloneInterop, ReadsStateAndDisparityAndCommandsTheSimulatedHead) {
  PluginRegistry registry;
  registry.load_dir(test::plugin_dir());
  std::vector<Diagnostic> diagnostics;
  const std::string file = std::string(FOVEA_SOURCE_DIR) + "/tests/cyclone/interop.xml";
  GraphSpec graph = read_graph(file, {}, diagnostics);
  const QosCatalog qos = read_qos_catalog(graph.dds.profiles_file, diagnostics);
  auto components = validate_graph(graph, registry, qos, "", diagnostics);
  for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
  ASSERT_TRUE(diagnostics.empty());
  test::TempDir out;
  RunOptions options;
  options.domain = kDomain;
  options.output_dir = out.path();
  GraphRunner runner(graph, components, "", options);
  runner.start();

  const auto t0 = std::chrono::steady_clock::now();
  const auto r = test::run_command(std::string("timeout -k 5 150 env CYCLONEDDS_URI='") + kCycloneLoopback +
                                   "' " + CYCLONE_INTEROP_BIN + " " + std::to_string(kDomain) +
                                   " --width 640 --timeout 90");
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << r.output << "cyclone_interop took " << took_s << " s\n";
  EXPECT_EQ(r.exit_code, 0) << r.output;

  runner.stop();
  const auto report = runner.report();
  const auto& head = report["components"]["head"];
  // Every command the program wrote is one sample on the head's input (reliable writer, loopback),
  // and each set pan and tilt within the limits: applied, none rejected or clamped.
  EXPECT_GT(head["received"].get<std::uint64_t>(), 0u) << report.dump(2);
  EXPECT_EQ(report["metrics"]["rejected_commands"].get<double>(), 0) << report.dump(2);
  EXPECT_EQ(report["metrics"]["clamped_commands"].get<double>(), 0) << report.dump(2);
  EXPECT_GT(report["components"]["disparity"]["published"].get<std::uint64_t>(), 0u);
}

}  // namespace
}  // namespace fovea
