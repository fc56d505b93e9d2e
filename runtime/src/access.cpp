#include "fovea/access.hpp"

namespace fovea {

std::string clock_writer_process(const GraphSpec& graph) {
  for (const auto& p : graph.processes) {
    for (const auto& c : p.components) {
      for (const auto& b : c.outputs) {
        if (b.topic == graph.clock.topic) return p.name;
      }
    }
  }
  return "";
}

ProcessAccess process_access(const GraphSpec& graph, const std::string& process) {
  ProcessAccess access;
  access.process = process;
  access.identity = security_identity(process);
  for (const auto& p : graph.processes) {
    if (!process.empty() && p.name != process) continue;
    for (const auto& c : p.components) {
      const std::string who = "component '" + c.name + "'";
      for (const auto& b : c.inputs) {
        access.subscribe.push_back(
            {graph.resolve_topic(b.topic), who + " input '" + b.port + "'", b.where});
      }
      for (const auto& b : c.outputs) {
        access.publish.push_back(
            {graph.resolve_topic(b.topic), who + " output '" + b.port + "'", b.where});
      }
    }
  }
  // The runtime's own endpoints (runner.cpp), at the graph element that causes them (the status:
  // at <dds>, where a secured graph turns security on).
  access.publish.push_back(
      {graph.resolve_topic("fovea/status"), "the runtime's component status", graph.dds.where});
  if (graph.clock.source == "topic") {
    const std::string clock = graph.resolve_topic(graph.clock.topic);
    access.subscribe.push_back(
        {clock, "the runtime's graph clock (<clock source=\"topic\">)", graph.clock.where});
    // Across OS processes each but the simulator's says on <clock>/ready that it sees every
    // endpoint (also when the clock comes from outside the graph: fovea replay --lockstep), and
    // the simulator's waits for them; one OS process has nobody to wait for.
    if (!process.empty()) {
      const TopicUse ready{clock + "/ready",
                           "the lockstep ready handshake (<clock source=\"topic\">)",
                           graph.clock.where};
      (process == clock_writer_process(graph) ? access.subscribe : access.publish).push_back(ready);
    }
  }
  if (graph.dds.statistics) {
    access.publish.push_back({"_fastdds_statistics_*",
                              "Fast DDS's statistics (<dds statistics=\"on\">)", graph.dds.where});
  }
  return access;
}

}  // namespace fovea
