#pragma once
// Helpers shared by the runtime's tests.

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "fovea/graph.hpp"
#include "fovea/loader.hpp"
#include "fovea/validate.hpp"

namespace fovea::test {

inline std::string plugin_dir() { return std::string(FOVEA_BINARY_DIR) + "/lib/fovea/plugins"; }
inline std::string bad_plugin_dir() { return std::string(FOVEA_BINARY_DIR) + "/lib/fovea/bad-plugins"; }
inline std::string fovea_cli() { return std::string(FOVEA_BINARY_DIR) + "/bin/fovea"; }
inline std::string graphs_dir() { return std::string(FOVEA_SOURCE_DIR) + "/tests/graphs"; }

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

/// The names of the Fast DDS files in /dev/shm.
inline std::set<std::string> dds_shm_files() {
  std::set<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator("/dev/shm")) {
    const std::string n = e.path().filename().string();
    if (n.find("fastrtps") != std::string::npos || n.find("fast_datasharing") != std::string::npos) out.insert(n);
  }
  return out;
}

}  // namespace fovea::test
