#pragma once
// For the tests: runs one of tests/node's scripts with Debian's node (Foxglove's own client and
// deserialiser) and returns the JSON object it prints last.

#include <sys/wait.h>
#include <array>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

namespace fovea::foxglove::test {

inline std::string node_script(const std::string& name) {
  return std::string(FOVEA_SOURCE_DIR) + "/tests/node/" + name;
}

struct NodeResult {
  int exit_code = -1;
  nlohmann::json report;  ///< the last line of stdout parsed, null when it is not JSON
  std::string output;     ///< stdout and stderr
};

/// Runs `/usr/bin/node SCRIPT ARGS` and waits for it.
inline NodeResult run_node(const std::string& script, const std::string& args) {
  NodeResult r;
  const std::string command = "/usr/bin/node " + node_script(script) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 1 << 16> buf{};
  std::string last;
  while (std::fgets(buf.data(), static_cast<int>(buf.size()), pipe) != nullptr) {
    r.output += buf.data();
  }
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  const auto end = r.output.find_last_not_of('\n');
  if (end != std::string::npos) {
    const auto begin = r.output.rfind('\n', end);
    last = r.output.substr(begin == std::string::npos ? 0 : begin + 1,
                           end + 1 - (begin == std::string::npos ? 0 : begin + 1));
  }
  r.report = nlohmann::json::parse(last, nullptr, /*allow_exceptions=*/false);
  if (r.report.is_discarded()) r.report = nullptr;
  return r;
}

}  // namespace fovea::foxglove::test
