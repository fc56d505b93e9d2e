#include "clocks.hpp"

#include <chrono>

namespace fovea {

std::int64_t SystemClock::now_ns() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

bool SystemClock::sleep_until(std::int64_t deadline_ns, std::stop_token stop) const {
  std::mutex m;
  std::condition_variable_any cv;
  std::unique_lock lock(m);
  const auto deadline = std::chrono::system_clock::time_point(std::chrono::nanoseconds(deadline_ns));
  cv.wait_until(lock, stop, deadline, [] { return false; });
  return !stop.stop_requested();
}

std::int64_t SimClock::now_ns() const { return now_ns_.load(); }

void SimClock::advance_to(std::int64_t t_ns) {
  {
    std::lock_guard lock(mutex_);
    if (t_ns <= now_ns_.load()) return;  // time never goes back; repeated ticks are ignored
    now_ns_.store(t_ns);
  }
  cv_.notify_all();
}

bool SimClock::sleep_until(std::int64_t deadline_ns, std::stop_token stop) const {
  std::unique_lock lock(mutex_);
  cv_.wait(lock, stop, [&] { return now_ns_.load() >= deadline_ns; });
  return !stop.stop_requested();
}

}  // namespace fovea
