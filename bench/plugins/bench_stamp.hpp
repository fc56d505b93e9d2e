#pragma once
// Transport latency is measured with CLOCK_MONOTONIC, which is one clock for every process of a
// host: instrumentation, not behaviour, so these bench plug-ins read it instead of the graph clock.
#include <time.h>

#include <cstdint>

namespace fovea::bench {

inline std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace fovea::bench
