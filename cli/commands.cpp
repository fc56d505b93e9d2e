#include "commands.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <future>
#include <iomanip>
#include <iostream>
#include <set>
#include <sstream>
#include <thread>

#include "fovea/access.hpp"
#include "fovea/graph.hpp"
#include "fovea/loader.hpp"
#include "fovea/runtime.hpp"
#include "fovea/validate.hpp"

#include <CLI/CLI.hpp>

namespace fovea::cli {

void add_discovery_server_option(CLI::App* command) {
  command->add_option_function<std::string>(
      "--discovery-server",
      [](const std::string& value) {
        std::vector<DiscoveryServer> servers;
        std::string error;
        if (!parse_discovery_servers(value, servers, error)) {
          throw CLI::ValidationError("--discovery-server", error);
        }
        setenv(kDiscoveryServerVariable, value.c_str(), 1);
      },
      "Fast DDS Discovery Server(s), IP:PORT[;IP:PORT...] (default: $FOVEA_DISCOVERY_SERVER, else multicast)");
}

void load_plugins(const CommonOptions& common, PluginRegistry& registry) {
  registry.load_dir(PluginRegistry::default_dir());
  if (const char* path = std::getenv("FOVEA_PLUGIN_PATH")) {
    std::string_view rest = path;
    while (!rest.empty()) {
      const auto colon = rest.find(':');
      const std::string dir(rest.substr(0, colon));
      if (!dir.empty()) registry.load_dir(dir);
      rest = colon == std::string_view::npos ? std::string_view() : rest.substr(colon + 1);
    }
  }
  for (const auto& dir : common.plugin_dirs) registry.load_dir(dir);
}

namespace {

namespace fs = std::filesystem;

void print_diagnostics(const std::vector<Diagnostic>& diagnostics) {
  for (const auto& d : diagnostics) std::cerr << d.str() << "\n";
}

}  // namespace

bool load_graph(const PluginRegistry& registry, const std::string& file, const std::string& process,
                const std::map<std::string, std::string>& args, GraphSpec& graph,
                std::vector<ResolvedComponent>& components,
                const std::optional<std::string>& topic_namespace) {
  std::vector<Diagnostic> diagnostics;
  graph = read_graph(file, args, diagnostics);
  if (topic_namespace) {
    graph.topic_namespace = *topic_namespace;
    if (auto why = namespace_error(*topic_namespace); !why.empty()) {
      diagnostics.push_back({{}, "--namespace " + why});
    }
  }
  if (diagnostics.empty()) {
    const QosCatalog qos = read_qos_catalog(graph.dds.profiles_file, diagnostics);
    components = validate_graph(graph, registry, qos, process, diagnostics);
  }
  if (diagnostics.empty()) return true;
  print_diagnostics(diagnostics);
  bool unknown_plugin = false;
  for (const auto& d : diagnostics) unknown_plugin |= d.message.find("unknown plug-in") != std::string::npos;
  if (unknown_plugin) {
    for (const auto& e : registry.load_errors()) std::cerr << "note: plug-in not loaded: " << e << "\n";
  }
  std::cerr << diagnostics.size() << (diagnostics.size() == 1 ? " error" : " errors") << " in " << file
            << "; nothing was started\n";
  return false;
}

namespace {

void print_plugin(const Plugin& p) {
  const Declaration& d = p.declaration;
  std::cout << p.name << " — " << d.doc() << "\n  library: " << p.path << "\n";
  if (d.rate_param()) std::cout << "  runs: periodically, at parameter '" << *d.rate_param() << "' Hz\n";
  else std::cout << "  runs: when a triggering input arrives\n";
  auto ports = [](const char* title, const std::vector<PortSpec>& list, bool input) {
    std::cout << "  " << title << ":" << (list.empty() ? " (none)" : "") << "\n";
    for (const auto& port : list) {
      std::cout << "    " << std::left << std::setw(16) << port.name << std::setw(34) << port.type_name << port.doc
                << (input && !port.triggers ? " (does not trigger)" : "") << "\n";
    }
  };
  ports("inputs", d.inputs(), true);
  ports("outputs", d.outputs(), false);
  std::cout << "  parameters:" << (d.params().empty() ? " (none)" : "") << "\n";
  // The name column fits the longest name and a space.
  std::size_t name_width = 22;
  for (const auto& spec : d.params()) name_width = std::max(name_width, spec.name.size() + 1);
  const int nw = static_cast<int>(name_width);
  if (!d.params().empty()) {
    std::cout << "    " << std::left << std::setw(nw) << "name" << std::setw(8) << "type"
              << std::setw(12) << "default" << std::setw(8) << "unit" << std::setw(26) << "valid"
              << "doc\n";
  }
  for (const auto& spec : d.params()) {
    std::cout << "    " << std::left << std::setw(nw) << spec.name << std::setw(8)
              << to_string(spec.type) << std::setw(12)
              << (spec.default_value ? format_param(*spec.default_value) : "(required)")
              << std::setw(8) << (spec.unit.empty() ? "-" : spec.unit) << std::setw(26)
              << (spec.constraint_text().empty() ? "any" : spec.constraint_text()) << spec.doc
              << "\n";
  }
}

std::string default_output_dir(const RunArgs& run) {
  if (!run.output_dir.empty()) return run.output_dir;
  if (!run.report.empty()) {
    const fs::path parent = fs::path(run.report).parent_path();
    return parent.empty() ? "." : parent.string();
  }
  return "out";
}

}  // namespace

bool parse_args(const std::vector<std::string>& pairs, std::map<std::string, std::string>& out) {
  for (const auto& p : pairs) {
    const auto eq = p.find('=');
    if (eq == std::string::npos || eq == 0) {
      std::cerr << "--arg '" << p << "': expected name=value\n";
      return false;
    }
    out[p.substr(0, eq)] = p.substr(eq + 1);
  }
  return true;
}

int check_graph(const CommonOptions& common, const std::string& file, const std::string& process,
                const std::map<std::string, std::string>& args) {
  PluginRegistry registry;
  load_plugins(common, registry);
  GraphSpec graph;
  std::vector<ResolvedComponent> components;
  if (!load_graph(registry, file, process, args, graph, components)) return 1;
  std::size_t n = 0;
  for (const auto& p : graph.processes) n += p.components.size();
  std::cout << file << ": graph '" << graph.name << "' is valid: " << graph.processes.size()
            << (graph.processes.size() == 1 ? " process, " : " processes, ") << n
            << (n == 1 ? " component" : " components") << "\n";
  return 0;
}

int print_access(const CommonOptions& common, const AccessArgs& a) {
  PluginRegistry registry;
  load_plugins(common, registry);
  GraphSpec graph;
  std::vector<ResolvedComponent> components;
  if (!load_graph(registry, a.graph, a.process, a.args, graph, components, a.topic_namespace))
    return 1;
  // The whole graph in one OS process ("graph"), then each process as `fovea run --process P`.
  std::vector<std::string> processes;
  if (a.process.empty()) processes.push_back("");
  for (const auto& p : graph.processes) {
    if (a.process.empty() || p.name == a.process) processes.push_back(p.name);
  }
  for (const auto& process : processes) {
    const ProcessAccess access = process_access(graph, process);
    auto print = [&](const std::vector<TopicUse>& uses, const char* kind) {
      std::set<std::string> printed;
      for (const auto& use : uses) {
        if (!printed.insert(use.topic).second) continue;
        std::cout << access.identity << " " << kind << " " << use.topic << "  # " << use.what
                  << (use.where.file.empty() ? "" : " (" + use.where.str() + ")") << "\n";
      }
    };
    print(access.publish, "publish");
    print(access.subscribe, "subscribe");
  }
  return 0;
}

int list_plugins(const CommonOptions& common, const std::string& name) {
  PluginRegistry registry;
  load_plugins(common, registry);
  if (!name.empty()) {
    const Plugin* p = registry.find(name);
    if (p == nullptr) {
      std::cerr << "no plug-in named '" << name << "'; plug-ins:";
      for (const auto& n : registry.names()) std::cerr << " " << n;
      std::cerr << "\n";
      return 1;
    }
    print_plugin(*p);
    return 0;
  }
  for (const auto& n : registry.names()) {
    const Plugin* p = registry.find(n);
    std::cout << std::left << std::setw(24) << n << p->declaration.doc() << "\n";
  }
  for (const auto& e : registry.load_errors()) std::cerr << "not loaded: " << e << "\n";
  return 0;
}

sigset_t block_shutdown_signals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  return signals;
}

int run_graph(const CommonOptions& common, const RunArgs& run) {
  // SIGINT and SIGTERM are taken synchronously by this thread (sigtimedwait below). They are blocked
  // before any thread exists, so every DDS and component thread inherits the mask and a signal can
  // only end the wait here, which then shuts down in order and leaves nothing in /dev/shm.
  const sigset_t signals = block_shutdown_signals();

  PluginRegistry registry;
  load_plugins(common, registry);
  GraphSpec graph;
  std::vector<ResolvedComponent> components;
  if (!run.discovery_server.empty()) {
    std::vector<DiscoveryServer> servers;
    std::string error;
    if (!parse_discovery_servers(run.discovery_server, servers, error)) {
      std::cerr << "--discovery-server " << error << "\n";
      return 2;
    }
  }
  if (!load_graph(registry, run.graph, run.process, run.args, graph, components, run.topic_namespace)) return 1;
  if (!run.dds_statistics.empty()) graph.dds.statistics = run.dds_statistics == "on";
  if (!run.discovery_server.empty()) graph.dds.discovery_server = run.discovery_server;

  RunOptions options;
  options.domain = run.domain;
  options.output_dir = default_output_dir(run);
  GraphRunner runner(graph, std::move(components), run.process, options);
  try {
    runner.start();
  } catch (const StartError& e) {
    print_diagnostics(e.diagnostics());
    std::cerr << "graph '" << graph.name << "' did not start; everything that had started was stopped\n";
    return 1;
  }
  std::cerr << "fovea: running graph '" << graph.name << "'"
            << (run.process.empty() ? "" : " process '" + run.process + "'")
            << (graph.topic_namespace.empty() ? "" : " in namespace '" + graph.topic_namespace + "'")
            << " on DDS domain " << run.domain
            << (graph.dds.discovery_server.empty() ? "" : " via the Discovery Server " + graph.dds.discovery_server)
            << (run.for_s > 0 ? " for " + format_param(ParamValue(run.for_s)) + " s" : " until SIGINT/SIGTERM") << "\n";
  if (run.ready_fd >= 0) {
    static constexpr char kReady[] = "ready\n";
    // A supervisor that has gone away is no reason to stop: the write's error is ignored.
    [[maybe_unused]] const ssize_t n = write(run.ready_fd, kReady, sizeof kReady - 1);
    close(run.ready_fd);
  }

  int signal_number = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(run.for_s);
  for (;;) {
    // Wake at least every 100 ms to see whether a component asked the run to end.
    auto wait_ns = std::chrono::nanoseconds(100'000'000).count();
    if (run.for_s > 0) {
      const auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) break;
      wait_ns = std::min<long long>(wait_ns, left.count());
    }
    const timespec wait{0, static_cast<long>(wait_ns)};
    const int s = sigtimedwait(&signals, nullptr, &wait);
    if (s > 0) {
      signal_number = s;
      break;
    }
    if (!runner.shutdown_requested().empty()) break;
  }
  if (signal_number != 0) std::cerr << "fovea: " << strsignal(signal_number) << ": shutting down\n";
  if (const std::string why = runner.shutdown_requested(); !why.empty()) {
    std::cerr << "fovea: " << why << ": shutting down\n";
  }
  runner.finish();

  int code = 0;
  if (!run.report.empty()) {
    const fs::path report(run.report);
    std::error_code ec;
    if (report.has_parent_path()) fs::create_directories(report.parent_path(), ec);
    std::ofstream out(report);
    out << std::setw(2) << runner.report() << "\n";
    out.close();
    if (!out) {
      std::cerr << "fovea: cannot write the report to " << run.report << "\n";
      code = 1;
    } else {
      std::cerr << "fovea: report written to " << run.report << "\n";
    }
  }
  // Deleting the DDS entities. Fast DDS 2.9 can hang there: a data-sharing listener's thread that
  // misses its stop, joined for ever (tests/malformed_test under AddressSanitizer, about 1 run in
  // 3 beside shm_reclaim_test). Everything of the run is written by now, so after
  // kTeardownLimit the process ends without waiting; what it leaves in /dev/shm the next
  // process's start reclaims (docs/supervision.md).
  constexpr auto kTeardownLimit = std::chrono::seconds(10);
  std::promise<void> released;
  std::future<void> teardown = released.get_future();
  std::thread watchdog([&teardown, code, kTeardownLimit] {
    if (teardown.wait_for(kTeardownLimit) == std::future_status::ready) return;
    std::cerr << "fovea: the DDS entities were not deleted within "
              << std::chrono::seconds(kTeardownLimit).count()
              << " s (Fast DDS's data-sharing listener): exiting without them\n";
    std::_Exit(code);
  });
  runner.stop();
  released.set_value();
  watchdog.join();
  return code;
}

}  // namespace fovea::cli
