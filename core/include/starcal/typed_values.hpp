#pragma once
// Values as a user types them (a flag's text, a file's field): parsed and checked once, for
// every door. InputError "<option>: ..." naming what was typed and what is allowed.
#include <cstdint>
#include <string>

namespace starcal {

// A seed: a whole number from 0 to 9999999999999999999 (a "-1" is refused, not wrapped round).
std::uint64_t seedFromText(const std::string& text, const std::string& option);
// A finite number > 0, its unit said in the message: "'-1' must be a positive number (mm)".
double positiveNumberFromText(const std::string& text, const std::string& option, const std::string& unit);
// A value in [lowest, highest], else UsageError "<option>: 0.1 is not in [0.5, 170] deg" (the
// unit left out when empty).
void requireWithin(double value, double lowest, double highest, const std::string& option, const std::string& unit = "");

}  // namespace starcal
