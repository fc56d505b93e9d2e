#pragma once
// The graph's clock. Components take time from here, never from the system clock, so that a
// simulator can drive the whole graph in lockstep, faster than real time.

#include <cstdint>
#include <stop_token>

namespace fovea {

class Clock {
 public:
  virtual ~Clock() = default;
  /// Graph time in nanoseconds.
  virtual std::int64_t now_ns() const = 0;
  /// Blocks until graph time reaches `deadline_ns` or `stop` is requested; returns false if stopped.
  virtual bool sleep_until(std::int64_t deadline_ns, std::stop_token stop) const = 0;
  /// True when time comes from a simulator rather than the system clock.
  virtual bool simulated() const = 0;
};

}  // namespace fovea
