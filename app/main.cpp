// starcal: render -> detect -> identify -> calibrate for wide-field star sensors.
// Thin CLI: each subcommand maps its flags onto a library call in commands.cpp.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "cli_common.hpp"
#include "commands.hpp"
#include "starcal/error.hpp"

namespace {

// SIGINT/SIGTERM give exit 130 from the process's first moments, not only once main() has begun:
// the dynamic loader calls .preinit_array before the initialisers of any shared library (OpenCV
// and the libraries it brings, TBB, LAPACK, X11, libstdc++: some 5 ms of a loaded 2-core
// machine's start-up, in which a signal killed starcal with 143, as a handler installed first
// thing in main() still lets it). Only the loader's own mapping and relocation come before.
void installInterruptHandlerAtLoad(int, char**, char**) { starcal::cli::installInterruptHandler(); }
[[gnu::used, gnu::section(".preinit_array")]] void (*interrupt_handler_at_load)(int, char**, char**) =
    installInterruptHandlerAtLoad;

}  // namespace

int main(int argc, char** argv) {
  using starcal::ExitCode;
  CLI::App app{"starcal: star sensor rendering, detection, identification and calibration"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  app.set_version_flag("--version", "starcal " STARCAL_VERSION);
  auto commands = starcal::cli::registerCommands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& help) {
    return app.exit(help);
  } catch (const CLI::CallForAllHelp& help) {
    return app.exit(help);
  } catch (const CLI::CallForVersion& version) {
    return app.exit(version);
  } catch (const CLI::ParseError& error) {
    // A misspelt option or command ("did you mean --from-images?") is the commonest mistake.
    std::fprintf(stderr, "starcal: %s%s (see --help)\n", error.what(), starcal::cli::suggestionFor(app, argc, argv).c_str());
    return static_cast<int>(ExitCode::kUsage);
  }
  try {
    return starcal::cli::runSelected(app, *commands);
  } catch (const starcal::UsageError& error) {
    std::fprintf(stderr, "starcal: %s (see --help)\n", error.what());
    return static_cast<int>(ExitCode::kUsage);
  } catch (const starcal::InputError& error) {
    std::fprintf(stderr, "starcal: error: %s\n", error.what());
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const starcal::NoSolutionError& error) {
    std::fprintf(stderr, "starcal: no solution: %s\n", error.what());
    return static_cast<int>(ExitCode::kNoSolution);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "starcal: internal error: %s\n", error.what());
    return static_cast<int>(ExitCode::kInternal);
  }
}
