// The per-frame path and the batch runner, in process: what every command goes through.
#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>

#include "starcal/error.hpp"
#include "starcal/frames.hpp"
#include "starcal/jobs.hpp"
#include "starcal/json_io.hpp"
#include "starcal/run.hpp"

namespace starcal {
namespace {

struct World {
  Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
};

const World& world() {
  static const World w;
  return w;
}

// An 8-bit photograph-like frame: a rendered frame's counts scaled into 0..255, so that its
// saturation can only be read from the data.
LoadedImage photographLike(std::uint64_t seed) {
  const RenderedFrame frame = renderFrame(world().sensor, world().catalog, {80.0, 20.0, 0.0}, seed);
  LoadedImage image;
  image.bits = 8;
  image.channels = 1;
  image.max_value = 255.0;
  image.image.width = image.counts.width = frame.width;
  image.image.height = image.counts.height = frame.height;
  for (std::uint16_t adu : frame.adu) {
    const auto value = static_cast<std::uint16_t>(std::min(255.0, adu / 16.0));
    image.counts.pixels.push_back(value);
    image.image.pixels.push_back(value);
  }
  return image;
}

Sensor geometryOnly(const Sensor& described) {
  const CameraModel& c = described.nominal;
  return sensorFromFocalLength(c.width_px, c.height_px, c.focal_mm, c.pitch_mm, "test");
}

TEST(SpotFinder, ACameraKnownByItsGeometryDetectsExactlyAsNoCameraAtAll) {
  const LoadedImage image = photographLike(3);
  const Sensor camera = geometryOnly(world().sensor);
  const SpotList without = SpotFinder::forSensor(nullptr).detect(image);
  const SpotList with = SpotFinder::forSensor(&camera).detect(image);
  ASSERT_GT(without.spots.size(), 5u);
  EXPECT_EQ(toJson(with), toJson(without));
}

TEST(SpotFinder, WithoutADetectorTheSaturationComesFromTheImage) {
  const Sensor camera = geometryOnly(world().sensor);
  const SpotFinder finder = SpotFinder::forSensor(&camera);
  EXPECT_TRUE(finder.saturation_from_data);
  EXPECT_EQ(finder.options.gain_e_per_adu, DetectOptions{}.gain_e_per_adu);
  EXPECT_EQ(finder.options.psf_sigma_px, DetectOptions{}.psf_sigma_px);
}

TEST(SpotFinder, ADescribedDetectorGivesItsGainSaturationAndPsf) {
  const SpotFinder finder = SpotFinder::forSensor(&world().sensor, CentroidMethod::kWeightedCog, 7.0);
  const DetectOptions expected = detectOptionsFor(world().sensor, CentroidMethod::kWeightedCog);
  EXPECT_FALSE(finder.saturation_from_data);
  EXPECT_EQ(finder.options.saturation_adu, expected.saturation_adu);
  EXPECT_EQ(finder.options.gain_e_per_adu, expected.gain_e_per_adu);
  EXPECT_EQ(finder.options.method, CentroidMethod::kWeightedCog);
  EXPECT_EQ(finder.options.threshold_sigma, 7.0);
}

TEST(FrameStages, SolveIsDetectThenIdentify) {
  const World& w = world();
  const FieldDatabases databases(w.catalog, w.sensor.nominal, kRenderedFocalTolerance, "");
  const FrameStages stages =
      FrameStages::forSensor(w.sensor, w.catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  const RenderedFrame frame = renderFrame(w.sensor, w.catalog, {200.0, -30.0, 10.0}, 11);
  const LoadedImage counts = loadedFromCounts(countsFromFrame(frame));
  const FrameStages::Solution solution = stages.solve(counts);
  ASSERT_TRUE(solution.identification.solved) << solution.identification.reason;
  EXPECT_EQ(toJson(solution.spots), toJson(stages.detect(counts)));
  Identification again = stages.identifyStars(solution.spots);
  again.time_ms = solution.identification.time_ms;
  EXPECT_EQ(toJson(again), toJson(solution.identification));
}

TEST(FrameStages, ARenderedFrameSimulatedInMemoryMatchesTheSameFrameDetectedAsCounts) {
  const World& w = world();
  const FieldDatabases databases(w.catalog, w.sensor.nominal, kRenderedFocalTolerance, "");
  const FrameStages stages =
      FrameStages::forSensor(w.sensor, w.catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  const Attitude attitude{30.0, 45.0, 0.0};
  const SimulatedFrame simulated = simulateFrame(stages, attitude, 5);
  const RenderedFrame rendered = renderFrame(w.sensor, w.catalog, attitude, 5);
  EXPECT_EQ(toJson(simulated.spots), toJson(stages.detect(loadedFromCounts(countsFromFrame(rendered)))));
}

TEST(BatchRunner, ABadFrameIsSkippedWithItsErrorAndTheOthersComplete) {
  std::atomic<int> done{0};
  std::vector<std::string> reported;
  BatchHooks hooks;
  hooks.frame_done = [&] { ++done; };
  hooks.skipped = [&](const std::string& error) { reported.push_back(error); };
  const BatchOutcome outcome = runBatch(
      6, 2,
      [](int i) {
        if (i == 2) throw InputError("frame_0002.png: truncated");
      },
      hooks);
  EXPECT_EQ(outcome.failed(), 1);
  EXPECT_EQ(outcome.errors[2], "frame_0002.png: truncated");
  EXPECT_TRUE(outcome.errors[0].empty());
  EXPECT_EQ(done.load(), 6);
  ASSERT_EQ(reported.size(), 1u);
  EXPECT_EQ(outcome.interrupted(), 0);
}

TEST(BatchRunner, AfterAStopRequestNoFurtherFrameBegins) {
  std::atomic<int> begun{0};
  BatchHooks hooks;
  hooks.stop_requested = [&] { return begun.load() >= 3; };
  const BatchOutcome outcome = runBatch(50, 1, [&](int) { ++begun; }, hooks);
  EXPECT_EQ(begun.load(), 3);
  EXPECT_EQ(outcome.interrupted(), 47);
  EXPECT_EQ(outcome.failed(), 0);
}

TEST(BatchRunner, AnInternalErrorIsNotTakenForABadFrame) {
  EXPECT_THROW(runBatch(3, 1, [](int) { throw std::logic_error("bug"); }), std::logic_error);
}

TEST(RunSummary, TheMostCommonReasonIsChosenByItsKindNotItsText) {
  const std::vector<FrameNote> notes = {
      {"a.png", "too few spots (2, 2 point-like on clean sky) to form a 4-star pattern", IdentifyFailure::kTooFewSpots},
      {"b.png", "no 4-star pattern of the brightest spots matched the catalog (assumed field 10 deg)",
       IdentifyFailure::kNoPatternMatched},
      {"c.png", "no 4-star pattern of the brightest spots matched the catalog (assumed field 12 deg)",
       IdentifyFailure::kNoPatternMatched},
  };
  EXPECT_EQ(mostCommonReason(notes),
            "no 4-star pattern of the brightest spots matched the catalog (assumed field 10 deg) (and others)");
  EXPECT_EQ(mostCommonReason({}), "none recorded");
}

}  // namespace
}  // namespace starcal
