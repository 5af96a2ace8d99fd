#pragma once
// Small helpers shared by the CLI subcommands.
#include <CLI/CLI.hpp>
#include <csignal>
#include <mutex>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"

namespace starcal::cli {

// Parses "RA,DEC,ROLL" in degrees; throws InputError naming the option.
Attitude parsePointing(const std::string& text);
// Pattern-database cache: $STARCAL_CACHE_DIR, else $XDG_CACHE_HOME/starcal, else
// ~/.cache/starcal; empty (no cache) when none of them is set.
std::string defaultCacheDir();
// "a,b,c" -> {"a", "b", "c"} (empty items dropped).
std::vector<std::string> splitList(const std::string& text);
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

// While alive, SIGINT and SIGTERM only raise a flag, so that work in hand finishes and every
// file is either whole or absent. (The flag is the one piece of process-wide state: a signal
// handler can reach nothing else.)
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;
  bool requested() const;

 private:
  struct sigaction* previous_ = nullptr;
};

}  // namespace starcal::cli
