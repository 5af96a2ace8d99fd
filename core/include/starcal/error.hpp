#pragma once
// Errors that reach the user as one line and a documented exit code.
#include <stdexcept>
#include <string>

namespace starcal {

// Exit codes of the starcal CLI (documented in the README).
enum class ExitCode : int { kOk = 0, kInternal = 1, kUsage = 2, kBadInput = 3, kNoSolution = 4 };

// Bad input: a file or value the user gave us is wrong. The message names the file and field.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A usage mistake found only once the data are read (exit 2): a flag the data show is needed.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The data are valid but do not determine an answer (too few stars, degenerate geometry, ...).
class NoSolutionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace starcal
