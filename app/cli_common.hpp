#pragma once
// Small helpers shared by the CLI subcommands.
#include <CLI/CLI.hpp>
#include <mutex>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"

namespace starcal::cli {

// Parses "RA,DEC,ROLL" in degrees; throws InputError naming the option.
Attitude parsePointing(const std::string& text);
// Creates the output folder (and parents); throws InputError when that is impossible.
void ensureDirectory(const std::string& path);
// Thread-safe. Prints a progress line every so often (or a bar on a terminal) unless quiet.
class Progress {
 public:
  Progress(std::string label, int total, bool quiet);
  void step();
  void finish();

 private:
  std::string label_;
  int total_;
  int done_ = 0;
  bool quiet_;
  bool terminal_;
  int last_percent_ = -1;
  std::mutex mutex_;
};

}  // namespace starcal::cli
