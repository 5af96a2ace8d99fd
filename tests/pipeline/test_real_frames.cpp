// Real night-sky frames ($STARCAL_REAL_FRAMES, else ../shared/real-frames beside the checkout,
// else the frames shipped in assets/real-frames): every frame the reference solved is either
// identified correctly or refused, never wrong.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <unistd.h>

#include "starcal/deep_catalog.hpp"
#include "starcal/frames.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/real_frames.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/sky.hpp"
#include "starcal/wcs.hpp"

extern "C" {
#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>
}

namespace starcal {
namespace {

std::string realFramesDir() {
  if (const char* dir = std::getenv("STARCAL_REAL_FRAMES")) return dir;
  return STARCAL_REAL_FRAMES_DEFAULT;
}

std::string freshCacheDir() {
  const auto dir = std::filesystem::temp_directory_path() / ("starcal-real-test-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  return dir.string();
}

#define SKIP_WITHOUT_REAL_FRAMES()                                                                 \
  if (!std::filesystem::exists(realFramesDir() + "/INDEX.md")) {                                  \
    GTEST_SKIP() << "no real frames at " << realFramesDir() << " (set STARCAL_REAL_FRAMES to run)"; \
  }

// A frame starcal solved but the reference did not cannot be checked: its errors are null in the
// JSON, never a 0 that reads as perfect.
TEST(RealFrames, ComparisonsThatCouldNotBeMadeAreNullNotZero) {
  RealEvaluation evaluation;
  RealFrameCheck unchecked;
  unchecked.image = "only_starcal_solved.png";
  unchecked.solved = true;
  unchecked.reference_solved = false;
  evaluation.frames.push_back(unchecked);
  const nlohmann::json frame = evaluation.toJson()["frames"][0];
  EXPECT_TRUE(frame.at("centre_error_px").is_null()) << frame.dump();
  EXPECT_TRUE(frame.at("focal_error_percent").is_null()) << frame.dump();
}

TEST(RealFrames, SolvedFramesAreRightOrRefusedAndTheNegativeFrameIsRefused) {
  SKIP_WITHOUT_REAL_FRAMES();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  RealEvalOptions options;
  options.cache_dir = freshCacheDir();
  // Frames of one camera calibrated together: the three PiFinder frames when the full set is
  // there, else two 1280x960 frames of the shipped camera.
  options.groups = {std::filesystem::exists(realFramesDir() + "/pifinder_orion_bad.png")
                        ? std::vector<std::string>{"pifinder_orion_bad", "pifinder_pifinder_debug", "pifinder_pifinder_debug_01"}
                        : std::vector<std::string>{"cedar_jan1_g90_e100ms", "cedar_jan1_g90_e50ms"}};
  const RealEvaluation evaluation = evaluateRealFrames(realFramesDir(), kAutomaticCatalog, options);
  EXPECT_EQ(evaluation.wrong_frames, 0) << evaluation.text();
  EXPECT_EQ(evaluation.refused_negatives, evaluation.negatives);
  // 16 of 17 on the day this was written (cedar_tree: a lit tree fills half the frame).
  EXPECT_GE(evaluation.identified, evaluation.solvable - 2) << evaluation.text();
  for (const auto& frame : evaluation.frames) {
    if (!frame.solved || !frame.reference_solved) continue;
    // The image centre within 1.5 pixels' angle of the independent solve.
    EXPECT_LT(frame.centre_error_px, 1.5) << frame.image;
    EXPECT_EQ(frame.wrong, 0) << frame.image;
  }
  ASSERT_EQ(evaluation.groups.size(), 1u);
  EXPECT_TRUE(evaluation.groups[0].calibrated) << evaluation.groups[0].reason;
  EXPECT_LT(std::abs(evaluation.groups[0].focal_error_percent), 0.1);
  std::filesystem::remove_all(options.cache_dir);
}

// A real frame flipped left-right is identified as a mirror image, centred where the frame is;
// told to try its own parity only, it is refused. Two negatives: the same spots told to belong
// to a camera of half the focal length, and as many spots at random places.
TEST(RealFrames, AMirroredFrameIsIdentifiedAsOneAndForeignAndRandomSpotsAreRefused) {
  SKIP_WITHOUT_REAL_FRAMES();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const std::string image_path = realFramesDir() + "/cedar_orion_belt.jpg";
  const ReferenceSolve reference = loadReferenceSolve(realFramesDir() + "/cedar_orion_belt.reference.json");
  const Sensor camera = sensorFromFocalLength(512, 512, reference.focal_px * kAssumedPitchMm, kAssumedPitchMm, "test");
  const CameraModel& nominal = camera.nominal;
  const std::string cache = freshCacheDir();
  const FieldDatabases database(catalog, nominal, 0.15, cache);
  const IdentifyOptions options = identifyOptionsFor(nominal, catalog, 0.15);
  const FrameStages stages = FrameStages::forSensor(camera, catalog, database, CentroidMethod::kGaussianFit, 0.15);
  const FrameStages::Solution real = stages.solve(loadImage(image_path));
  ASSERT_TRUE(real.identification.solved) << real.identification.reason;

  SpotList mirrored = real.spots;
  perturbSpots(mirrored, {0.0, 0, true}, 1);
  const Identification flipped = identifyStars(mirrored, nominal, catalog, database, options);
  ASSERT_TRUE(flipped.solved) << flipped.reason;
  EXPECT_EQ(flipped.camera_estimate.parity, -1);
  const Eigen::Vector3d a = unitVectorFromRaDec(flipped.centre_ra_deg, flipped.centre_dec_deg);
  const Eigen::Vector3d b = unitVectorFromRaDec(real.identification.centre_ra_deg, real.identification.centre_dec_deg);
  const double centre_separation_deg = std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
  EXPECT_LT(centre_separation_deg * 3600.0, 3.0 * real.identification.pixel_scale_arcsec);
  IdentifyOptions told_parity_only = options;
  told_parity_only.parity_search = ParitySearch::kToldOnly;
  EXPECT_FALSE(identifyStars(mirrored, nominal, catalog, database, told_parity_only).solved);

  CameraModel other = nominal;
  other.focal_mm *= 0.5;
  const FieldDatabases other_database(catalog, other, 0.15, cache);
  EXPECT_FALSE(identifyStars(real.spots, other, catalog, other_database, identifyOptionsFor(other, catalog, 0.15)).solved);

  SpotList random = real.spots;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> x(0.0, 511.0);
  for (auto& spot : random.spots) spot = {x(rng), x(rng), spot.flux, spot.peak, spot.snr, spot.npix};
  EXPECT_FALSE(identifyStars(random, nominal, catalog, database, options).solved);
  std::filesystem::remove_all(cache);
}

// The reference solver's stars through the .wcs header of a solved real frame, read by WCSLIB:
// the distance (px) from where the header puts each star's pixel to the star. Under a sky the
// header is of the observed sky, so each star is taken there by the same correction.
struct WcsCheck {
  Identification identification;
  std::vector<double> errors_px;  // sorted
};
WcsCheck referenceStarsThroughWcs(const StarCatalog& catalog, const ReferenceSolve& reference, const SkyOptions& sky) {
  const Sensor camera = sensorFromFocalLength(reference.width_px, reference.height_px,
                                              1.03 * reference.focal_px * kAssumedPitchMm, kAssumedPitchMm, "test");
  const FieldDatabases database(catalog, camera.nominal, 0.15, "");
  FrameStages stages = FrameStages::forSensor(camera, catalog, database, CentroidMethod::kGaussianFit, 0.15);
  stages.sky = sky.where;
  stages.time_utc = sky.time_utc;
  WcsCheck check;
  check.identification = stages.solve(loadImage(realFramesDir() + "/" + reference.image)).identification;
  const Identification& id = check.identification;
  if (!id.solved) return check;
  const std::optional<ObservedSky> observed = id.sky ? std::optional<ObservedSky>(*id.sky) : std::nullopt;
  std::string header = tanSipHeader(id.camera_estimate, id.attitude);
  int rejected = 0, count = 0;
  wcsprm* wcs = nullptr;
  EXPECT_EQ(wcspih(header.data(), static_cast<int>(header.size() / 80), WCSHDR_all, 0, &rejected, &count, &wcs), 0);
  EXPECT_EQ(count, 1);
  EXPECT_EQ(wcsset(wcs), 0);
  for (const ReferenceStar& star : reference.stars) {
    double pixcrd[2] = {star.x_px + 1.0, star.y_px + 1.0}, imgcrd[2], phi, theta, world[2];
    int status = 0;
    EXPECT_EQ(wcsp2s(wcs, 1, 2, pixcrd, imgcrd, &phi, &theta, world, &status), 0);
    const Eigen::Vector3d place = unitVectorFromRaDec(star.ra_deg, star.dec_deg);
    const Eigen::Vector3d a = unitVectorFromRaDec(world[0], world[1]), b = observed ? observed->observedDirection(place) : place;
    check.errors_px.push_back(std::atan2(a.cross(b).norm(), a.dot(b)) * reference.focal_px);
  }
  wcsvfree(&count, &wcs);
  std::sort(check.errors_px.begin(), check.errors_px.end());
  return check;
}

// The 25.7 deg OreSat frame with visible distortion when the full set is there, else a 1280x960
// frame of the shipped camera.
std::string wcsCheckStem() {
  return std::filesystem::exists(realFramesDir() + "/oresat_img_7660.png") ? "oresat_img_7660" : "cedar_jan1_g90_e100ms";
}

TEST(RealFrames, WcsOfASolvedFramePutsTheReferenceStarsWhereTheyWereMeasured) {
  SKIP_WITHOUT_REAL_FRAMES();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const std::string stem = wcsCheckStem();
  const ReferenceSolve reference = loadReferenceSolve(realFramesDir() + "/" + stem + ".reference.json");
  const WcsCheck check = referenceStarsThroughWcs(catalog, reference, SkyOptions{});
  ASSERT_TRUE(check.identification.solved) << check.identification.reason;
  const auto& errors_px = check.errors_px;
  std::printf("%s: %zu reference stars through starcal's WCS: median %.2f px, worst %.2f px\n", stem.c_str(), errors_px.size(),
              errors_px[errors_px.size() / 2], errors_px.back());
  // The references' own residuals: 0.37 px (OreSat), 0.14 px (cedar_jan1_g90_e100ms).
  EXPECT_LT(errors_px[errors_px.size() / 2], 0.6);
  EXPECT_LT(errors_px.back(), 2.0);
}

// The same frame told a time and a site (none of these frames has a date or a known site: one is
// made up at which the field stood 40-odd degrees up): identified against its observed sky, its
// WCS still puts astrometry.net's stars, taken through the same correction, where astrometry.net
// measured them; and it calibrates against the observed sky.
TEST(RealFrames, AFrameToldItsTimeAndSiteIsIdentifiedAndCalibratedAgainstItsObservedSky) {
  SKIP_WITHOUT_REAL_FRAMES();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const std::string stem = wcsCheckStem();
  const ReferenceSolve reference = loadReferenceSolve(realFramesDir() + "/" + stem + ".reference.json");
  SkyOptions sky;
  sky.where.site = Site{30.0, 0.0, 500.0};
  // The hour of 2019-01-15 at which the frame's centre stands closest to 45 degrees up.
  const Eigen::Vector3d centre = unitVectorFromRaDec(reference.centre_ra_deg, reference.centre_dec_deg);
  double best = 1e9;
  for (int hour = 0; hour < 24; ++hour) {
    char time[32];
    std::snprintf(time, sizeof time, "2019-01-15T%02d:00:00", hour);
    const ObservedSky at(Observation{time, "", sky.where});
    const double altitude = std::asin(centre.dot(at.zenith())) * kRadToDeg;
    if (std::abs(altitude - 45.0) < best) {
      best = std::abs(altitude - 45.0);
      sky.time_utc = time;
    }
  }
  ASSERT_LT(best, 10.0);
  const WcsCheck plain = referenceStarsThroughWcs(catalog, reference, SkyOptions{});
  const WcsCheck check = referenceStarsThroughWcs(catalog, reference, sky);
  ASSERT_TRUE(check.identification.solved) << check.identification.reason;
  ASSERT_TRUE(check.identification.sky.has_value());
  const double median = check.errors_px[check.errors_px.size() / 2], plain_median = plain.errors_px[plain.errors_px.size() / 2];
  std::printf("%s at %s: reference stars through the observed sky's WCS: median %.3f px (without a sky %.3f px)\n", stem.c_str(),
              sky.time_utc->c_str(), median, plain_median);
  EXPECT_LE(median, std::max(0.3, 1.1 * plain_median));
  const CalibrationResult calibrated = calibrateWithPolicy(calibrationFrames({check.identification}, catalog), check.identification.nominal_camera.value());
  EXPECT_EQ(calibrated.sky.rfind("observed sky (1 frames): observed places at 30,0,500 m", 0), 0u) << calibrated.sky;
  EXPECT_NEAR(calibrated.camera.focal_mm / calibrated.camera.pitch_mm / reference.focal_px, 1.0, 0.005);
}

}  // namespace
}  // namespace starcal

namespace starcal {
namespace {

// Every real frame that the reference solved, flipped left-right: identified as a mirror image
// (parity -1), centred where the reference has the frame, never with a wrong attitude.
TEST(RealFrames, EveryRealFrameFlippedLeftRightIsIdentifiedAsAMirrorImageAtTheSameCentre) {
  SKIP_WITHOUT_REAL_FRAMES();
  const std::string cache = freshCacheDir();
  int frames = 0, mirrored = 0;
  for (const auto& entry : std::filesystem::directory_iterator(realFramesDir())) {
    const std::string name = entry.path().string();
    if (name.size() < 15 || name.substr(name.size() - 15) != ".reference.json") continue;
    const ReferenceSolve reference = loadReferenceSolve(name);
    if (!reference.solved) continue;
    const Sensor camera = sensorFromFocalLength(reference.width_px, reference.height_px, reference.focal_px * kAssumedPitchMm,
                                                kAssumedPitchMm, "test");
    const StarCatalog catalog = catalogFor(kAutomaticCatalog, camera.nominal, cache);
    const FieldDatabases database(catalog, camera.nominal, 0.15, cache);
    const FrameStages stages = FrameStages::forSensor(camera, catalog, database, CentroidMethod::kGaussianFit, 0.15);
    const std::string image = entry.path().parent_path().string() + "/" + reference.image;
    const FrameStages::Solution upright = stages.solve(loadImage(image));
    if (!upright.identification.solved) continue;  // eval-real counts these
    ++frames;
    SpotList flipped = upright.spots;
    perturbSpots(flipped, {0.0, 0, true}, 1);
    const Identification id = stages.identifyStars(flipped);
    if (!id.solved) {
      ADD_FAILURE() << reference.image << ": not identified flipped: " << id.reason;
      continue;
    }
    mirrored += id.camera_estimate.parity == -1;
    const Eigen::Vector3d a = unitVectorFromRaDec(id.centre_ra_deg, id.centre_dec_deg);
    const Eigen::Vector3d b = unitVectorFromRaDec(reference.centre_ra_deg, reference.centre_dec_deg);
    EXPECT_LT(std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToArcsec, 3.0 * id.pixel_scale_arcsec) << reference.image;
  }
  EXPECT_GT(frames, 5);
  EXPECT_EQ(mirrored, frames);
  std::filesystem::remove_all(cache);
}

}  // namespace
}  // namespace starcal
