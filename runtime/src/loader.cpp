#include "fovea/loader.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>

namespace fovea {
namespace fs = std::filesystem;

PluginRegistry::~PluginRegistry() {
  plugins_.clear();
  for (void* h : handles_) dlclose(h);
}

std::string PluginRegistry::default_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "lib/fovea/plugins";
  return (exe.parent_path().parent_path() / "lib" / "fovea" / "plugins").string();
}

void PluginRegistry::load_dir(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    load_errors_.push_back(dir + ": plug-in folder does not exist");
    return;
  }
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && name.starts_with("lib") && name.ends_with(".so")) {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    if (std::string error = load_file(f); !error.empty()) load_errors_.push_back(f + ": " + error);
  }
}

std::string PluginRegistry::load_file(const std::string& path) {
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) return std::string("cannot load: ") + dlerror();
  using AbiFn = std::uint32_t (*)();
  using InfoFn = const PluginInfo* (*)();
  auto abi = reinterpret_cast<AbiFn>(dlsym(handle, "fovea_plugin_abi"));
  auto info_fn = reinterpret_cast<InfoFn>(dlsym(handle, "fovea_plugin_info"));
  if (abi == nullptr || info_fn == nullptr) {
    dlclose(handle);
    return "not a fovea plug-in (no fovea_plugin_abi/fovea_plugin_info entry points; register the "
           "component with FOVEA_COMPONENT)";
  }
  // The ABI is checked before anything else in the library is touched: a plug-in built against
  // another component.hpp may lay out PluginInfo differently.
  if (const std::uint32_t version = abi(); version != FOVEA_PLUGIN_ABI) {
    dlclose(handle);
    return "built for fovea plug-in ABI " + std::to_string(version) + ", but this runtime uses ABI " +
           std::to_string(FOVEA_PLUGIN_ABI) + "; rebuild the plug-in against this fovea";
  }
  const PluginInfo* info = info_fn();
  if (info == nullptr || info->name == nullptr || info->declare == nullptr || info->create == nullptr ||
      info->destroy == nullptr) {
    dlclose(handle);
    return "fovea_plugin_info returned an incomplete descriptor";
  }
  // Messages are built before dlclose: info and exceptions point into the library.
  if (const Plugin* other = find(info->name)) {
    std::string error = std::string("plug-in name '") + info->name + "' is already provided by " + other->path;
    dlclose(handle);
    return error;
  }
  auto plugin = std::make_unique<Plugin>();
  plugin->name = info->name;
  plugin->path = path;
  plugin->info = info;
  try {
    info->declare(plugin->declaration);
  } catch (const std::exception& e) {
    std::string error = std::string("declare() threw: ") + e.what();
    plugin.reset();
    dlclose(handle);
    return error;
  }
  // A plug-in stays mapped for the life of the process (RTLD_NODELETE; dlclose only drops the
  // handle): its code and thread-local storage can outlive the registry (thread-exit destructors,
  // worker threads of the libraries it pulled in, such as OpenCV's TBB pool). Unmapped, they left
  // a dangling dynamic-TLS entry in the threads that had used them: LeakSanitizer's scan at exit
  // crashed on it ("Tracer caught signal 11", graph_test under ASan, which loads and closes the
  // plug-ins once per registry).
  if (void* pinned = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD | RTLD_NODELETE)) {
    dlclose(pinned);
  }
  plugins_.push_back(std::move(plugin));
  handles_.push_back(handle);
  return {};
}

const Plugin* PluginRegistry::find(std::string_view name) const {
  for (const auto& p : plugins_) {
    if (p->name == name) return p.get();
  }
  return nullptr;
}

std::vector<std::string> PluginRegistry::names() const {
  std::vector<std::string> out;
  for (const auto& p : plugins_) out.push_back(p->name);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace fovea
