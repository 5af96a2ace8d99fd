#pragma once
#include <CLI/CLI.hpp>
#include <memory>

namespace starcal::cli {

struct Commands;  // option storage of every subcommand (shared_ptr: it stays incomplete here)
std::shared_ptr<Commands> registerCommands(CLI::App& app);
// Runs the subcommand that was parsed; returns the process exit code (5, with one line, for an
// output the system would not write: a full disk stops every command so).
int runSelected(const CLI::App& app, Commands& commands);

}  // namespace starcal::cli
