// Runs a graph file to its end (the simulated head's scenario requests the shutdown) through the
// real loader and DDS, and returns the run report. Shared by the closed-loop tests.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea::test {

/// `args` with the simulated camera made ideal: frames delivered at their exposure, none lost.
inline std::map<std::string, std::string> ideal_camera(std::map<std::string, std::string> args) {
  args["camera_latency_ms"] = "0";
  args["camera_jitter_ms"] = "0";
  args["camera_drop_rate"] = "0";
  return args;
}

inline nlohmann::json run_to_end(const std::string& file,
                                 const std::map<std::string, std::string>& args, int domain,
                                 const std::string& output_dir) {
  PluginRegistry registry;
  test::load_plugins(registry);
  std::vector<Diagnostic> diagnostics;
  GraphSpec graph = read_graph(file, args, diagnostics);
  auto rc = validate_graph(graph, registry, {}, "", diagnostics);
  for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
  if (!diagnostics.empty()) return {};
  RunOptions o;
  o.domain = domain;
  o.output_dir = output_dir;
  GraphRunner runner(graph, rc, "", o);
  runner.start();
  const auto t0 = std::chrono::steady_clock::now();
  while (runner.shutdown_requested().empty() &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(300)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  runner.stop();
  return runner.report();
}

}  // namespace fovea::test
