// A sequence of frames tracked (run --track): each frame hinted by the solution before it, moved
// on at the rate the two before it show, and searched lost in space when the hint is stale.
#include <gtest/gtest.h>

#include <cmath>

#include "starcal/error.hpp"
#include "starcal/json_io.hpp"
#include "starcal/frame_table.hpp"
#include "starcal/requests.hpp"
#include "starcal/run.hpp"
#include "../core/scratch_folder.hpp"

namespace starcal {
namespace {

Identification solvedAt(const Attitude& attitude) {
  Identification id;
  id.solved = true;
  id.attitude = attitude;
  return id;
}

TEST(TrackedSequence, HintsEachFrameWithTheLastSolutionMovedOnAtTheRateOfTheTwoBeforeIt) {
  TrackedSequence sequence(2.0);
  EXPECT_FALSE(sequence.next().has_value());  // nothing solved yet: lost in space
  sequence.record(solvedAt({100.0, 20.0, 30.0}));
  ASSERT_TRUE(sequence.next().has_value());
  EXPECT_NEAR(sequence.next()->attitude.ra_deg, 100.0, 1e-9);
  EXPECT_EQ(sequence.next()->uncertainty_deg, 2.0);
  sequence.record(solvedAt({100.5, 20.0, 30.0}));
  // Turning 0.5 deg in RA a frame at Dec 20: the next frame is expected 0.5 deg further on.
  EXPECT_NEAR(sequence.next()->attitude.ra_deg, 101.0, 1e-6);
  EXPECT_NEAR(sequence.next()->attitude.dec_deg, 20.0, 1e-6);
  EXPECT_NEAR(sequence.next()->attitude.roll_deg, 30.0, 1e-6);
}

TEST(TrackedSequence, AFrameNotIdentifiedLeavesTheHintCoastingAtTheRateUntilTooManyAreLost) {
  TrackedSequence sequence(2.0);
  sequence.record(solvedAt({100.0, 20.0, 30.0}));
  sequence.record(solvedAt({100.5, 20.0, 30.0}));
  const Identification lost;
  sequence.record(lost);  // frame 3 lost: frame 4 is expected two steps on
  ASSERT_TRUE(sequence.next().has_value());
  EXPECT_NEAR(sequence.next()->attitude.ra_deg, 101.5, 1e-6);
  // Found again after the gap: its rate is not known until the next frame.
  sequence.record(solvedAt({101.5, 20.0, 30.0}));
  EXPECT_NEAR(sequence.next()->attitude.ra_deg, 101.5, 1e-6);
  for (int k = 0; k < 60; ++k) sequence.record(lost);
  EXPECT_FALSE(sequence.next().has_value());  // lost for long: lost in space again
}

class TrackedRuns : public testing_support::ScratchFolderTest {
 protected:
  TrackedRuns() : ScratchFolderTest("starcal_tracked_runs_") {}
  RunOptions tracked(const std::string& out) const {
    RunOptions options;
    options.sensor = loadSensor(assetPath("sensors/he2016.json"));
    options.sensor_label = "he2016.json";
    options.frames = 6;
    options.seed = 8;
    options.pointing = Attitude{83.8, -5.4, 12.0};
    options.save_frames = SaveFrames::kNone;
    options.out = path(out);
    options.track = true;
    return options;
  }
};

TEST_F(TrackedRuns, EveryFrameAfterTheFirstIsIdentifiedNearTheOneBeforeIt) {
  const RunResult result = runPipeline(tracked("steady"));
  ASSERT_EQ(result.frames.size(), 6u);
  EXPECT_TRUE(result.frames[0].id.mode.empty());  // the first has no hint
  for (std::size_t k = 1; k < result.frames.size(); ++k) {
    EXPECT_TRUE(result.frames[k].id.solved);
    EXPECT_EQ(result.frames[k].id.mode, "tracking") << result.frames[k].id.mode_note;
    ASSERT_TRUE(result.frames[k].truth.has_value());
    EXPECT_LT(boresightSeparationDeg(result.frames[k].id.attitude, result.frames[k].truth->attitude), 0.01);
  }
  const Identification written = loadIdentification(path("steady/frame_0003.id.json"));
  EXPECT_EQ(written.mode, "tracking");
  EXPECT_EQ(readJsonFile(path("steady/run.json")).at("track_hint_deg"), kSequenceHintDeg);
}

TEST_F(TrackedRuns, RandomAttitudesAreNoSequence) {
  RunOptions options = tracked("random");
  options.pointing.reset();
  EXPECT_THROW(options.validate(), UsageError);
}

TEST_F(TrackedRuns, ARenderedSequenceTurnsAtItsRateAndTheFrameTableSaysHowEachWasIdentifiedAndHowFastItTurned) {
  RunOptions options = tracked("turning");
  options.pointing.reset();  // from a random attitude
  options.frames = 8;
  options.conditions.motion.rate_deg_per_s = Eigen::Vector3d(0.0, 1.0, 0.0);
  options.conditions.motion.exposure_s = 0.1;
  options.conditions.motion.interval_s = 0.1;
  const RunResult result = runPipeline(options);
  ASSERT_EQ(result.frame_table.size(), 8u);
  for (std::size_t k = 1; k < result.frame_table.size(); ++k) {
    const FrameTableRow& row = result.frame_table[k];
    EXPECT_EQ(row.mode, "tracking") << k;
    ASSERT_TRUE(row.rate_deg_per_s.has_value()) << k;
    EXPECT_NEAR(*row.rate_deg_per_s, 1.0, 0.02) << k;
    EXPECT_NEAR(*row.turn_deg, 0.1, 0.002) << k;
    EXPECT_LT(boresightSeparationDeg(result.frames[k].id.attitude, result.frames[k].truth->attitude), 0.01);
  }
  const std::vector<FrameTableRow> read = readFrameTable(path("turning/frames.csv"));
  EXPECT_EQ(read[3].mode, "tracking");
  EXPECT_EQ(read[3].rate_deg_per_s, result.frame_table[3].rate_deg_per_s);
  // The run records what makes its frames: the rate and exposure in the sensor, the interval.
  const auto record = readJsonFile(path("turning/run.json"));
  EXPECT_EQ(record.at("conditions").at("interval_s"), 0.1);
  EXPECT_EQ(record.at("sensor_contents").at("angular_rate_deg_per_s")[1], 1.0);
}

TEST_F(TrackedRuns, MotionAndClutterAreForRenderedFramesOnly) {
  RunOptions options = tracked("images");
  options.from_images = path("nowhere");
  options.conditions.clutter.cosmic_rays = 5;
  EXPECT_THROW(options.validate(), UsageError);
}

// eval-identify's sequences, at the rates and in the clutter a tracker in orbit sees.
IdentificationCampaign campaignOf(int frames, double rate_deg_s, double exposure_s, bool track, int sequence_frames = 100) {
  EvalIdentifyRequest request;
  request.frames = frames;
  request.sequence_frames = sequence_frames;
  request.seed = 5;
  request.conditions.motion.rate_deg_per_s = Eigen::Vector3d(0.0, rate_deg_s, 0.0);
  request.conditions.motion.exposure_s = exposure_s;
  request.conditions.motion.interval_s = 0.1;
  request.track = track;
  return evalIdentifyRequested(request);
}

TEST(TrackedCampaigns, SequencesAtOneDegreePerSecondAreEveryFrameTrackedAndRight) {
  const IdentificationCampaign campaign = campaignOf(200, 1.0, 0.1, true);
  EXPECT_EQ(campaign.evaluation.solved, 200);
  EXPECT_EQ(campaign.evaluation.frames_with_wrong, 0);
  EXPECT_EQ(campaign.sequences, 2);
  EXPECT_EQ(campaign.acquired_sequences, 2);
  EXPECT_EQ(campaign.tracked_frames, 200);
}

TEST(TrackedCampaigns, AShortExposureOfFiveToEightStarsIsTrackedWhereLostInSpaceFails) {
  // 3 ms: the he2016 camera's frames hold a few to a dozen stars; short sequences, many skies.
  const IdentificationCampaign tracked = campaignOf(200, 0.5, 0.003, true, 10);
  const IdentificationCampaign lost = campaignOf(200, 0.5, 0.003, false, 10);
  const auto bin = [](const IdentificationCampaign& c) { return c.by_detected_stars[2]; };  // 5-8 stars
  ASSERT_EQ(bin(tracked).fewest, 5);
  ASSERT_GT(bin(tracked).frames, 30);
  EXPECT_GE(bin(tracked).solved, 0.95 * bin(tracked).frames);
  EXPECT_LT(bin(lost).solved, bin(tracked).solved);
  EXPECT_EQ(tracked.evaluation.frames_with_wrong, 0);
  EXPECT_EQ(lost.evaluation.frames_with_wrong, 0);
}

TEST(TrackedCampaigns, FramesWithHundredsOfHotPixelsAndFiftyHitsAreIdentifiedAndRight) {
  Clutter clutter;
  clutter.hot_pixels = 500;
  clutter.cosmic_rays = 50;
  EvalIdentifyRequest request;
  request.frames = 200;
  request.conditions.clutter = clutter;
  const IdentificationCampaign campaign = evalIdentifyRequested(request);
  EXPECT_GE(campaign.evaluation.solved, 199);
  EXPECT_EQ(campaign.evaluation.frames_with_wrong, 0);
  EXPECT_GT(campaign.rejected_per_frame_mean, 500.0);
}

TEST(TrackedCampaigns, TrackingNeedsASequence) {
  EvalIdentifyRequest request;
  request.track = true;
  EXPECT_THROW(request.validate(), UsageError);
}

TEST(TrackingStages, AStaleHintFallsBackToLostInSpaceAndSaysSo) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const FieldDatabases databases(catalog, sensor.nominal, kRenderedFocalTolerance, "");
  FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  const Attitude truth{200.0, 40.0, 75.0};
  const SimulatedFrame frame = simulateFrame(stages, truth, 3);
  stages.hint = AttitudeHint{Attitude{210.0, 40.0, 75.0}, 2.0};  // 7.7 deg away
  const Identification id = stages.identifyStars(frame.spots);
  ASSERT_TRUE(id.solved) << id.reason;
  EXPECT_EQ(id.mode, "lost_in_space");
  EXPECT_NE(id.mode_note.find("tracking failed"), std::string::npos) << id.mode_note;
  EXPECT_LT(boresightSeparationDeg(id.attitude, truth), 0.01);
}

}  // namespace
}  // namespace starcal
