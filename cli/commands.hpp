#pragma once
// The fovea CLI's subcommands. Each returns the process exit code.

#include <signal.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace fovea {
class PluginRegistry;
struct GraphSpec;
struct ResolvedComponent;
}

namespace fovea::cli {

struct CommonOptions {
  std::vector<std::string> plugin_dirs;  ///< extra plug-in folders, searched after the default one
};

/// Loads the plug-ins of the default folder, then those of the folders in FOVEA_PLUGIN_PATH
/// (colon-separated), then those of --plugin-path.
void load_plugins(const CommonOptions& common, PluginRegistry& registry);

struct RunArgs {
  std::string graph;
  std::string process;
  std::map<std::string, std::string> args;
  double for_s = -1;  ///< < 0: until SIGINT or SIGTERM
  std::string report;
  std::string output_dir;
  int domain = 0;
  std::string dds_statistics;  ///< "on" / "off": overrides the graph's <dds statistics>; empty: the graph's
  std::optional<std::string> topic_namespace;  ///< overrides the graph's <graph namespace>
  std::string discovery_server;  ///< overrides the graph's <dds discovery_server>; empty: the graph's
  /// >= 0: once every component is configured and active, "ready\n" is written to this file
  /// descriptor and it is closed (how `fovea launch` knows a process started).
  int ready_fd = -1;
};

/// Adds --discovery-server IP:PORT[;IP:PORT...] to a tool's command: it checks the value and sets
/// FOVEA_DISCOVERY_SERVER for this process, which every observer of the tool then uses.
void add_discovery_server_option(CLI::App* command);

/// Blocks SIGINT and SIGTERM in this thread, before any other thread exists, so that every DDS and
/// component thread inherits the mask and the caller alone takes them (sigtimedwait on the set
/// returned) and shuts down in order.
sigset_t block_shutdown_signals();

int run_graph(const CommonOptions& common, const RunArgs& run);

/// Reads and validates a graph (`process` only, or all when empty); prints every problem and
/// returns false if there was any. What `run`, `check` and `launch` do before starting anything.
/// `topic_namespace` overrides the graph's <graph namespace> (fovea run --namespace).
bool load_graph(const PluginRegistry& registry, const std::string& file, const std::string& process,
                const std::map<std::string, std::string>& args, GraphSpec& graph,
                std::vector<ResolvedComponent>& components,
                const std::optional<std::string>& topic_namespace = std::nullopt);

struct LaunchArgs {
  std::string graph;
  std::map<std::string, std::string> args;
  int domain = 0;
  double for_s = -1;    ///< < 0: until SIGINT or SIGTERM
  std::string log_dir;  ///< empty: a fresh folder (default_log_dir)
  double grace_s = 10;  ///< SIGINT, then SIGKILL after this long
};

/// fovea launch: starts every process of the graph as a child `fovea run --process P`, all or
/// none, and supervises them by their restart policies (launch.cpp).
int launch_graph(const CommonOptions& common, const LaunchArgs& launch);
int check_graph(const CommonOptions& common, const std::string& graph, const std::string& process,
                const std::map<std::string, std::string>& args);
struct AccessArgs {
  std::string graph;
  std::string process;  ///< empty: every process, and the whole graph in one ("graph")
  std::map<std::string, std::string> args;
  std::optional<std::string> topic_namespace;
};

/// fovea access: the DDS topics each identity of a graph publishes and subscribes to, one line
/// each ("IDENTITY publish|subscribe TOPIC  # why (FILE:LINE)"): what scripts/make-certs --graph
/// grants, and what a secured process's permissions are checked against (fovea/access.hpp).
int print_access(const CommonOptions& common, const AccessArgs& access);
int list_plugins(const CommonOptions& common, const std::string& name);

struct CalibrateArgs {
  std::string left, right;  ///< glob patterns of the chessboard images
  std::string board;        ///< "COLSxROWS" inner corners
  double square_m = 0;
  std::string out;
};

/// fovea calibrate: stereo calibration from chessboard pairs to OpenCV YAML.
int calibrate(const CalibrateArgs& args);
/// Parses "COLSxROWS" (each >= 2).
bool parse_board(const std::string& text, int& cols, int& rows);

/// fovea status: listens to fovea/status on `domain` for `for_s` seconds and prints the latest
/// status of every component seen.
/// With a namespace, the status of that graph instance (NS/fovea/status).
int show_status(int domain, double for_s, const std::string& topic_namespace,
                const std::string& security);
/// Adds `experiment disparity-sweep | disparity-timing | disparity-at | scenario-suite | suite-run`
/// to `app` (experiment.cpp).
/// They run from CLI11 callbacks during parsing and end it with their exit code: 0, 1 when the
/// experiment itself fails, 2 for bad input (one line naming the option and value, no files left).
void add_experiment_commands(CLI::App& app, const CommonOptions& common);
/// Adds `experiment soak` (soak.cpp) to the `experiment` subcommand: a graph under fovea launch
/// for minutes on the system clock; RSS, drops and loop metrics, CSV and PNG.
void add_soak_command(CLI::App& experiment, const CommonOptions& common);
/// Adds `record` (record.cpp) and `replay` (replay.cpp): MCAP files of a domain's topics.
void add_record_command(CLI::App& app);
void add_replay_command(CLI::App& app);

/// Parses "k=v" strings; on a malformed one prints an error and returns false.
bool parse_args(const std::vector<std::string>& pairs, std::map<std::string, std::string>& out);

}  // namespace fovea::cli
