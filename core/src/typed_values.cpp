#include "starcal/typed_values.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "starcal/error.hpp"

namespace starcal {

std::uint64_t seedFromText(const std::string& text, const std::string& option) {
  const bool digits = !text.empty() && text.size() <= 19 && text.find_first_not_of("0123456789") == std::string::npos;
  if (!digits) throw InputError(option + ": '" + text + "' is not a whole number from 0 to 9999999999999999999");
  return std::strtoull(text.c_str(), nullptr, 10);
}

double positiveNumberFromText(const std::string& text, const std::string& option, const std::string& unit) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  const bool positive = !text.empty() && end == text.c_str() + text.size() && std::isfinite(value) && value > 0.0;
  if (!positive) throw InputError(option + ": '" + text + "' must be a positive number (" + unit + ")");
  return value;
}

void requireWithin(double value, double lowest, double highest, const std::string& option, const std::string& unit) {
  if (value >= lowest && value <= highest) return;
  const auto text = [](double number) {
    char formatted[32];
    std::snprintf(formatted, sizeof formatted, "%g", number);
    return std::string(formatted);
  };
  throw UsageError(option + ": " + text(value) + " is not in [" + text(lowest) + ", " + text(highest) + "]" +
                   (unit.empty() ? "" : " " + unit));
}

}  // namespace starcal
