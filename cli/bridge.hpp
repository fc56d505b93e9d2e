#pragma once
// fovea bridge: a DDS domain seen live in Foxglove (cli/bridge.cpp, docs/monitoring.md).

#include <string>

namespace fovea::cli {

struct BridgeArgs {
  std::string host = "0.0.0.0";
  int port = 8765;
  int domain = 0;
  std::string security;  ///< DDS Security folder (scripts/make-certs): its monitor identity
  std::string images = "raw";  ///< raw | jpeg | off: the stereo topics' image channels
  int jpeg_quality = 80;
  double for_s = -1;  ///< < 0: until SIGINT or SIGTERM
};

/// Serves the domain's topics to Foxglove clients until SIGINT/SIGTERM or `for_s`. Returns 0, 1
/// when the server or the DDS participant cannot start, 2 for a bad argument.
int run_bridge(const BridgeArgs& args);

}  // namespace fovea::cli
