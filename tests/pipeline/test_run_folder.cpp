// A run folder belongs to one writer, whatever happens to its lock file, and is told apart from
// the image folder by what it is, not by how its path is spelt.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "starcal/error.hpp"
#include "starcal/run_folder.hpp"
#include "../core/scratch_folder.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

class RunFolders : public testing_support::ScratchFolderTest {
 protected:
  RunFolders() : ScratchFolderTest("starcal_run_folder_") {}
  // The message a refused second writer gets, or "" when it was let in.
  static std::string refusalOfASecondWriter(const std::string& dir) {
    try {
      const RunFolder second(dir);
    } catch (const InputError& error) {
      return error.what();
    }
    return "";
  }
};

TEST_F(RunFolders, DeletingTheLockFileWhileARunWritesLetsNoSecondWriterIn) {
  const RunFolder first(path("run"));
  fs::remove(path("run/.starcal-lock"));
  EXPECT_EQ(refusalOfASecondWriter(path("run")),
            path("run") + ": another starcal is writing into this folder; wait for it to finish or choose another --out");
  EXPECT_FALSE(fs::exists(path("run/.starcal-lock"))) << "the refused writer made a lock file of its own";
  EXPECT_THROW(requireNoWriterIn(path("run")), InputError);
}

TEST_F(RunFolders, ASecondWriterIsToldTheHoldersPidWhileTheLockFileIsThere) {
  const RunFolder first(path("run"));
  EXPECT_EQ(refusalOfASecondWriter(path("run")), path("run") + ": another starcal (PID " + std::to_string(::getpid()) +
                                                     ") is writing into this folder; wait for it to finish or choose another --out");
}

TEST_F(RunFolders, TheSameFolderByASymlinkOrADotDotPathIsTheSameLock) {
  const RunFolder first(path("run"));
  fs::create_directory_symlink(path("run"), path("link"));
  fs::create_directories(path("other"));
  EXPECT_NE(refusalOfASecondWriter(path("link")), "");
  EXPECT_NE(refusalOfASecondWriter(path("other/../run")), "");
}

TEST_F(RunFolders, TheLockIsFreeOnceItsWriterIsDone) {
  { const RunFolder first(path("run")); }
  EXPECT_EQ(refusalOfASecondWriter(path("run")), "");
  EXPECT_NO_THROW(requireNoWriterIn(path("run")));
}

TEST_F(RunFolders, AnOutThatIsTheImageFolderByASymlinkOrADotDotPathOverlapsIt) {
  fs::create_directories(path("images/sub"));
  fs::create_directory_symlink(path("images"), path("link"));
  EXPECT_TRUE(foldersOverlap(path("link"), path("images")));
  EXPECT_TRUE(foldersOverlap(path("link/new"), path("images")));  // inside it, not yet made
  EXPECT_TRUE(foldersOverlap(path("images/sub/../.."), path("images")));  // holding it
  EXPECT_TRUE(foldersOverlap(path("images/sub/.."), path("link")));
  EXPECT_FALSE(foldersOverlap(path("out"), path("images")));
  EXPECT_FALSE(foldersOverlap(path("images-out"), path("images")));
}

// What the child of bindMountedOverlap exits with when it cannot mount: the test is skipped.
constexpr int kCannotMount = 77;

// foldersOverlap of `out` and `images` with `bind` a bind mount of `source`, asked in a child in
// a mount namespace of its own (root's, else a user namespace's): 1 or 0, or kCannotMount.
int bindMountedOverlap(const std::string& source, const std::string& bind, const std::string& out, const std::string& images) {
  const pid_t child = ::fork();
  if (child == 0) {
    const bool own_namespace = ::unshare(CLONE_NEWNS) == 0 || ::unshare(CLONE_NEWUSER | CLONE_NEWNS) == 0;
    const bool mounted = own_namespace && ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) == 0 &&
                         ::mount(source.c_str(), bind.c_str(), nullptr, MS_BIND, nullptr) == 0;
    ::_exit(!mounted ? kCannotMount : foldersOverlap(out, images) ? 1 : 0);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST_F(RunFolders, AnOutThatIsABindMountOfTheImageFolderOrOfAFolderHoldingItOverlapsIt) {
  fs::create_directories(path("images"));
  fs::create_directories(path("bind"));
  const int same = bindMountedOverlap(path("images"), path("bind"), path("bind"), path("images"));
  if (same == kCannotMount) GTEST_SKIP() << "no mount namespace here: a bind mount cannot be made";
  EXPECT_EQ(same, 1) << "--out a bind mount of the image folder was taken for another folder";
  EXPECT_EQ(bindMountedOverlap(path("images"), path("bind"), path("bind/sub"), path("images")), 1);
  EXPECT_EQ(bindMountedOverlap(dir_.string(), path("bind"), path("bind"), path("images")), 1);  // holds it
  fs::create_directories(path("elsewhere"));
  EXPECT_EQ(bindMountedOverlap(path("elsewhere"), path("bind"), path("bind"), path("images")), 0);
}

}  // namespace
}  // namespace starcal
