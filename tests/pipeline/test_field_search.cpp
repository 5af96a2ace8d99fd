// A camera of unknown field (--fov-deg MIN:MAX): the field is found by identifying a frame on
// the shared database levels of the range at once, and measured by the identification.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <set>

#include "../core/scratch_folder.hpp"
#include "starcal/attitude.hpp"
#include "starcal/camera.hpp"
#include "starcal/detect.hpp"
#include "starcal/error.hpp"
#include "starcal/field_search.hpp"
#include "starcal/frames.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/jobs.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

std::string scratchCache() {
  static const testing_support::ScratchFolder folder("starcal_field_search_test");
  return (folder.path() / "cache").string();
}

TEST(FieldSearch, ARangeIsMinColonMaxAndAnythingElseIsRefusedNamingTheOption) {
  const auto range = fieldRangeFromString("2:60");
  ASSERT_TRUE(range.has_value());
  EXPECT_EQ(range->min_deg, 2.0);
  EXPECT_EQ(range->max_deg, 60.0);
  EXPECT_FALSE(fieldRangeFromString("10.5").has_value()) << "one number is a field, not a range";
  for (const char* bad : {"60:2", "2:", ":5", "0.1:5", "2:200", "a:b", "2:5:7"}) {
    try {
      fieldRangeFromString(bad);
      ADD_FAILURE() << bad << " was read as a range";
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find("--fov-deg: '" + std::string(bad) + "'"), std::string::npos) << error.what();
    }
  }
}

TEST(FieldSearch, TheLevelsRunWidestFirstAndEveryFieldOfTheRangeLiesInALevelsWindow) {
  constexpr int kWidth = 1024;
  const std::vector<int> levels = searchedLevels({1.0, 60.0}, kWidth);
  ASSERT_GE(levels.size(), 25u);
  for (std::size_t k = 1; k < levels.size(); ++k) EXPECT_LT(levelFieldDeg(levels[k], kWidth), levelFieldDeg(levels[k - 1], kWidth));
  const auto focal = [](double field_deg) { return 0.5 * kWidth / std::tan(0.5 * field_deg * kDegToRad); };
  for (int k = 0; k <= 400; ++k) {
    const double field = 1.0 * std::pow(60.0, k / 400.0);
    bool covered = false;
    for (int level : levels) covered = covered || std::abs(focal(field) / focal(levelFieldDeg(level, kWidth)) - 1.0) <= kLevelScaleWindow;
    EXPECT_TRUE(covered) << field << " deg is in no level's window";
  }
}

TEST(FieldSearch, EveryLevelOfARangeTheParserTakesIsACameraTheFieldOfViewMakes) {
  for (const char* text : {"1:169.9", "100:170", "1:60"}) {
    const auto range = fieldRangeFromString(text);
    ASSERT_TRUE(range.has_value()) << text;
    for (int level : searchedLevels(*range, 1024)) {
      const double field = levelFieldDeg(level, 1024);
      EXPECT_LE(field, kWidestFieldOfViewDeg) << text;
      EXPECT_NO_THROW(sensorFromFieldOfView(1024, 768, field, "--fov-deg")) << text << ": level " << level;
    }
  }
  EXPECT_NO_THROW(sensorFromFieldOfView(1024, 768, kWidestFieldOfViewDeg, "--fov-deg"));
  EXPECT_THROW(sensorFromFieldOfView(1024, 768, kWidestFieldOfViewDeg + 0.01, "--fov-deg"), InputError);
  EXPECT_THROW(fieldRangeFromString("2:170.01"), InputError);
}

TEST(FieldSearch, ARangeNarrowerThanTheCatalogsSupportIsRefusedUpFrontNamingTheSupportedRange) {
  try {
    searchedLevels({0.5, 0.8}, 1024);
    ADD_FAILURE() << "a 0.5-0.8 deg range was searched";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("narrower than identification supports"), std::string::npos) << error.what();
  }
}

// The database a camera's field takes (its options' cache file name, which names the options).
std::string databaseOf(const CameraModel& camera, const StarCatalog& catalog) {
  return PatternDatabase::cacheFileName(catalog, patternOptionsFor(camera, catalog));
}

TEST(FieldSearch, SearchesOfAnyRangeAndEveryCamerasToleranceShareTheLevelsDatabases) {
  const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  // Every database the 1:60 search of a 1024 px camera takes.
  std::set<std::string> searched;
  for (int level : searchedLevels({1.0, 60.0}, 1024)) {
    const CameraModel camera = sensorFromFieldOfView(1024, 1024, levelFieldDeg(level, 1024), "test").nominal;
    searched.insert(databaseOf(camera, bundled));
    EXPECT_EQ(databaseOf(atNearestDatabaseLevel(camera), bundled), databaseOf(camera, bundled)) << "levels are levels";
  }
  // A search of another range, by a camera of another pixel count, takes the same databases.
  for (int level : searchedLevels({7.0, 30.0}, 3000)) {
    EXPECT_TRUE(searched.count(databaseOf(sensorFromFieldOfView(3000, 2000, levelFieldDeg(level, 3000), "test").nominal, bundled)))
        << level;
  }
  // So do a known camera's nominal field and its tolerance's ends, whatever its focal guess.
  for (double fov_deg : {1.0, 1.4, 8.4, 11.3, 19.7, 20.0, 33.0}) {
    for (double tolerance : {0.0, 0.10, 0.15, 0.25}) {
      CameraModel end = sensorFromFieldOfView(640, 480, fov_deg, "test").nominal;
      end.focal_mm *= 1.0 + tolerance;
      EXPECT_TRUE(searched.count(databaseOf(atNearestDatabaseLevel(end), bundled))) << fov_deg << " deg +" << tolerance;
    }
  }
}

std::set<std::string> filesIn(const std::string& dir) {
  std::set<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) names.insert(entry.path().filename().string());
  return names;
}

// The he2016 sensor with its lens changed for one of another field (nominal and truth alike).
Sensor withFieldOfView(Sensor sensor, double field_deg) {
  const double focal_mm = 0.5 * sensor.nominal.width_px * sensor.nominal.pitch_mm / std::tan(0.5 * field_deg * kDegToRad);
  sensor.nominal.focal_mm = sensor.truth.focal_mm = focal_mm;
  return sensor;
}

TEST(FieldSearch, TwentyCamerasOfDifferentFieldsSolvedOneAfterAnotherAddNothingToTheCache) {
  const testing_support::ScratchFolder folder("starcal_cache_growth_test");
  const std::string cache = (folder.path() / "cache").string();
  const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  const Sensor he2016 = loadSensor(assetPath("sensors/he2016.json"));
  // A search of 8-45 deg fills the cache with its levels' databases, once.
  const FieldSearch search({8.0, 45.0}, kBundledCatalog, cache);
  search.levelsFor(he2016.nominal.width_px, he2016.nominal.height_px);
  const std::set<std::string> filled = filesIn(cache);
  ASSERT_GE(filled.size(), 10u);
  std::mt19937_64 rng(41);
  int solved = 0;
  for (int k = 0; k < 20; ++k) {
    const Sensor camera = withFieldOfView(he2016, 12.0 * std::pow(35.0 / 12.0, k / 19.0));
    const RenderedFrame frame = renderFrame(camera, bundled, randomAttitude(rng), 41 + k);
    const SpotList spots = detectSpots(imageFromFrame(frame), detectOptionsFor(camera));
    const FieldDatabases databases(bundled, camera.nominal, kDefaultFocalTolerance, cache);
    const Identification id =
        identifyStars(spots, camera.nominal, bundled, databases, identifyOptionsFor(camera.nominal, bundled, kDefaultFocalTolerance));
    solved += id.solved;
    // Every database a camera might take, not only those its frame needed.
    for (int d = 0; d < databases.count(); ++d) databases.at(d);
    EXPECT_EQ(filesIn(cache), filled) << "camera " << k << " of " << fieldOfView(camera.nominal).width_deg << " deg";
  }
  EXPECT_GE(solved, 19) << "the cameras' frames are identified with the levels' databases";
}

// The field found for a rendered frame of a sensor whose nominal camera nobody gave.
double fieldFoundFor(const std::string& sensor_file, FieldRange range, double* true_field) {
  const Sensor sensor = loadSensor(assetPath(sensor_file));
  const StarCatalog catalog = catalogFor(kAutomaticCatalog, sensor.nominal, scratchCache());
  std::mt19937_64 rng(31);
  const RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), 31);
  const SpotList spots = detectSpots(imageFromFrame(frame), detectOptionsFor(sensor));
  *true_field = fieldOfView(sensor.truth).width_deg;
  const FieldSearch search(range, kAutomaticCatalog, scratchCache());
  std::string reason;
  const auto found = search.search(spots, &reason);
  EXPECT_TRUE(found.has_value()) << reason;
  return found ? found->width_deg : 0.0;
}

TEST(FieldSearch, AWideAndANarrowRenderedFieldAreFoundToAFewTenthsOfAPercent) {
  double truth = 0.0;
  const double wide = fieldFoundFor("sensors/he2016.json", {5.0, 40.0}, &truth);
  EXPECT_NEAR(wide / truth, 1.0, 0.003) << wide << " deg found, " << truth << " deg true";
  const double narrow = fieldFoundFor("sensors/narrow4.json", {2.0, 10.0}, &truth);
  EXPECT_NEAR(narrow / truth, 1.0, 0.003) << narrow << " deg found, " << truth << " deg true";
}

TEST(FieldSearch, AFrameOfNoStarsFindsNoFieldAndSaysWhy) {
  SpotList spots;
  spots.width_px = 1024;
  spots.height_px = 1024;
  const FieldSearch search({10.0, 30.0}, kAutomaticCatalog, scratchCache());
  std::string reason;
  EXPECT_FALSE(search.search(spots, &reason).has_value());
  EXPECT_FALSE(reason.empty());
}

// `starcal cache list` says which of the shared levels are built: the set of 1-60 deg, with each
// level's file named by its field and catalog.
TEST(FieldSearch, TheCacheReportSaysWhichLevelsOfTheSetAreBuilt) {
  const testing_support::ScratchFolder folder("starcal_cache_report_test");
  const std::string cache = (folder.path() / "cache").string();
  std::filesystem::create_directories(cache);
  const std::vector<CachedLevel> empty = cachedLevels(cache);
  ASSERT_EQ(empty.size(), searchedLevels(kDefaultSearchedFields, 1024).size());
  EXPECT_NEAR(empty.front().field_deg, 56.7, 0.1);
  EXPECT_GE(empty.back().field_deg, kNarrowestIdentifiedFieldDeg) << "no level narrower than is identified";
  EXPECT_LT(empty.back().field_deg, kNarrowestIdentifiedFieldDeg * kDatabaseLevelStep);
  for (const CachedLevel& level : empty) {
    EXPECT_FALSE(level.built()) << level.field_deg;
    ASSERT_FALSE(level.files.empty());
    for (const CachedLevelFile& file : level.files) {
      EXPECT_EQ(file.file_name.empty(), file.catalog == kDeepCatalog) << "deep levels wait for the deep catalog";
    }
  }
  EXPECT_NE(cacheReport(cache).find("0 of " + std::to_string(empty.size()) + " levels built"), std::string::npos) << cacheReport(cache);

  // A search of 15-25 deg builds the bundled catalog's levels of that range, and no other file.
  const FieldSearch search({15.0, 25.0}, kAutomaticCatalog, cache);
  const std::size_t searched = search.levelsFor(1024, 1024).size();
  std::size_t built = 0;
  for (const CachedLevel& level : cachedLevels(cache)) {
    if (!level.built()) continue;
    ++built;
    EXPECT_GT(level.files.front().bytes, 0u);
    EXPECT_TRUE(level.field_deg > 15.0 / kDatabaseLevelStep && level.field_deg < 25.0 * kDatabaseLevelStep) << level.field_deg;
  }
  EXPECT_EQ(built, searched);
  const std::string report = cacheReport(cache);
  EXPECT_NE(report.find(std::to_string(built) + " of " + std::to_string(empty.size()) + " levels built"), std::string::npos) << report;
  EXPECT_NE(report.find("(level of 20.00 deg, bsc catalog)"), std::string::npos) << report;
}

// Frame `frame` of `eval-identify --sensor narrow1.4.json --random 10000 --seed 35 --fov-deg 1:60`
// (rendered with frameSeed(35, k) at randomAttitudes(k + 1, 35)[k], the path every command takes)
// searched again alone, on the levels about its 1.37 deg field: its evaluation against the truth.
IdentifyEvaluation narrowCampaignFrameSearched(int frame) {
  constexpr std::uint64_t kSeed = 35;
  const Sensor sensor = loadSensor(assetPath("sensors/narrow1.4.json"));
  const StarCatalog catalog = catalogFor(kAutomaticCatalog, sensor.nominal, scratchCache());
  const FieldDatabases unused(catalog, sensor.nominal, kRenderedFocalTolerance, "");  // the stages want one; none is built
  const FrameStages stages = FrameStages::forSensor(sensor, catalog, unused, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  SimulationOptions options;
  options.identify = false;
  SimulatedFrame simulated = simulateFrame(stages, randomAttitudes(frame + 1, kSeed)[frame], frameSeed(kSeed, frame), options);
  const FieldSearch search({1.2, 1.7}, kAutomaticCatalog, scratchCache());
  return evaluateIdentification({{simulated.truth, search.identify(simulated.spots)}});
}

void expectSolvedWithoutAWrongMatch(int frame) {
  const IdentifyEvaluation evaluation = narrowCampaignFrameSearched(frame);
  EXPECT_EQ(evaluation.solved, 1) << "frame " << frame << ": " << (evaluation.failures.empty() ? "" : evaluation.failures.front().reason);
  EXPECT_EQ(evaluation.frames_with_wrong, 0) << "frame " << frame;
}

// A sparse frame (6 or 7 stars) whose only patterns in the database are its largest: larger than
// the level's reach at every focal length of its window, and spread wider than the first round
// of verification once reached from the pattern's centre.
TEST(FieldSearch, ASparseFrameWhoseStoredPatternsAreItsLargestIsIdentified) {
  for (const int frame : {927, 1285, 2875}) expectSolvedWithoutAWrongMatch(frame);
}

// Frames of 50 to 63 stars whose brightest spots' first few hundred 4-sets are none of the
// database's nearest-neighbour patterns: the sets made as the database makes its own are tried
// first, each pattern's best-fitting hypotheses verified, within the budget. And frames the
// brightest-first order solved, which these orders must still solve.
TEST(FieldSearch, ADenseSkyFrameReachesTheNearestNeighbourPatternsItsDatabaseHolds) {
  for (const int frame : {1029, 2909, 110, 2624}) expectSolvedWithoutAWrongMatch(frame);
}

// A 1.37 deg frame lies 19 % from the 1.63 deg level beside its own, whose database alone holds
// its patterns: the second pass takes the neighbours' whole windows.
TEST(FieldSearch, AFrameFarFromTheLevelBesideItsOwnIsTriedOnThatLevelsDatabase) {
  for (const int frame : {1981, 4083, 5224}) expectSolvedWithoutAWrongMatch(frame);
}

}  // namespace
}  // namespace starcal
