#pragma once
// A component graph read from XML: processes of components, their parameters and topic bindings,
// each element remembered with the file and line it came from.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace fovea {

struct SourceLocation {
  std::string file;
  int line = 0;
  std::string str() const { return file + ":" + std::to_string(line); }
};

/// One error a user can fix, reported as "FILE:LINE: message".
struct Diagnostic {
  SourceLocation where;
  std::string message;
  std::string str() const { return where.file.empty() ? message : where.str() + ": " + message; }
};

struct ParamBinding {
  std::string name;
  std::string value;
  SourceLocation where;
};

struct PortBinding {
  std::string port;
  std::string topic;
  std::string qos;        ///< Fast DDS XML profile name, or empty for fovea's defaults
  bool external = false;  ///< inputs: the topic is written outside this graph
  SourceLocation where;
};

struct ComponentSpec {
  std::string name;
  std::string plugin;
  std::vector<ParamBinding> params;
  std::vector<PortBinding> inputs;
  std::vector<PortBinding> outputs;
  SourceLocation where;
};

struct ProcessSpec {
  std::string name;
  std::vector<ComponentSpec> components;
  SourceLocation where;
};

struct ArgSpec {
  std::string name;
  std::optional<std::string> default_value;
  std::string doc;
  std::vector<std::string> choices;  ///< <arg choices="a b">: the only values allowed; empty: any
  SourceLocation where;
};

struct ClockSpec {
  std::string source = "system";  ///< "system", or "topic": ClockTick samples from a simulator
  std::string topic = "fovea/clock";
  SourceLocation where;
};

struct DdsSpec {
  std::string profiles_file;         ///< Fast DDS XML profiles (QoS, transports, DDS Security)
  std::string participant_profile;   ///< participant profile name in that file, or empty
  bool statistics = false;           ///< Fast DDS statistics topics on (for Fast DDS Monitor)
  /// DDS Security on: the folder of scripts/make-certs (absolute); empty: off. Each process
  /// authenticates as security_dir/<process>/ ("graph" when the whole graph runs in one).
  std::string security_dir;
  SourceLocation where;
};

/// The identity a process of a secured graph authenticates as: its name, or "graph" for a whole
/// graph in one OS process.
inline std::string security_identity(const std::string& process) {
  return process.empty() ? "graph" : process;
}

struct GraphSpec {
  std::string name;
  std::string file;
  std::vector<ArgSpec> args;       ///< of the top-level file
  std::map<std::string, std::string> arg_values;  ///< resolved values of the top-level args
  ClockSpec clock;
  DdsSpec dds;
  std::vector<ProcessSpec> processes;

  const ProcessSpec* find_process(const std::string& name) const;
};

/// Reads `file` with `--arg` values, following includes and substituting $(arg name). Never throws
/// for bad input: problems go to `diagnostics` (all of them), and the result is then unusable.
GraphSpec read_graph(const std::string& file, const std::map<std::string, std::string>& args,
                     std::vector<Diagnostic>& diagnostics);

}  // namespace fovea
