#pragma once
// Helpers shared by the runtime's tests.

#include <sys/wait.h>
#include <unistd.h>
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "fovea/graph.hpp"
#include "fovea/loader.hpp"
#include "fovea/validate.hpp"

namespace fovea::test {

inline std::string plugin_dir() { return std::string(FOVEA_BINARY_DIR) + "/lib/fovea/plugins"; }
inline std::string test_plugin_dir() { return std::string(FOVEA_BINARY_DIR) + "/lib/fovea/test-plugins"; }
inline std::string bad_plugin_dir() { return std::string(FOVEA_BINARY_DIR) + "/lib/fovea/bad-plugins"; }
/// Every test process puts the test plug-ins on FOVEA_PLUGIN_PATH (unless it is set already), so
/// the `fovea` commands it starts, by a shell or by exec, load them too.
inline const bool kTestPluginPathSet = setenv("FOVEA_PLUGIN_PATH", test_plugin_dir().c_str(), 0) == 0;
/// The fovea command (its path: usable by exec as well as in a shell command).
inline std::string fovea_cli() { return std::string(FOVEA_BINARY_DIR) + "/bin/fovea"; }
/// The fovea command as a user runs it, without the test plug-ins (a shell command prefix).
inline std::string fovea_cli_without_test_plugins() { return "env -u FOVEA_PLUGIN_PATH " + fovea_cli(); }
inline std::string graphs_dir() { return std::string(FOVEA_SOURCE_DIR) + "/tests/graphs"; }

/// Loads the real plug-ins and the tests' own.
inline void load_plugins(PluginRegistry& registry) {
  registry.load_dir(plugin_dir());
  registry.load_dir(test_plugin_dir());
}

/// Polls `condition` every 20 ms until it holds or `timeout` passes; its last value.
inline bool wait_for(const std::function<bool()>& condition,
                     std::chrono::seconds timeout = std::chrono::seconds(30)) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

// A program with arguments in its own process; stopped with SIGINT, then SIGKILL after 20 s, when
// the object goes.
class ChildProcess {
 public:
  ChildProcess(const std::string& program, std::vector<std::string> args) {
    args.insert(args.begin(), program);
    pid_ = fork();
    if (pid_ == 0) {
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess() { stop(); }
  /// True while the process has not ended.
  bool running() {
    if (pid_ <= 0) return false;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) != pid_) return true;
    pid_ = -1;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return false;
  }
  /// Exit code once the process ended by itself within `timeout`, or -1.
  int wait(std::chrono::seconds timeout) {
    if (pid_ <= 0) return exit_code_;
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (pid_ > 0 && std::chrono::steady_clock::now() < until) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        return exit_code_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return -1;
  }
  void stop() {
    if (pid_ <= 0) return;
    kill(pid_, SIGINT);
    if (wait(std::chrono::seconds(20)) < 0 && pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
  int exit_code_ = -1;  // once running() or wait() saw the end
};

// `fovea` with arguments, in its own process.
class FoveaProcess : public ChildProcess {
 public:
  explicit FoveaProcess(std::vector<std::string> args) : ChildProcess(fovea_cli(), std::move(args)) {}
};

/// A fresh temporary folder, removed when the object goes.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "fovea-test-XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string write(const std::string& name, const std::string& text) const {
    const std::string p = path_ + "/" + name;
    std::ofstream(p) << text;
    return p;
  }

 private:
  std::string path_;
};

/// The whole text of `path`; empty when it cannot be read.
inline std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// The JSON document in `path` (a run's report); null when the file is missing or not JSON.
inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) return {};
  return nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
}

/// Output and exit code of a shell command.
struct CommandResult {
  int exit_code = -1;
  std::string output;
};

inline CommandResult run_command(const std::string& command) {
  CommandResult r;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), static_cast<int>(buf.size()), pipe) != nullptr) r.output += buf.data();
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Runs a bash script in a mount namespace of its own with an empty /dev/shm, so that the Fast DDS
/// files it leaves behind can be told apart from those of anything else running on the machine.
/// `leftover` gets the names left in that /dev/shm. False when no namespace can be made here.
inline bool run_with_private_shm(const std::string& script, CommandResult& result, std::vector<std::string>& leftover) {
  if (run_command("unshare --mount --propagation private true").exit_code != 0) return false;
  const std::string marker = "@@shm@@";
  std::string quoted;
  for (char c : script) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  result = run_command("unshare --mount --propagation private bash -c 'mount -t tmpfs tmpfs /dev/shm && (" + quoted +
                       "); rc=$?; echo " + marker + "; ls -A /dev/shm; exit $rc'");
  const auto at = result.output.find(marker + "\n");
  if (at == std::string::npos) return true;
  std::string names = result.output.substr(at + marker.size() + 1);
  result.output.resize(at);
  for (std::size_t start = 0; start < names.size();) {
    const std::size_t end = names.find('\n', start);
    const std::string n = names.substr(start, end - start);
    if (!n.empty()) leftover.push_back(n);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return true;
}

}  // namespace fovea::test
