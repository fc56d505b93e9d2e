#include "fovea/params.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace fovea {
namespace {

std::string number_text(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

}  // namespace

std::string_view to_string(ParamType type) {
  switch (type) {
    case ParamType::kBool:
      return "bool";
    case ParamType::kInt:
      return "int";
    case ParamType::kDouble:
      return "double";
    case ParamType::kString:
      return "string";
  }
  return "?";
}

std::string format_param(const ParamValue& value) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return number_text(d); }
    std::string operator()(const std::string& s) const { return s; }
  };
  return std::visit(Visitor{}, value);
}

std::string ParamSpec::constraint_text() const {
  if (!choices.empty()) {
    std::string out = "one of: ";
    for (std::size_t i = 0; i < choices.size(); ++i) out += (i ? ", " : "") + choices[i];
    return out;
  }
  if (min && max) return "[" + number_text(*min) + ", " + number_text(*max) + "]";
  if (min) return ">= " + number_text(*min);
  if (max) return "<= " + number_text(*max);
  return "";
}

bool ParamSpec::check(const ParamValue& value, std::string& error) const {
  double number = 0;
  if (const auto* i = std::get_if<std::int64_t>(&value)) {
    number = static_cast<double>(*i);
  } else if (const auto* d = std::get_if<double>(&value)) {
    number = *d;
  } else if (const auto* s = std::get_if<std::string>(&value)) {
    if (!choices.empty()) {
      for (const auto& c : choices) {
        if (c == *s) return true;
      }
      error = "= '" + *s + "' is not " + constraint_text();
      return false;
    }
    return true;
  } else {
    return true;
  }
  if ((min && number < *min) || (max && number > *max)) {
    error = "= " + format_param(value) + (min && max ? " is out of range " : " must be ") + constraint_text();
    return false;
  }
  return true;
}

std::optional<ParamValue> ParamSpec::parse(std::string_view text, std::string& error) const {
  const std::string s(text);
  ParamValue value;
  switch (type) {
    case ParamType::kBool:
      if (s == "true" || s == "1") {
        value = true;
      } else if (s == "false" || s == "0") {
        value = false;
      } else {
        error = "= '" + s + "' is not a bool (true or false)";
        return std::nullopt;
      }
      break;
    case ParamType::kInt: {
      errno = 0;
      char* end = nullptr;
      const long long v = std::strtoll(s.c_str(), &end, 10);
      if (s.empty() || *end != '\0' || errno == ERANGE) {
        error = "= '" + s + "' is not an int";
        return std::nullopt;
      }
      value = static_cast<std::int64_t>(v);
      break;
    }
    case ParamType::kDouble: {
      errno = 0;
      char* end = nullptr;
      const double v = std::strtod(s.c_str(), &end);
      if (s.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
        error = "= '" + s + "' is not a finite number";
        return std::nullopt;
      }
      value = v;
      break;
    }
    case ParamType::kString:
      value = s;
      break;
  }
  if (!check(value, error)) return std::nullopt;
  return value;
}

}  // namespace fovea
