#pragma once
// The name a typo meant: one rule for every place that answers a misspelt name (an option, a
// command, a field of a file) with "did you mean ...?".
#include <string>
#include <vector>

namespace starcal {

// Edits (insert, delete, replace) between two words.
std::size_t editDistance(const std::string& a, const std::string& b);
// The known name nearest to `typed` when it is near enough to be what was meant (at most a third
// of its letters, and at least two, edited); "" otherwise.
std::string nearestName(const std::string& typed, const std::vector<std::string>& known);

}  // namespace starcal
