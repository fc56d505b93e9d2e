#pragma once
// Parameter validation for constructors: every error names the parameter, its value and the
// valid range, as STYLE.md asks.

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace fovea::hal::detail {

template <typename T>
[[noreturn]] void throw_out_of_range(std::string_view parameter, const T& value,
                                     std::string_view valid) {
  std::ostringstream message;
  message << "parameter '" << parameter << "' = " << value << " is out of range " << valid;
  throw std::invalid_argument(message.str());
}

/// Requires lo <= value <= hi and a finite value.
template <typename T>
void require_in(std::string_view parameter, T value, T lo, T hi) {
  if (!(value >= lo && value <= hi) || !std::isfinite(static_cast<double>(value))) {
    std::ostringstream range;
    range << "[" << lo << ", " << hi << "]";
    throw_out_of_range(parameter, value, range.str());
  }
}

/// Requires a finite value > 0.
template <typename T>
void require_positive(std::string_view parameter, T value) {
  if (!(value > 0) || !std::isfinite(static_cast<double>(value))) {
    throw_out_of_range(parameter, value, "(0, inf)");
  }
}

/// Requires a finite value >= 0.
template <typename T>
void require_non_negative(std::string_view parameter, T value) {
  if (!(value >= 0) || !std::isfinite(static_cast<double>(value))) {
    throw_out_of_range(parameter, value, "[0, inf)");
  }
}

inline std::string joint_parameter(std::string_view joint, std::string_view field) {
  return std::string(joint) + "." + std::string(field);
}

}  // namespace fovea::hal::detail
