// libFuzzer target: the scenario loader (hal/sim/scenario.cpp) on scenario XML text. Its contract:
// bad input throws ScenarioError ("FILE:LINE: message") or std::invalid_argument, nothing else.
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "hal/sim/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view xml(reinterpret_cast<const char*>(data), size);
  try {
    const auto scenario =
        fovea::hal::sim::parse_scenario(xml, "fuzzed.xml", FOVEA_SOURCE_DIR "/hal/sim/scenarios");
    // What the simulator asks a loaded scenario every frame must hold for any valid file.
    for (std::int64_t t_ns : {0LL, 1'000'000'000LL, 60'000'000'000LL}) {
      (void)scenario.target_at(t_ns);
      (void)scenario.target_jumps_at(t_ns);
    }
  } catch (const fovea::hal::sim::ScenarioError& e) {
    if (std::string_view(e.what()).rfind("fuzzed.xml:", 0) != 0) {
      std::fprintf(stderr, "a scenario error that does not name the file: %s\n", e.what());
      std::abort();
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
