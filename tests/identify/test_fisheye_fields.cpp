// All-sky fields: rendered frames of 120 and 180 deg fisheyes (cv::fisheye's model, corners up to
// 127 deg from the boresight; k1 = 0.02, k2 = -0.005), identified from a nominal camera 2 % short, without its
// distortion and with its principal point 10 px off, as a lens's data sheet gives it.
#include <gtest/gtest.h>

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

std::string scratchCache() {
  static const testing_support::ScratchFolder folder("starcal_fisheye_test");
  return (folder.path() / "cache").string();
}

IdentifyEvaluation renderAndIdentify(const std::string& sensor_file, int frames, std::uint64_t seed) {
  const Sensor sensor = loadSensor(assetPath(sensor_file));
  return testing_support::renderAndIdentify(sensor, catalogFor(kAutomaticCatalog, sensor.nominal, scratchCache()), scratchCache(), frames,
                                            seed);
}

TEST(FisheyeFields, OneHundredTwentyDegreeFramesAreIdentifiedWithoutAWrongMatch) {
  const IdentifyEvaluation evaluation = renderAndIdentify("sensors/fisheye120.json", 25, 120);
  EXPECT_GE(evaluation.solved, 24);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
  EXPECT_GE(evaluation.matches_per_solved_frame_median, 100.0);
}

TEST(FisheyeFields, AllSkyFramesOfOneHundredEightyDegreesAreIdentifiedWithoutAWrongMatch) {
  const IdentifyEvaluation evaluation = renderAndIdentify("sensors/fisheye180.json", 25, 180);
  EXPECT_GE(evaluation.solved, 24);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
  EXPECT_GE(evaluation.matches_per_solved_frame_median, 100.0);
}

// The stars verified are those a frame's spot list can hold: an all-sky field holds 5 000 stars
// to V 6.5, the depth every pinhole field of the bundled catalog is verified to.
TEST(FisheyeFields, AnAllSkyFieldIsVerifiedToTheDepthAtWhichItHoldsAThousandStars) {
  const Sensor sensor = loadSensor(assetPath("sensors/fisheye180.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const double depth = catalogDepthFor(catalog, sensor.nominal);
  EXPECT_LT(depth, kBundledCatalogDepth);
  EXPECT_LE(catalogStarsPerField(catalog, sensor.nominal, depth), kMostStarsPerField);
  EXPECT_GT(catalogStarsPerField(catalog, sensor.nominal, depth + 0.25), kMostStarsPerField);
  EXPECT_EQ(catalogDepthFor(catalog, loadSensor(assetPath("sensors/wide40.json")).nominal), kBundledCatalogDepth);
}

}  // namespace
}  // namespace starcal
