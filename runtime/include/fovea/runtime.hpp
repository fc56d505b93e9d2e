#pragma once
// Runs the components of one or all processes of a validated graph inside this OS process.

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "fovea/graph.hpp"
#include "fovea/validate.hpp"

namespace fovea {

struct RunOptions {
  int domain = 0;
  std::string output_dir = "out";  ///< where components write files (plots, recordings)
  double status_period_s = 1.0;    ///< ComponentStatus on fovea/status; <= 0: not published
};

/// Thrown by GraphRunner::start when a component cannot be configured or activated. Everything that
/// had started is stopped and cleaned up before it is thrown.
class StartError : public std::runtime_error {
 public:
  explicit StartError(std::vector<Diagnostic> diagnostics);
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }

 private:
  std::vector<Diagnostic> diagnostics_;
};

class GraphRunner {
 public:
  /// `components` come from validate_graph (with no errors). `process` names what runs ("" = all).
  GraphRunner(const GraphSpec& graph, std::vector<ResolvedComponent> components, std::string process,
              RunOptions options);
  ~GraphRunner();
  GraphRunner(const GraphRunner&) = delete;
  GraphRunner& operator=(const GraphRunner&) = delete;

  /// Creates the DDS entities and configures, then activates, every component. All or nothing.
  void start();
  /// Deactivates and cleans up every component and takes the final report (report()); the DDS
  /// entities stay until stop(). Idempotent.
  void finish();
  /// finish(), then deletes the DDS entities. Idempotent.
  void stop();
  /// Per component: received, published, dropped, errors, steps, latency median and p99 (µs); and
  /// the "metrics" components set.
  nlohmann::json report() const;
  /// Why a component asked the run to end, or empty while none has.
  std::string shutdown_requested() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fovea
