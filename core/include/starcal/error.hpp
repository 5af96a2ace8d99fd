#pragma once
// Errors that reach the user as one line and a documented exit code.
#include <cerrno>
#include <stdexcept>
#include <string>
#include <system_error>

namespace starcal {

// Exit codes of the starcal CLI (documented in the README).
enum class ExitCode : int { kOk = 0, kInternal = 1, kUsage = 2, kBadInput = 3, kNoSolution = 4, kOutputFailed = 5 };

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

// An output the system would not write (exit 5): not the input's fault, and not a bug. Thrown by
// the file writers of files.hpp with the file it stands for (never its temporary) and the errno.
// A file system that is full, over quota or read-only refuses every write, not only this one:
// a batch then stops at once rather than fail each frame in turn (refusesEveryWrite).
class OutputError : public std::runtime_error {
 public:
  OutputError(const std::string& path, int error_number)
      : std::runtime_error(path + ": " + problemOf(error_number)), path_(path), error_number_(error_number) {}
  const std::string& path() const { return path_; }
  int errorNumber() const { return error_number_; }
  // The system's words, lower case: "no space left on device", "read-only file system".
  std::string problem() const { return problemOf(error_number_); }
  bool refusesEveryWrite() const { return error_number_ == ENOSPC || error_number_ == EDQUOT || error_number_ == EROFS; }
  // What lets the write succeed, for the user: "free space", "make it writable".
  std::string remedy() const {
    switch (error_number_) {
      case ENOSPC: return "free space";
      case EDQUOT: return "free space or raise the quota";
      case EROFS: return "make the file system writable";
      case EACCES:
      case EPERM: return "make the folder writable";
      default: return "fix the folder";
    }
  }

 private:
  // std::error_code's message is strerror's text, taken thread-safely.
  static std::string problemOf(int error_number) {
    std::string text = std::error_code(error_number, std::generic_category()).message();
    if (!text.empty() && text[0] >= 'A' && text[0] <= 'Z') text[0] = static_cast<char>(text[0] - 'A' + 'a');
    return text;
  }
  std::string path_;
  int error_number_;
};

}  // namespace starcal
