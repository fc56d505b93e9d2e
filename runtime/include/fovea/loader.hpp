#pragma once
// Finds and loads component plug-ins (shared libraries exporting FOVEA_COMPONENT's entry points).

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "fovea/component.hpp"

namespace fovea {

struct Plugin {
  std::string name;
  std::string path;
  Declaration declaration;
  const PluginInfo* info = nullptr;
};

class PluginRegistry {
 public:
  PluginRegistry() = default;
  PluginRegistry(const PluginRegistry&) = delete;
  PluginRegistry& operator=(const PluginRegistry&) = delete;
  ~PluginRegistry();

  /// The folder the fovea CLI's plug-ins are built into: <dir of the running program>/../lib/fovea/plugins.
  static std::string default_dir();

  /// Loads every lib*.so in `dir` (sorted by name). Failures are kept in load_errors(), so one broken
  /// library does not hide the others.
  void load_dir(const std::string& dir);
  /// Loads one library; returns an empty string or the reason it could not be loaded.
  std::string load_file(const std::string& path);

  const Plugin* find(std::string_view name) const;
  std::vector<std::string> names() const;
  const std::vector<std::string>& load_errors() const { return load_errors_; }
  const std::vector<std::unique_ptr<Plugin>>& plugins() const { return plugins_; }

 private:
  std::vector<std::unique_ptr<Plugin>> plugins_;
  std::vector<void*> handles_;
  std::vector<std::string> load_errors_;
};

}  // namespace fovea
