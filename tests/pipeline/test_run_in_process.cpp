// A run and a merge in process, as the CLI calls them: a run stopped part way and resumed gives
// the run it would have been, and the shards of a run merged give that run's summary.
#include <gtest/gtest.h>

#include <string>

#include "starcal/json_io.hpp"
#include "starcal/run.hpp"
#include "../core/scratch_folder.hpp"

namespace starcal {
namespace {

class RunsInProcess : public testing_support::ScratchFolderTest {
 protected:
  RunsInProcess() : ScratchFolderTest("starcal_run_in_process_") {}
  RunOptions rendered(const std::string& out) const {
    RunOptions options;
    options.sensor = loadSensor(assetPath("sensors/he2016.json"));
    options.sensor_label = "he2016.json";
    options.frames = 6;
    options.seed = 31;
    options.save_frames = SaveFrames::kNone;
    options.out = path(out);
    return options;
  }
  // summary.json as written, the part that does not depend on the clock.
  static nlohmann::json summaryOf(const RunResult& result) { return toJson(result.summary); }
};

TEST_F(RunsInProcess, ARunStoppedAfterTwoFramesAndResumedIsTheRunItWouldHaveBeen) {
  const RunResult whole = runPipeline(rendered("whole"));
  ASSERT_FALSE(whole.stopped);

  int done = 0;
  BatchHooks stop_after_two;
  stop_after_two.frame_done = [&done] { ++done; };
  stop_after_two.stop_requested = [&done] { return done >= 2; };
  {
    const RunResult stopped = runPipeline(rendered("resumed"), stop_after_two);
    EXPECT_TRUE(stopped.stopped);
    EXPECT_GT(stopped.interrupted, 0);
    EXPECT_FALSE(std::filesystem::exists(path("resumed/summary.json")));  // nothing past the frames
  }
  RunOptions resume = rendered("resumed");
  resume.resume = true;
  const RunResult resumed = runPipeline(resume);
  ASSERT_FALSE(resumed.stopped);
  EXPECT_EQ(summaryOf(resumed), summaryOf(whole));
  EXPECT_EQ(readJsonFile(path("resumed/summary.json")), readJsonFile(path("whole/summary.json")));
}

TEST_F(RunsInProcess, TheShardsOfARunMergedGiveThatRunsSummary) {
  const RunResult whole = runPipeline(rendered("whole"));
  std::vector<std::string> shards;
  for (int k = 1; k <= 2; ++k) {
    RunOptions shard = rendered("shard-" + std::to_string(k));
    shard.shard = Shard{k, 2};
    const RunResult part = runPipeline(shard);
    ASSERT_FALSE(part.stopped);
    shards.push_back(shard.out);
  }
  const RunResult merged = mergeShards(shards, path("merged"), kAutomaticCatalog, false, MergeCalibration::kRefit);
  EXPECT_EQ(summaryOf(merged), summaryOf(whole));
}

}  // namespace
}  // namespace starcal
