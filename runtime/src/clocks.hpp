#pragma once
// The two graph clocks: the system's, and one driven by a simulator's ClockTick samples.

#include <atomic>
#include <condition_variable>
#include <mutex>

#include "fovea/clock.hpp"

namespace fovea {

class SystemClock final : public Clock {
 public:
  std::int64_t now_ns() const override;
  bool sleep_until(std::int64_t deadline_ns, std::stop_token stop) const override;
  bool simulated() const override { return false; }
};

/// Graph time that only moves when a simulator says so (advance_to), so that periodic components
/// step in lockstep with the simulation however fast or slow it runs.
class SimClock final : public Clock {
 public:
  std::int64_t now_ns() const override;
  bool sleep_until(std::int64_t deadline_ns, std::stop_token stop) const override;
  bool simulated() const override { return true; }
  void advance_to(std::int64_t t_ns);

 private:
  std::atomic<std::int64_t> now_ns_{0};
  mutable std::mutex mutex_;
  mutable std::condition_variable_any cv_;
};

}  // namespace fovea
