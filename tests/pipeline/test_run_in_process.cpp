// A run and a merge in process, as the CLI calls them: a run stopped part way and resumed gives
// the run it would have been, and the shards of a run merged give that run's summary.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

extern "C" {
#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>
}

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

// The rms distance (px) between where a WCS header file puts the frame's matched stars and
// their spots, read by WCSLIB (the reference implementation astropy and DS9 use).
double wcsResidualRmsPx(const std::string& file, const CalibrationFrame& frame) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  std::string header = bytes.str();
  int rejected = 0, count = 0;
  wcsprm* wcs = nullptr;
  EXPECT_EQ(wcspih(header.data(), static_cast<int>(header.size() / 80), WCSHDR_all, 0, &rejected, &count, &wcs), 0) << file;
  if (count < 1) return 1e9;
  EXPECT_EQ(wcsset(wcs), 0);
  double sum = 0.0;
  for (const CalibrationStar& star : frame.stars) {
    double ra = 0.0, dec = 0.0;
    raDecFromUnitVector(star.reference, ra, dec);
    double world[2] = {ra, dec}, phi, theta, imgcrd[2], pixcrd[2];
    int status = 0;
    EXPECT_EQ(wcss2p(wcs, 1, 2, world, &phi, &theta, imgcrd, pixcrd, &status), 0);
    sum += std::pow(pixcrd[0] - 1.0 - star.x_px, 2) + std::pow(pixcrd[1] - 1.0 - star.y_px, 2);
  }
  wcsvfree(&count, &wcs);
  return std::sqrt(sum / frame.stars.size());
}

// Beside each saved frame's own WCS, the run writes one through its recommended calibration: the
// calibrated camera's SIP terms and the attitude refitted through it put the frame's stars on
// their spots to the centroids' noise (0.05 px per axis for these frames).
TEST_F(RunsInProcess, EachSolvedFramesCalibratedWcsPutsItsStarsOnTheirSpots) {
  RunOptions options = rendered("calibrated-wcs");
  options.save_frames = SaveFrames::kAll;
  const RunResult result = runPipeline(options);
  ASSERT_NE(result.joint(), nullptr);
  int frames = 0;
  for (const FrameRecord& record : result.frames) {
    ASSERT_TRUE(record.id.solved) << record.image;
    const std::string stem = path("calibrated-wcs/" + frameNameOf(record.image));
    const std::vector<CalibrationFrame> frame = calibrationFrames({record.id}, result.catalog);
    ASSERT_EQ(frame.size(), 1u);
    EXPECT_LT(wcsResidualRmsPx(stem + ".calibrated.wcs", frame.front()), 0.12) << stem;
    EXPECT_LT(wcsResidualRmsPx(stem + ".wcs", frame.front()), 0.5) << stem;  // the frame's own fit, for scale
    ++frames;
  }
  EXPECT_EQ(frames, 6);
  // A rendered frame not saved has no image for a WCS to describe: neither is written.
  const RunResult unsaved = runPipeline(rendered("unsaved"));
  EXPECT_FALSE(std::filesystem::exists(path("unsaved/" + frameNameOf(unsaved.frames.front().image) + ".calibrated.wcs")));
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
