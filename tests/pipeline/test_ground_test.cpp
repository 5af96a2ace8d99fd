// A night-sky test on the ground: frames rendered through the atmosphere are calibrated to the
// lens when their observed sky is fitted, and to the lens plus the air when it is not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "starcal/error.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/json_io.hpp"
#include "starcal/run.hpp"
#include "../core/scratch_folder.hpp"

namespace starcal {
namespace {

class GroundTests : public testing_support::ScratchFolderTest {
 protected:
  GroundTests() : ScratchFolderTest("starcal_ground_test_") {}
  RunOptions groundRun(const std::string& out, double altitude_deg) const {
    RunOptions options;
    options.sensor = loadSensor(assetPath("sensors/he2016.json"));
    options.sensor_label = "he2016.json";
    options.frames = 8;
    options.seed = 5;
    options.save_frames = SaveFrames::kNone;
    options.out = path(out);
    options.sky = defaultGroundTestSky();
    options.sky.altitude_deg = altitude_deg;
    return options;
  }
};

TEST(GroundTestExperiment, TheObservedSkyGivesTheLensAndTheCatalogPlacesGiveTheAirsScaleToo) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const auto rows = runGroundTestExperiment(sensor, catalog, defaultGroundTestSky(), 100, 1, 11);
  ASSERT_EQ(rows.size(), std::size(kGroundTestAltitudesDeg));
  for (const GroundTestRow& row : rows) {
    std::printf("altitude %2.0f deg: f error with %+.3f um (standard error %.3f), without %+.3f um (standard error %.3f)\n",
                row.altitude_deg, row.observed.f_error_um.mean, row.observed.f_standard_error_um, row.catalog.f_error_um.mean,
                row.catalog.f_standard_error_um);
    EXPECT_EQ(row.frames_identified, 100) << row.altitude_deg;
    ASSERT_EQ(row.observed.determined_seeds, 1) << row.observed.reason;
    ASSERT_EQ(row.catalog.determined_seeds, 1) << row.catalog.reason;
    // Corrected: the lens, within two standard errors and 0.2 um.
    EXPECT_LE(std::abs(row.observed.f_error_um.mean), 2.0 * row.observed.f_standard_error_um) << row.altitude_deg;
    EXPECT_LE(std::abs(row.observed.f_error_um.mean), 0.2) << row.altitude_deg;
    // Not corrected: refraction compresses the field (R = 58" tan z: a relative scale of at least
    // 2e-4 even at the zenith at this site's 835 hPa), so the focal length comes out short by
    // many standard errors, the more so the lower the boresight.
    EXPECT_LT(row.catalog.f_error_um.mean, -5.0) << row.altitude_deg;
    EXPECT_GT(std::abs(row.catalog.f_error_um.mean), 10.0 * row.catalog.f_standard_error_um) << row.altitude_deg;
  }
  EXPECT_LT(rows.front().catalog.f_error_um.mean, rows.back().catalog.f_error_um.mean);
}

TEST_F(GroundTests, ARenderedGroundRunRecordsItsSkyInTheTruthTheIdentificationsAndTheCalibration) {
  const RunResult result = runPipeline(groundRun("ground", 35.0));
  ASSERT_EQ(result.summary.frames_identified, 8);
  const FrameTruth truth = loadTruth(path("ground/frame_0000.truth.json"));
  ASSERT_TRUE(truth.sky.has_value());
  EXPECT_EQ(truth.sky->time_utc, "2024-03-20T06:00:00");
  ASSERT_FALSE(truth.stars.empty());
  ASSERT_TRUE(truth.stars.front().catalog_x_px.has_value());
  // At 35 deg, refraction moves stars by about a minute of arc: a pixel of this camera or so.
  const TruthStar& star = truth.stars.front();
  const double moved_px = std::hypot(star.x_px - *star.catalog_x_px, star.y_px - *star.catalog_y_px);
  EXPECT_GT(moved_px, 0.2);
  EXPECT_LT(moved_px, 3.0);
  const Identification id = loadIdentification(path("ground/frame_0000.id.json"));
  ASSERT_TRUE(id.sky.has_value());
  EXPECT_EQ(id.sky->time_source, "given (--time)");
  // The boresight was 35 degrees up: the attitude found is in ICRS, where that sky puts it.
  const ObservedSky sky(*id.sky);
  const Eigen::Vector3d boresight = unitVectorFromRaDec(id.attitude.ra_deg, id.attitude.dec_deg);
  EXPECT_NEAR(std::asin(boresight.dot(sky.zenith())) * kRadToDeg, 35.0, 0.5);
  const nlohmann::json calibration = readJsonFile(path("ground/calibration_joint_all.json"));
  EXPECT_EQ(std::string(calibration.at("sky")).rfind("observed sky (8 frames): observed places at 40,-105,1600 m", 0), 0u);
  EXPECT_EQ(readJsonFile(path("ground/run.json")).at("sky").at("altitude_deg"), 35.0);
}

TEST_F(GroundTests, TheCatalogSkyModelIsSaidInTheCalibration) {
  RunOptions options = groundRun("catalog", 50.0);
  options.sky.sky_model = SkyModel::kCatalog;
  runPipeline(options);
  const nlohmann::json calibration = readJsonFile(path("catalog/calibration_joint_all.json"));
  EXPECT_EQ(std::string(calibration.at("sky")).rfind("catalog places, as asked", 0), 0u);
}

TEST_F(GroundTests, ARenderedRunWithASiteNeedsATimeAndAnAltitudeNeedsASite) {
  RunOptions no_time = groundRun("no_time", 40.0);
  no_time.sky.time_utc.reset();
  EXPECT_THROW(no_time.validate(), UsageError);
  RunOptions no_site = groundRun("no_site", 40.0);
  no_site.sky.where.site.reset();
  EXPECT_THROW(no_site.validate(), UsageError);
  RunOptions too_low = groundRun("too_low", 10.0);
  EXPECT_THROW(too_low.validate(), UsageError);
}

TEST(GroundTestAttitudes, BoresightsAreAtTheAltitudeAskedAndAboveTwentyDegreesOtherwise) {
  const SkyOptions night = defaultGroundTestSky();
  const ObservedSky sky(*night.everyFrame());
  for (const Attitude& a : groundTestAttitudes(50, 3, sky, 60.0)) {
    EXPECT_NEAR(std::asin(unitVectorFromRaDec(a.ra_deg, a.dec_deg).dot(sky.zenith())) * kRadToDeg, 60.0, 1e-9);
  }
  for (const Attitude& a : groundTestAttitudes(200, 4, sky, std::nullopt)) {
    EXPECT_GE(std::asin(unitVectorFromRaDec(a.ra_deg, a.dec_deg).dot(sky.zenith())) * kRadToDeg, kLowestRenderedAltitudeDeg - 1e-9);
  }
}

TEST(FrameStagesSky, AFrameWithADateAndASiteIsIdentifiedAgainstItsSkyAndOneWithoutADateIsNot) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const FieldDatabases databases(catalog, sensor.nominal, kRenderedFocalTolerance, "");
  FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  stages.sky.site = Site{40.0, -105.0, 1600.0};
  SpotList dated;
  dated.time_utc = "2024-03-20T06:00:00";
  dated.epoch_source = "EXIF DateTimeOriginal 2024:03:20 06:00:00";
  ASSERT_TRUE(stages.observationOf(dated).has_value());
  EXPECT_EQ(stages.observationOf(dated)->time_source, "image (EXIF DateTimeOriginal 2024:03:20 06:00:00, taken as UTC)");
  EXPECT_FALSE(stages.observationOf(SpotList{}).has_value());
  stages.time_utc = "2024-03-21T06:00:00";
  EXPECT_EQ(stages.observationOf(dated)->time_utc, "2024-03-21T06:00:00");
}

}  // namespace
}  // namespace starcal
