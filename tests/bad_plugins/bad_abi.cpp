// A plug-in built for another plug-in ABI: the loader must refuse it with a clear message, without
// calling anything else in it.
#include <cstdint>

extern "C" __attribute__((visibility("default"))) std::uint32_t fovea_plugin_abi() { return 999; }
extern "C" __attribute__((visibility("default"))) const void* fovea_plugin_info() {
  __builtin_trap();  // must never be reached
}
