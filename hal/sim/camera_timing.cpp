#include "hal/sim/camera_timing.hpp"

#include <algorithm>
#include <cmath>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {

CameraTiming::CameraTiming(const CameraTimingConfig& config)
    : config_(config), rng_(config.seed), jitter_(0.0, 1.0), last_delivery_ns_(0) {
  if (config.latency_ns < 0)
    detail::throw_out_of_range("latency_ns", config.latency_ns, "[0, inf)");
  if (config.jitter_ns < 0) detail::throw_out_of_range("jitter_ns", config.jitter_ns, "[0, inf)");
  if (!(config.drop_rate >= 0.0 && config.drop_rate < 1.0))
    detail::throw_out_of_range("drop_rate", config.drop_rate, "[0, 1)");
}

FrameTiming CameraTiming::next(std::int64_t exposure_ns) noexcept {
  // Both draws on every frame: frame k's numbers are the k-th pair of the stream.
  const double u = uniform_(rng_);
  const double z = jitter_(rng_);
  FrameTiming out;
  out.dropped = u < config_.drop_rate;
  if (out.dropped) return out;
  const double latency = static_cast<double>(config_.latency_ns);
  const double sigma = static_cast<double>(config_.jitter_ns);
  const double jitter = std::clamp(z * sigma, -latency, 3.0 * sigma);
  out.delivery_ns = exposure_ns + config_.latency_ns + std::llround(jitter);
  if (delivered_any_) out.delivery_ns = std::max(out.delivery_ns, last_delivery_ns_);
  last_delivery_ns_ = out.delivery_ns;
  delivered_any_ = true;
  return out;
}

}  // namespace fovea::hal::sim
