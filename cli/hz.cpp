// fovea hz TOPIC: rate, jitter (spread of the intervals between samples), bandwidth and lost
// samples, measured by a best-effort reader that never slows the graph it watches. The callback
// only counts; it keeps the intervals of the current second and the totals.
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <vector>

#include "commands.hpp"
#include "topic_tools.hpp"

namespace fovea::cli::topic_tools {
namespace {

// Intervals and bytes of a span of samples.
struct Window {
  std::uint64_t samples = 0;
  std::uint64_t bytes = 0;
  std::uint64_t lost = 0;
  double sum_s = 0, sum2_s = 0, max_s = 0;  // of the intervals
  std::uint64_t intervals = 0;
  std::int64_t first_ns = 0, last_ns = 0;

  void add(std::int64_t at_ns, std::size_t size, std::uint64_t lost_before) {
    if (samples > 0) {
      const double dt = static_cast<double>(at_ns - last_ns) / 1e9;
      sum_s += dt;
      sum2_s += dt * dt;
      max_s = std::max(max_s, dt);
      ++intervals;
    } else {
      first_ns = at_ns;
    }
    last_ns = at_ns;
    ++samples;
    bytes += size;
    lost += lost_before;
  }
  double rate_hz() const {
    return intervals > 0 && sum_s > 0 ? static_cast<double>(intervals) / sum_s : 0;
  }
  double jitter_s() const {
    if (intervals < 2) return 0;
    const double mean = sum_s / static_cast<double>(intervals);
    return std::sqrt(std::max(0.0, sum2_s / static_cast<double>(intervals) - mean * mean));
  }
  double bandwidth_bps(double span_s) const {
    return span_s > 0 ? static_cast<double>(bytes) / span_s : 0;
  }
};

std::string bytes_per_s(double b) {
  char buf[32];
  if (b >= 1e6) {
    std::snprintf(buf, sizeof buf, "%.2f MB/s", b / 1e6);
  } else if (b >= 1e3) {
    std::snprintf(buf, sizeof buf, "%.2f kB/s", b / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%.0f B/s", b);
  }
  return buf;
}

void print(const char* what, const Window& w, double span_s) {
  std::printf(
      "%s rate %.3f Hz  jitter %.2f ms (max interval %.2f ms)  bandwidth %s  lost %llu  samples "
      "%llu\n",
      what, w.rate_hz(), w.jitter_s() * 1e3, w.max_s * 1e3,
      bytes_per_s(w.bandwidth_bps(span_s)).c_str(), static_cast<unsigned long long>(w.lost),
      static_cast<unsigned long long>(w.samples));
  std::fflush(stdout);
}

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

int hz(int domain, const std::string& topic, double for_s, double wait_s, bool json,
       const std::string& security) {
  block_shutdown_signals();
  observe::Observer observer({.domain = domain, .name = "fovea/hz", .profiles_file = "", .discovery_server = ""},
                            observe::ObserverSecurity(security));
  const auto info = wait_for_topic(observer, topic, wait_s);
  if (!info) {
    std::cerr << "fovea hz: " << missing_topic(observer, topic, domain, wait_s) << "\n";
    return 1;
  }
  std::mutex mutex;
  Window total, second;
  auto reader = observer.subscribe(topic, info->type, {.reliable = false, .depth = 1},
                                   [&](const observe::Sample& s) {
                                     std::lock_guard lock(mutex);
                                     total.add(s.received_ns, s.cdr.size(), s.lost_before);
                                     second.add(s.received_ns, s.cdr.size(), s.lost_before);
                                   });
  const std::int64_t started = now_ns();
  std::int64_t window_start = started;
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  using Steady = std::chrono::steady_clock;
  const auto deadline = Steady::now() + std::chrono::duration_cast<Steady::duration>(
                                            std::chrono::duration<double>(for_s));
  auto next_print = Steady::now() + std::chrono::seconds(1);
  while (true) {
    const timespec tick{0, 20'000'000};
    if (sigtimedwait(&signals, nullptr, &tick) > 0) break;
    const auto now = Steady::now();
    if (for_s > 0 && now >= deadline) break;
    if (now >= next_print) {
      next_print += std::chrono::seconds(1);
      const std::int64_t t = now_ns();
      if (!json) {
        std::lock_guard lock(mutex);
        print("1 s:", second, static_cast<double>(t - window_start) / 1e9);
      }
      std::lock_guard lock(mutex);
      second = Window{};
      window_start = t;
    }
  }
  reader.reset();
  const double span_s = static_cast<double>(now_ns() - started) / 1e9;
  if (json) {
    nlohmann::json j = {{"topic", topic},
                        {"type", info->type},
                        {"samples", total.samples},
                        {"rate_hz", total.rate_hz()},
                        {"jitter_ms", total.jitter_s() * 1e3},
                        {"max_interval_ms", total.max_s * 1e3},
                        {"bandwidth_bytes_s", total.bandwidth_bps(span_s)},
                        {"lost", total.lost},
                        {"seconds", span_s}};
    std::cout << j.dump() << "\n";
  } else {
    print("total:", total, span_s);
  }
  if (total.samples == 0) {
    std::cerr << "fovea hz: no sample of '" << topic << "' in " << span_s << " s\n";
    return 1;
  }
  return 0;
}

}  // namespace fovea::cli::topic_tools
