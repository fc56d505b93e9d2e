#pragma once
// When a real camera's frames arrive: a driver hands a frame over some tens of milliseconds after
// its exposure (readout, transfer, the driver's queue), the delay varies from frame to frame, and
// now and then a frame is lost. CameraTiming draws that schedule, frame by frame, from a seed.

#include <cstdint>
#include <random>

namespace fovea::hal::sim {

struct CameraTimingConfig {
  std::int64_t latency_ns = 40'000'000;  ///< mean exposure-to-delivery delay, >= 0
  std::int64_t jitter_ns = 5'000'000;    ///< std-dev of the delay, >= 0
  double drop_rate = 0.01;               ///< probability that a frame is lost, [0, 1)
  std::uint64_t seed = 1;
};

/// What happens to one exposed frame.
struct FrameTiming {
  bool dropped = false;
  std::int64_t delivery_ns = 0;  ///< when it is delivered (meaningless when dropped)
};

class CameraTiming {
 public:
  /// Throws std::invalid_argument naming the field when latency or jitter is negative or the
  /// drop rate is outside [0, 1).
  explicit CameraTiming(const CameraTimingConfig& config);

  /// The fate of the next frame, exposed at `exposure_ns` (calls in exposure order): dropped
  /// with probability drop_rate, else delivered at exposure + latency + jitter, the jitter drawn
  /// from N(0, jitter_ns) and clamped to [-latency, +3 jitter] (never before the exposure, and
  /// no unbounded tail), and never before the previous delivery (a driver delivers in order).
  /// Every frame draws two numbers, dropped or not, so frame k's jitter is the same whatever
  /// the drop rate.
  FrameTiming next(std::int64_t exposure_ns) noexcept;

  /// The largest delay next() can give, latency + 3 jitter (for sizing a queue of held frames).
  std::int64_t max_delay_ns() const noexcept { return config_.latency_ns + 3 * config_.jitter_ns; }
  const CameraTimingConfig& config() const noexcept { return config_; }

 private:
  CameraTimingConfig config_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> jitter_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::int64_t last_delivery_ns_;
  bool delivered_any_ = false;
};

}  // namespace fovea::hal::sim
