// fovea: run, check and inspect component graphs.
#include <CLI/CLI.hpp>

#include "bridge.hpp"
#include "fovea/graph.hpp"
#include "commands.hpp"
#include "crash_report.hpp"
#include "topic_tools.hpp"

namespace fovea::cli {
/// Adds `shm-clean` (shm_clean.cpp); it ends parsing with its exit code.
void add_shm_clean_command(CLI::App& app);
}  // namespace fovea::cli

int main(int argc, char** argv) {
  fovea::cli::install_crash_report();
  CLI::App app{"fovea: active vision for robotic stereo heads, built from plug-in components on DDS"};
  app.require_subcommand(1);
  fovea::cli::CommonOptions common;
  app.add_option("--plugin-path", common.plugin_dirs, "extra folder of plug-in libraries (repeatable)");

  fovea::cli::RunArgs run;
  std::vector<std::string> run_args;
  auto* run_cmd = app.add_subcommand("run", "run a graph (all its processes in this OS process, or one)");
  run_cmd->add_option("graph", run.graph, "graph XML file")->required();
  run_cmd->add_option("--process", run.process, "run only this process of the graph");
  run_cmd->add_option("--arg", run_args, "set a graph arg: name=value (repeatable)");
  run_cmd->add_option("--for", run.for_s, "stop after this many seconds (default: until SIGINT/SIGTERM)")
      ->check(CLI::PositiveNumber);
  run_cmd->add_option("--report", run.report, "write a JSON report of counts, latencies and metrics");
  run_cmd->add_option("--output", run.output_dir, "folder for files components write (default: the report's folder, or ./out)");
  run_cmd->add_option("--domain", run.domain, "DDS domain id")->check(CLI::Range(0, 232));
  run_cmd->add_option("--dds-statistics", run.dds_statistics,
                      "on: publish Fast DDS statistics topics for Fast DDS Monitor (default: the graph's <dds statistics>, off)")
      ->check(CLI::IsMember({"on", "off"}));
  run_cmd->add_option("--namespace", run.topic_namespace,
                      "prefix of every topic of the graph, so that several heads share a domain: head2 makes "
                      "fovea/head/stereo head2/fovea/head/stereo (default: the graph's <graph namespace>, none)");
  run_cmd->add_option("--discovery-server", run.discovery_server,
                      "be a client of Fast DDS Discovery Server(s), IP:PORT[;IP:PORT...] (default: the graph's "
                      "<dds discovery_server>, else $FOVEA_DISCOVERY_SERVER, else multicast)");

  run_cmd->add_option("--ready-fd", run.ready_fd,
                      "write 'ready' to this file descriptor once every component runs (for supervisors)")
      ->check(CLI::NonNegativeNumber);

  fovea::cli::LaunchArgs launch;
  std::vector<std::string> launch_args;
  auto* launch_cmd = app.add_subcommand(
      "launch", "start every process of a graph, all or none, and supervise them (restart policies, logs)");
  launch_cmd->add_option("graph", launch.graph, "graph XML file")->required();
  launch_cmd->add_option("--arg", launch_args, "set a graph arg: name=value (repeatable)");
  launch_cmd->add_option("--domain", launch.domain, "DDS domain id")->check(CLI::Range(0, 232));
  launch_cmd->add_option("--for", launch.for_s, "stop after this many seconds (default: until SIGINT/SIGTERM)")
      ->check(CLI::PositiveNumber);
  launch_cmd->add_option("--log-dir", launch.log_dir,
                         "folder for PROCESS.log files (default: a fresh one under $XDG_STATE_HOME/fovea/launch or ./fovea-logs)");
  launch_cmd->add_option("--grace", launch.grace_s, "seconds from SIGINT to SIGKILL when stopping a process")
      ->check(CLI::PositiveNumber);

  std::string check_graph, check_process;
  std::vector<std::string> check_args;
  auto* check_cmd = app.add_subcommand("check", "validate a graph: exit 0, or print every error and exit 1");
  check_cmd->add_option("graph", check_graph, "graph XML file")->required();
  check_cmd->add_option("--arg", check_args, "set a graph arg: name=value (repeatable)");
  check_cmd->add_option("--process", check_process, "also check that this process exists");

  fovea::cli::AccessArgs access;
  std::vector<std::string> access_args;
  auto* access_cmd = app.add_subcommand(
      "access",
      "the DDS topics each process of a graph publishes and subscribes to (what its DDS Security "
      "permissions must grant; scripts/make-certs --graph)");
  access_cmd->add_option("graph", access.graph, "graph XML file")->required();
  access_cmd->add_option("--arg", access_args, "set a graph arg: name=value (repeatable)");
  access_cmd->add_option("--process", access.process,
                         "only this process (default: each, and 'graph' for all in one)");
  access_cmd->add_option("--namespace", access.topic_namespace,
                         "the graph instance's namespace (fovea run --namespace)");

  std::string plugin_name;
  auto* plugins_cmd = app.add_subcommand("plugins", "list the plug-ins, or one plug-in's ports and parameters");
  plugins_cmd->add_option("name", plugin_name, "plug-in name");

  fovea::cli::CalibrateArgs cal;
  auto* cal_cmd = app.add_subcommand("calibrate", "stereo calibration from chessboard pairs, to OpenCV YAML");
  cal_cmd->add_option("--left", cal.left, "glob of the left images, e.g. 'data/left*.jpg'")->required();
  cal_cmd->add_option("--right", cal.right, "glob of the right images")->required();
  cal_cmd->add_option("--board", cal.board, "inner corners, COLSxROWS, e.g. 9x6")->required();
  cal_cmd->add_option("--square", cal.square_m, "square size in metres")->required();
  cal_cmd->add_option("--out", cal.out, "YAML file to write (K1 D1 K2 D2 R T rms)")->required();

  int status_domain = 0;
  double status_for_s = 2.0;
  std::string status_namespace;
  auto* status_cmd = app.add_subcommand("status", "the components running on a DDS domain, from fovea/status");
  status_cmd->add_option("--domain", status_domain, "DDS domain id")->check(CLI::Range(0, 232));
  std::string status_security;
  status_cmd->add_option("--security", status_security,
                         "DDS Security: watch a secured graph as the monitor identity of this folder "
                         "(scripts/make-certs DIR)");
  status_cmd->add_option("--for", status_for_s, "listen this long before printing (s)")->check(CLI::PositiveNumber);
  status_cmd->add_option("--namespace", status_namespace, "the graph instance's namespace (reads NS/fovea/status)")
      ->check([](const std::string& ns) { return fovea::namespace_error(ns); });
  fovea::cli::add_discovery_server_option(status_cmd);
  fovea::cli::BridgeArgs bridge;
  auto* bridge_cmd = app.add_subcommand("bridge", "a Foxglove WebSocket server showing every topic of a DDS domain live");
  bridge_cmd->add_option("--port", bridge.port, "TCP port (0: any free one)")->check(CLI::Range(0, 65535));
  bridge_cmd->add_option("--host", bridge.host, "address to listen on");
  bridge_cmd->add_option("--domain", bridge.domain, "DDS domain id")->check(CLI::Range(0, 232));
  bridge_cmd->add_option("--security", bridge.security,
                         "DDS Security: watch a secured graph as the monitor identity of this folder "
                         "(scripts/make-certs DIR)");
  bridge_cmd->add_option("--images", bridge.images, "stereo topics' per-eye image channels")
      ->check(CLI::IsMember({"raw", "jpeg", "off"}));
  bridge_cmd->add_option("--jpeg-quality", bridge.jpeg_quality, "JPEG quality with --images jpeg")
      ->check(CLI::Range(1, 100));
  fovea::cli::add_discovery_server_option(bridge_cmd);
  bridge_cmd->add_option("--for", bridge.for_s, "stop after this many seconds (default: until SIGINT/SIGTERM)")
      ->check(CLI::PositiveNumber);
  fovea::cli::add_experiment_commands(app, common);
  fovea::cli::add_soak_command(*app.get_subcommand("experiment"), common);
  fovea::cli::add_topic_commands(app);
  fovea::cli::add_record_command(app);
  fovea::cli::add_replay_command(app);
  fovea::cli::add_shm_clean_command(app);

  // --plugin-path may also follow the subcommand.
  for (auto* sub : {run_cmd, launch_cmd, check_cmd, access_cmd, plugins_cmd}) sub->fallthrough();
  CLI11_PARSE(app, argc, argv);

  if (*run_cmd) {
    if (!fovea::cli::parse_args(run_args, run.args)) return 2;
    return fovea::cli::run_graph(common, run);
  }
  if (*launch_cmd) {
    if (!fovea::cli::parse_args(launch_args, launch.args)) return 2;
    return fovea::cli::launch_graph(common, launch);
  }
  if (*check_cmd) {
    std::map<std::string, std::string> args;
    if (!fovea::cli::parse_args(check_args, args)) return 2;
    return fovea::cli::check_graph(common, check_graph, check_process, args);
  }
  if (*access_cmd) {
    if (!fovea::cli::parse_args(access_args, access.args)) return 2;
    return fovea::cli::print_access(common, access);
  }
  if (*cal_cmd) return fovea::cli::calibrate(cal);
  if (*status_cmd) return fovea::cli::show_status(status_domain, status_for_s, status_namespace,
                                                   status_security);
  if (*bridge_cmd) return fovea::cli::run_bridge(bridge);
  return fovea::cli::list_plugins(common, plugin_name);
}
