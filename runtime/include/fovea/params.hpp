#pragma once
// Typed component parameters. A plug-in declares each parameter once (name, type, default, unit,
// range or choices, doc); that declaration validates graph files and documents the plug-in.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

namespace fovea {

enum class ParamType { kBool, kInt, kDouble, kString };

using ParamValue = std::variant<bool, std::int64_t, double, std::string>;

std::string_view to_string(ParamType type);
/// The value as a graph file would write it ("true", "30", "0.5", "ncc").
std::string format_param(const ParamValue& value);

template <class T>
constexpr ParamType param_type_of() {
  if constexpr (std::is_same_v<T, bool>) {
    return ParamType::kBool;
  } else if constexpr (std::is_integral_v<T>) {
    return ParamType::kInt;
  } else if constexpr (std::is_floating_point_v<T>) {
    return ParamType::kDouble;
  } else {
    static_assert(std::is_same_v<T, std::string>, "parameters are bool, integers, floating point or std::string");
    return ParamType::kString;
  }
}

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::kDouble;
  std::optional<ParamValue> default_value;  ///< none: the graph must set it
  std::string unit;                         ///< "Hz", "px", "deg", ... or empty
  std::optional<double> min;                ///< inclusive bounds for numbers
  std::optional<double> max;
  std::vector<std::string> choices;  ///< allowed values for strings; empty: any
  std::string doc;                   ///< one line

  /// Parses `text` as this parameter's type and checks range and choices. On failure returns
  /// nullopt and sets `error` to a message such as "= 0 is out of range [2, 512]".
  std::optional<ParamValue> parse(std::string_view text, std::string& error) const;
  /// Checks a typed value against range and choices (used for defaults too).
  bool check(const ParamValue& value, std::string& error) const;
  /// "[2, 512]", ">= 1", "one of: ncc, ssd1, ssd3" or "".
  std::string constraint_text() const;
};

/// Fluent builder returned by Declaration::param<T>(name).
template <class T>
class ParamBuilder {
 public:
  explicit ParamBuilder(ParamSpec& spec) : spec_(spec) {}
  ParamBuilder& default_value(T value) {
    if constexpr (std::is_same_v<T, bool>) {
      spec_.default_value = value;
    } else if constexpr (std::is_integral_v<T>) {
      spec_.default_value = static_cast<std::int64_t>(value);
    } else if constexpr (std::is_floating_point_v<T>) {
      spec_.default_value = static_cast<double>(value);
    } else {
      spec_.default_value = std::string(value);
    }
    return *this;
  }
  ParamBuilder& unit(std::string unit) {
    spec_.unit = std::move(unit);
    return *this;
  }
  ParamBuilder& range(double min, double max) {
    spec_.min = min;
    spec_.max = max;
    return *this;
  }
  ParamBuilder& at_least(double min) {
    spec_.min = min;
    return *this;
  }
  ParamBuilder& choices(std::vector<std::string> choices) {
    spec_.choices = std::move(choices);
    return *this;
  }
  ParamBuilder& doc(std::string doc) {
    spec_.doc = std::move(doc);
    return *this;
  }

 private:
  ParamSpec& spec_;
};

}  // namespace fovea
