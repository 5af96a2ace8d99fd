// A sequence of frames tracked (run --track): each frame hinted by the solution before it, moved
// on at the rate the two before it show, and searched lost in space when the hint is stale.
#include <gtest/gtest.h>

#include <cmath>

#include "starcal/error.hpp"
#include "starcal/json_io.hpp"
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
  Identification lost;
  sequence.record(lost);  // a frame not identified: the sequence starts again
  EXPECT_FALSE(sequence.next().has_value());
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
