#pragma once
// What each OS process of a graph writes and reads on DDS: the topics its DDS Security permissions
// must grant. `fovea access` prints it and scripts/make-certs --graph grants exactly that to each
// process's identity; before a secured process opens anything, the runtime checks its permissions
// document against it, so a topic the permissions leave out is named with its graph line instead of
// a writer Fast DDS refuses to create.

#include <string>
#include <vector>

#include "fovea/graph.hpp"

namespace fovea {

/// One DDS endpoint a process opens: its topic and why it is there.
struct TopicUse {
  std::string topic;  ///< the DDS topic name, namespace in front (or a topic expression)
  std::string what;   ///< "component 'tracker' output 'command'", "the runtime's component status"
  SourceLocation where;
};

/// Every DDS endpoint the runtime opens for one OS process of a graph.
struct ProcessAccess {
  std::string process;   ///< empty: the whole graph in one OS process
  std::string identity;  ///< what it authenticates as (security_identity)
  std::vector<TopicUse> publish;
  std::vector<TopicUse> subscribe;
};

/// `process` of a valid graph (read_graph without diagnostics), or all of it for "". Besides the
/// components' bindings: the runtime's status (fovea/status, written); in lockstep the graph's
/// clock (read by every OS process) and its ready topic (<clock topic>/ready: written by each
/// process but the simulator's, read by the simulator's; runner.cpp); with <dds statistics="on">
/// Fast DDS's statistics topics (written, as the expression `_fastdds_statistics_*`).
ProcessAccess process_access(const GraphSpec& graph, const std::string& process);

/// The process that writes the graph's clock (a lockstep graph's simulator), or "" if none does.
std::string clock_writer_process(const GraphSpec& graph);

}  // namespace fovea
