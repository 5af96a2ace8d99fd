// SIGINT and SIGTERM end every command with exit 130 and a line saying so whenever they arrive:
// while the shared libraries initialise and the command line is parsed as much as during the
// work. Only the dynamic loader's own mapping and relocation of the libraries come before starcal
// can catch a signal; a signal then kills it (a shell says 128 + the signal), which no code of
// starcal's can prevent.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include "starcal_process.hpp"
#include "../core/scratch_folder.hpp"

extern char** environ;

namespace starcal {
namespace {

namespace fs = std::filesystem;

// "exit 130" or "killed by Terminated": a shell would report SIGINT's death as 130 too.
std::string howItEnded(int status) {
  return WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status)) : std::string("killed by ") + strsignal(WTERMSIG(status));
}

// A process has begun its libraries' initialisers (or main) once libc's malloc has grown a heap:
// the dynamic loader allocates from memory of its own, never from [heap]. So a signal sent after
// [heap] was seen comes after the loader, where starcal must catch it.
bool librariesHaveBegun(pid_t pid) {
  std::ifstream maps("/proc/" + std::to_string(pid) + "/maps");
  std::string line;
  while (std::getline(maps, line)) {
    if (line.find("[heap]") != std::string::npos) return true;
  }
  return false;
}

std::string textOf(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

struct SignalledRun {
  std::string ending;  // howItEnded
  bool sent_after_the_loader;
  std::string output;  // stdout and stderr together
};

// starcal started as a shell starts it (SIGINT and SIGTERM at their defaults, nothing blocked),
// sent `signal` `delay` after its exec: posix_spawn returns once the child has exec'd.
SignalledRun signalAfter(const std::vector<std::string>& arguments, int signal, std::chrono::microseconds delay,
                         const fs::path& output) {
  std::vector<std::string> words{STARCAL_BINARY};
  words.insert(words.end(), arguments.begin(), arguments.end());
  std::vector<char*> argv;
  for (auto& word : words) argv.push_back(word.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  posix_spawn_file_actions_addopen(&files, STDOUT_FILENO, output.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&files, STDOUT_FILENO, STDERR_FILENO);
  posix_spawnattr_t attributes;
  posix_spawnattr_init(&attributes);
  sigset_t none, interrupts;
  sigemptyset(&none);
  sigemptyset(&interrupts);
  sigaddset(&interrupts, SIGINT);
  sigaddset(&interrupts, SIGTERM);
  posix_spawnattr_setsigmask(&attributes, &none);
  posix_spawnattr_setsigdefault(&attributes, &interrupts);
  posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0], &files, &attributes, argv.data(), environ);
  posix_spawn_file_actions_destroy(&files);
  posix_spawnattr_destroy(&attributes);
  if (spawned != 0) return {std::string("not started: ") + std::strerror(spawned), false, ""};
  std::this_thread::sleep_for(delay);
  const bool after_the_loader = librariesHaveBegun(pid);
  ::kill(pid, signal);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return {howItEnded(status), after_the_loader, textOf(output)};
}

class Interrupts : public testing_support::ScratchFolderTest {
 protected:
  Interrupts() : ScratchFolderTest("starcal_interrupts_") {}
};

// The moment the handler used to miss (it was installed in main, after the libraries' 5 ms of
// initialisers and the parsing): a library's initialiser raising SIGTERM, deterministically.
TEST_F(Interrupts, ASigtermWhileTheSharedLibrariesInitialiseGivesExit130) {
  // ASan checks that its runtime is the first library; a preloaded one comes before it.
  const std::string preload = "LD_PRELOAD=" STARCAL_SIGTERM_WHILE_LIBRARIES_INITIALISE
                              " ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}verify_asan_link_order=0 ";
  const Outcome run = starcal("render --random 5 --quiet --out " + path("frames"), preload);
  EXPECT_EQ(run.exit_code, 130) << run.output;
  EXPECT_NE(run.output.find("starcal: interrupted"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(path("frames"))) << "the command ran on after the signal";
}

// Signals at random moments of a run's first 30 ms, where starting (loader, initialisers, parsing,
// the catalog) dominates: every one after the loader ends starcal with exit 130 and its line.
TEST_F(Interrupts, SigintOrSigtermAtAnyMomentOfTheFirst30MsAfterTheLoaderGivesExit130) {
  std::mt19937 random(20240611);
  std::uniform_int_distribution<int> delay_us(0, 30000);
  constexpr int kRuns = 50;
  int during_the_loader = 0;
  for (int k = 0; k < kRuns; ++k) {
    const int signal = k % 2 == 0 ? SIGTERM : SIGINT;
    const auto delay = std::chrono::microseconds(delay_us(random));
    const std::string frames = path("frames-" + std::to_string(k));
    const SignalledRun run = signalAfter({"render", "--random", "5000", "--quiet", "--out", frames}, signal, delay, path("output.txt"));
    const std::string what = std::string(strsignal(signal)) + " after " + std::to_string(delay.count()) + " us: " + run.ending +
                             ", said: " + run.output;
    const std::string killed = std::string("killed by ") + strsignal(signal);
    if (!run.sent_after_the_loader) {
      ++during_the_loader;
      EXPECT_TRUE(run.ending == "exit 130" || run.ending == killed) << what;
      continue;
    }
    EXPECT_EQ(run.ending, "exit 130") << what;
    EXPECT_NE(run.output.find("interrupted"), std::string::npos) << what;
  }
  std::printf("%d of %d signals came while the dynamic loader still ran (killed by the signal: allowed)\n", during_the_loader, kRuns);
}

}  // namespace
}  // namespace starcal
