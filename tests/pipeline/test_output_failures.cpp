// Outputs the system refuses to write. A full disk is met here through /dev/full, which fails
// every write with ENOSPC as a full file system does, so that these tests run everywhere;
// tests/cli/mounted_folders.sh fills a real (tmpfs) file system where mounting is allowed.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/frames.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

bool haveDevFull() { return ::access("/dev/full", W_OK) == 0; }

// Writes a frame-sized output to /dev/full as if it were `named_as`.
void writeToAFullDisk(const std::string& named_as) {
  FileWriter file("/dev/full", named_as);
  const std::string spots(64 * 1024, 'x');
  file.write(spots.data(), spots.size());
  file.finish(Durability::kSynced);
}

TEST(OutputFailures, AWriteToAFullDiskNamesTheFileItStandsForAndSaysNoSpaceLeft) {
  if (!haveDevFull()) GTEST_SKIP() << "/dev/full is not writable here";
  try {
    writeToAFullDisk("OUT/frame_0007.id.json");
    FAIL() << "a write to /dev/full succeeded";
  } catch (const OutputError& error) {
    EXPECT_STREQ(error.what(), "OUT/frame_0007.id.json: no space left on device");
    EXPECT_EQ(error.errorNumber(), ENOSPC);
    EXPECT_TRUE(error.refusesEveryWrite());
    EXPECT_EQ(error.remedy(), "free space");
  }
}

TEST(OutputFailures, AFullDiskEndsABatchAtTheFrameThatMetItWithNoFrameSkippedOrBegunAfter) {
  if (!haveDevFull()) GTEST_SKIP() << "/dev/full is not writable here";
  std::atomic<int> begun{0};
  std::vector<std::string> skipped;
  BatchHooks hooks;
  hooks.skipped = [&](const std::string& error) { skipped.push_back(error); };
  const auto work = [&](int frame) {
    ++begun;
    if (frame >= 3) writeToAFullDisk("OUT/frame_000" + std::to_string(frame) + ".spots.json");
  };
  EXPECT_THROW(runBatch(10, 1, work, hooks), OutputError);
  EXPECT_EQ(begun.load(), 4) << "frames were begun after the disk was full";
  EXPECT_TRUE(skipped.empty()) << "a full disk was reported as a bad frame: " << skipped.front();
}

TEST(OutputFailures, AFullDiskEndsABatchOnManyThreadsAfterOnlyTheFramesInHand) {
  if (!haveDevFull()) GTEST_SKIP() << "/dev/full is not writable here";
  constexpr int kThreads = 4;
  std::atomic<int> begun{0};
  EXPECT_THROW(runBatch(1000, kThreads, [&](int) {
                 ++begun;
                 writeToAFullDisk("OUT/frame.png");
               }),
               OutputError);
  EXPECT_LE(begun.load(), kThreads);
}

// A file the system refuses for that file alone (here: its folder is a file) is a bad frame like
// any other: skipped, named, the others done.
TEST(OutputFailures, AWriteRefusedForOneFileAloneSkipsThatFrameOnly) {
  const fs::path dir = fs::temp_directory_path() / ("starcal_output_failures_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream((dir / "not-a-folder").string()) << "x";
  std::vector<std::string> skipped;
  BatchHooks hooks;
  hooks.skipped = [&](const std::string& error) { skipped.push_back(error); };
  const BatchOutcome outcome = runBatch(
      4, 1,
      [&](int frame) {
        const fs::path folder = frame == 1 ? dir / "not-a-folder" : dir;
        writeFileAtomically((folder / ("frame_" + std::to_string(frame) + ".json")).string(), "{}\n");
      },
      hooks);
  EXPECT_EQ(outcome.failed(), 1);
  ASSERT_EQ(skipped.size(), 1u);
  EXPECT_EQ(skipped[0], (dir / "not-a-folder" / "frame_1.json").string() + ": not a directory");
  EXPECT_TRUE(fs::exists(dir / "frame_3.json"));
  fs::remove_all(dir);
}

// The pattern database of a cache folder that cannot be written is built each run: said once
// (a field search builds dozens of databases), with the reason; the database is still given.
TEST(OutputFailures, APatternCacheThatCannotBeWrittenIsToldOnceAndTheDatabaseStillBuilt) {
  const fs::path dir = fs::temp_directory_path() / ("starcal_unwritable_cache_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream((dir / "file").string()) << "a file where the cache folder should be";
  const std::string cache = (dir / "file" / "cache").string();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const PatternDatabaseOptions nominal = patternOptionsFor(loadSensor(assetPath("sensors/he2016.json")).nominal, catalog);
  PatternDatabaseOptions wider = nominal;
  wider.max_edge_deg *= 1.1;
  ::testing::internal::CaptureStderr();
  const PatternDatabase first = cachedPatternDatabase(catalog, nominal, cache);
  const PatternDatabase second = cachedPatternDatabase(catalog, wider, cache);
  const std::string told = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(told, "starcal: warning: cache " + cache +
                      ": cannot write the pattern database (not a directory); it is rebuilt each run\n");
  EXPECT_GT(first.size(), 0u);
  EXPECT_GT(second.size(), 0u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace starcal
