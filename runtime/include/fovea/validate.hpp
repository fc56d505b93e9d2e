#pragma once
// Checks a graph against the plug-ins' declarations before anything starts, and resolves each
// component's parameters and port bindings.

#include <map>
#include <set>
#include <string>
#include <vector>

#include "fovea/graph.hpp"
#include "fovea/loader.hpp"

namespace fovea {

/// The Fast DDS profile names a profiles file defines, by kind.
struct QosCatalog {
  std::set<std::string> participant;
  std::set<std::string> data_writer;
  std::set<std::string> data_reader;
  std::set<std::string> topic;
};

/// Reads the profile names in a Fast DDS XML profiles file (empty path: an empty catalog).
QosCatalog read_qos_catalog(const std::string& file, std::vector<Diagnostic>& diagnostics);

struct ResolvedPort {
  const PortSpec* spec = nullptr;
  int index = -1;          ///< in declaration order
  std::string topic;       ///< empty: declared but not bound in the graph
  std::string qos;
};

struct ResolvedComponent {
  std::string process;
  std::string name;
  const Plugin* plugin = nullptr;
  std::map<std::string, ParamValue> params;  ///< every declared parameter, given or default
  std::vector<ResolvedPort> inputs;          ///< one per declared input
  std::vector<ResolvedPort> outputs;         ///< one per declared output
  double rate_hz = 0;                        ///< periodic components
  int restart_after_errors = 0;              ///< ComponentSpec::restart_after_errors
  int nice = 0;                              ///< ComponentSpec::nice
  SourceLocation where;
};

/// Every error in the graph, with its line (nothing is reported only "first"). On success returns
/// the resolved components of `process` (all processes when empty).
std::vector<ResolvedComponent> validate_graph(const GraphSpec& graph, const PluginRegistry& plugins,
                                              const QosCatalog& qos, const std::string& process,
                                              std::vector<Diagnostic>& diagnostics);

}  // namespace fovea
