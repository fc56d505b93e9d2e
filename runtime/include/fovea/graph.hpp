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
  /// <component restart_after_errors="N">: after N step errors in a row the component is
  /// re-created and configured again, its ports kept; 0 (the default): never.
  int restart_after_errors = 0;
  /// <component nice="N">: the component's own threads (the one that runs its triggered steps,
  /// its periodic thread) run at this nice value, [-20, 19]: a component that only feeds what
  /// people watch need not slow the control path on a machine with few cores. 0 (the default):
  /// the process's. Below 0 needs CAP_SYS_NICE. Short steps that run on Fast DDS's thread run at
  /// that thread's.
  int nice = 0;
  std::vector<ParamBinding> params;
  std::vector<PortBinding> inputs;
  std::vector<PortBinding> outputs;
  SourceLocation where;
};

/// What `fovea launch` does when a process of the graph exits.
enum class RestartPolicy {
  kNever,      ///< leave it stopped (the default)
  kOnFailure,  ///< start it again when it exits with a non-zero code or is killed by a signal
  kAlways,     ///< start it again whenever it exits
};

/// "never", "on-failure" or "always".
const char* to_string(RestartPolicy policy);

/// <process restart="..." restart_backoff_ms="..." max_restarts="...">.
struct RestartSpec {
  RestartPolicy policy = RestartPolicy::kNever;
  /// Wait before the first restart; doubled for each further restart in a row (capped by the
  /// supervisor), back to this once the process stays up.
  int backoff_ms = 500;
  /// Restarts in a row (without the process staying up in between) before launch gives up on it.
  int max_restarts = 10;
  SourceLocation where;  ///< the <process> element that set it; empty file when defaulted
};

struct ProcessSpec {
  std::string name;
  std::vector<ComponentSpec> components;
  RestartSpec restart;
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
  /// Fast DDS Discovery Servers, "IP:PORT[;IP:PORT...]" (the position in the list is the server's
  /// id, `fastdds discovery -i ID`); empty: multicast discovery (or FOVEA_DISCOVERY_SERVER).
  std::string discovery_server;
  /// DDS Security on: the folder of scripts/make-certs (absolute); empty: off. Each process
  /// authenticates as security_dir/<process>/ ("graph" when the whole graph runs in one).
  std::string security_dir;
  SourceLocation where;
};

/// Environment variable naming the Discovery Servers ("IP:PORT[;IP:PORT...]") of every fovea
/// participant, graphs' and tools', that is given none.
inline constexpr const char* kDiscoveryServerVariable = "FOVEA_DISCOVERY_SERVER";

/// One Fast DDS Discovery Server: where it listens and its id (`fastdds discovery -i ID`).
struct DiscoveryServer {
  std::string ip;  ///< IPv4, dotted quad
  int port = 0;
  int id = 0;
};

/// Parses "IP:PORT[;IP:PORT...]" (the form of ROS_DISCOVERY_SERVER: the position is the id).
/// Returns false with `error` saying what is wrong and what would be valid.
bool parse_discovery_servers(const std::string& text, std::vector<DiscoveryServer>& out,
                             std::string& error);

/// Empty when `ns` is a valid graph namespace ("" or segments of letters, digits and '_', not
/// starting with a digit, joined by '/'), else what is wrong with it.
std::string namespace_error(const std::string& ns);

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
  /// Prefix of every topic of the graph (port bindings, the clock, fovea/status), so that several
  /// instances share a DDS domain: "head2" makes fovea/head/stereo "head2/fovea/head/stereo".
  /// From <graph namespace="...">, or fovea run --namespace; empty: none.
  std::string topic_namespace;
  SourceLocation namespace_where;

  const ProcessSpec* find_process(const std::string& name) const;
  /// The DDS topic name of a topic written in the graph file: with the namespace in front.
  std::string resolve_topic(const std::string& topic) const {
    return topic_namespace.empty() ? topic : topic_namespace + "/" + topic;
  }
};

/// Reads `file` with `--arg` values, following includes and substituting $(arg name). Never throws
/// for bad input: problems go to `diagnostics` (all of them), and the result is then unusable.
GraphSpec read_graph(const std::string& file, const std::map<std::string, std::string>& args,
                     std::vector<Diagnostic>& diagnostics);

}  // namespace fovea
