// Fields narrower than the bundled catalog fills (4 and 2 deg) are rendered from and identified
// with the deep catalog, chosen by the field alone.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <unistd.h>

#include "../core/scratch_folder.hpp"
#include "rendered_fields.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

// The cache of this test process, removed when it ends (a function's static, so that it outlives
// every use: a global removing it would run after the path's own destruction).
std::string scratchCache() {
  static const testing_support::ScratchFolder folder("starcal_narrow_test");
  return (folder.path() / "cache").string();
}

IdentifyEvaluation renderAndIdentify(const std::string& sensor_file, int frames, std::uint64_t seed, double focal_factor) {
  const Sensor sensor = loadSensor(assetPath(sensor_file));
  const StarCatalog catalog = catalogFor(kAutomaticCatalog, sensor.nominal, scratchCache());
  EXPECT_NE(catalog.description().find("deep"), std::string::npos) << "a narrow field gets the deep catalog";
  return testing_support::renderAndIdentify(sensor, catalog, scratchCache(), frames, seed, focal_factor);
}

TEST(NarrowFields, FourDegreeFramesAreIdentifiedWithoutAWrongMatch) {
  for (double factor : {1.0, 0.95, 1.05}) {
    const IdentifyEvaluation evaluation = renderAndIdentify("sensors/narrow4.json", 25, 4, factor);
    EXPECT_GE(evaluation.solved, 24) << factor;
    EXPECT_EQ(evaluation.frames_with_wrong, 0) << factor;
    EXPECT_GE(evaluation.matches_per_solved_frame_median, 12.0) << factor;
  }
}

TEST(NarrowFields, TwoDegreeFramesAreIdentifiedWithoutAWrongMatch) {
  const IdentifyEvaluation evaluation = renderAndIdentify("sensors/narrow2.json", 25, 2, 1.0);
  EXPECT_GE(evaluation.solved, 24);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
}

TEST(NarrowFields, RenderDrawsTheDeepCatalogsStarsForANarrowSensor) {
  const Sensor sensor = loadSensor(assetPath("sensors/narrow4.json"));
  const StarCatalog catalog = catalogFor(kAutomaticCatalog, sensor.nominal, scratchCache());
  const RenderedFrame frame = renderFrame(sensor, catalog, {83.8, -5.4, 0.0}, 1);
  int hipparcos = 0, fainter_than_the_bundled = 0;
  for (const auto& star : frame.truth.stars) {
    hipparcos += star.catalog_id.catalogue == Catalogue::kHIP;
    fainter_than_the_bundled += star.mag > 8.0;
  }
  EXPECT_GT(hipparcos, 10);
  EXPECT_GT(fainter_than_the_bundled, 20);
}

TEST(NarrowFields, TheBundledCatalogForcedOnANarrowFieldIsRefusedAsTooNarrow) {
  const Sensor sensor = loadSensor(assetPath("sensors/narrow4.json"));
  const StarCatalog deep = catalogFor(kDeepCatalog, sensor.nominal, scratchCache());
  const RenderedFrame frame = renderFrame(sensor, deep, {83.8, -5.4, 0.0}, 1);
  const SpotList spots = detectSpots(imageFromFrame(frame), detectOptionsFor(sensor));
  const StarCatalog bundled = catalogFor(kBundledCatalog, sensor.nominal, "");
  const FieldDatabases databases(bundled, sensor.nominal, 0.10, "");
  const Identification id = identifyStars(spots, sensor.nominal, bundled, databases, identifyOptionsFor(sensor.nominal, bundled));
  EXPECT_FALSE(id.solved);
  EXPECT_EQ(id.failure, IdentifyFailure::kFieldTooNarrow);
  EXPECT_NE(id.reason.find("too narrow for the catalog"), std::string::npos) << id.reason;
}

}  // namespace
}  // namespace starcal
