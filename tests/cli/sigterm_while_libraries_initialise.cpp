// Preloaded into starcal by tests/cli/test_interrupts.cpp (LD_PRELOAD): a SIGTERM that arrives
// while the shared libraries' initialisers run, before main(), as a scheduler's or a user's
// signal right after start-up does. starcal must end with its own exit 130, not be killed (143).
#include <csignal>

namespace {

[[gnu::constructor]] void sigtermWhileTheLibrariesInitialise() { std::raise(SIGTERM); }

}  // namespace
