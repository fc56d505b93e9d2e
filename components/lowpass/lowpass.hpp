// First-order low-pass filter (report section 4.2, CLowPassFilter).
#pragma once

#include <cstdint>

namespace fovea::lowpass {

/// y' = (x − y) / τ, discretised exactly for a input held over each step:
/// y += (1 − exp(−dt/τ)) (x − y). Exact in dt, so an irregular frame rate does not change the
/// filter's time constant. τ = 0 passes the input through.
class LowPass {
 public:
  /// Throws std::invalid_argument unless time_constant_s is in [0, 10000].
  explicit LowPass(double time_constant_s);

  /// Filters one sample held for `dt_ns` (time since the previous sample). The first sample after
  /// construction or clear() initialises the output. A non-finite input or dt <= 0 leaves the
  /// output unchanged.
  double update(double input, std::int64_t dt_ns) noexcept;

  void reset(double value) noexcept;
  /// Forgets the state: the next sample initialises the output.
  void clear() noexcept { initialised_ = false; }

  double value() const noexcept { return value_; }
  bool initialised() const noexcept { return initialised_; }
  double time_constant_s() const noexcept { return time_constant_s_; }

 private:
  double time_constant_s_;
  double value_ = 0.0;
  bool initialised_ = false;
};

}  // namespace fovea::lowpass
