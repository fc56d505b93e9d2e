#include "lowpass/lowpass.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace fovea::lowpass {

LowPass::LowPass(double time_constant_s) : time_constant_s_(time_constant_s) {
  if (!(time_constant_s >= 0.0 && time_constant_s <= 1e4)) {
    std::ostringstream s;
    s << "lowpass::LowPass: parameter 'time_constant_s' = " << time_constant_s
      << " is out of range [0, 10000]";
    throw std::invalid_argument(s.str());
  }
}

double LowPass::update(double input, std::int64_t dt_ns) noexcept {
  if (!std::isfinite(input)) return value_;
  if (!initialised_) {
    reset(input);
    return value_;
  }
  if (dt_ns <= 0) return value_;
  const double dt_s = static_cast<double>(dt_ns) * 1e-9;
  const double gain = time_constant_s_ > 0.0 ? -std::expm1(-dt_s / time_constant_s_) : 1.0;
  value_ += gain * (input - value_);
  return value_;
}

void LowPass::reset(double value) noexcept {
  value_ = value;
  initialised_ = true;
}

}  // namespace fovea::lowpass
