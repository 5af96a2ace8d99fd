#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct World {
  Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  PatternDatabase database = PatternDatabase::build(catalog, {});
};

const World& world() {
  static const World w;
  return w;
}

struct Frame {
  FrameTruth truth;
  SpotList spots;
};

std::vector<Frame> renderAndDetect(int count, std::uint64_t seed) {
  const auto& w = world();
  const DetectOptions options = detectOptionsFor(w.sensor);
  std::mt19937_64 rng(seed);
  std::vector<Frame> frames;
  for (int i = 0; i < count; ++i) {
    RenderedFrame frame = renderFrame(w.sensor, w.catalog, randomAttitude(rng), seed * 1000 + i);
    frames.push_back({frame.truth, detectSpots(imageFromFrame(frame), options)});
  }
  return frames;
}

IdentifyEvaluation identifyAll(const std::vector<Frame>& frames, const CameraModel& believed) {
  std::vector<FrameIdentification> results;
  for (const auto& f : frames) {
    results.push_back({f.truth, identifyStars(f.spots, believed, world().catalog, world().database)});
  }
  return evaluateIdentification(results);
}

TEST(Identify, DatabaseHoldsOverAHundredThousandPatternsInUnder200Megabytes) {
  EXPECT_GT(world().database.size(), 100000u);
  EXPECT_LT(world().database.memoryBytes(), 200u * 1000 * 1000);
}

TEST(Identify, SolvesSeededFramesWithTheUncalibratedNominalCameraAndNoWrongMatch) {
  const auto frames = renderAndDetect(40, 5);
  const IdentifyEvaluation evaluation = identifyAll(frames, world().sensor.nominal);
  EXPECT_GE(evaluation.solved, 39);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
  EXPECT_GE(evaluation.matches_per_solved_frame_median, 30.0);
}

// A cluster, or a nebula's knots, brighter than every star of the frame: hundreds of point-like
// spots in one corner. Brightest first alone, every pattern spot would be the clump's; a dense
// frame spreads them over the frame, and the stars elsewhere identify it.
TEST(Identify, ADenseClumpOfBrightSpotsInOneCornerCannotTakeEveryPatternSpot) {
  std::vector<Frame> frames = renderAndDetect(10, 41);
  std::mt19937_64 rng(43);
  std::uniform_real_distribution<double> in_corner(10.0, 90.0);
  for (Frame& frame : frames) {
    ASSERT_FALSE(frame.spots.spots.empty());
    const Spot brightest = frame.spots.spots.front();
    std::vector<Spot> clump;
    for (int k = 0; k < 400; ++k) {
      Spot spot = brightest;  // as compact as a star
      spot.x_px = in_corner(rng);
      spot.y_px = in_corner(rng);
      spot.flux = brightest.flux * (20.0 - 0.01 * k);
      spot.peak = brightest.peak * (20.0 - 0.01 * k);
      clump.push_back(spot);
    }
    frame.spots.spots.insert(frame.spots.spots.begin(), clump.begin(), clump.end());  // brightest first
  }
  const IdentifyEvaluation evaluation = identifyAll(frames, world().sensor.nominal);
  EXPECT_GE(evaluation.solved, 9);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
}

TEST(Identify, ToleratesNominalFocalLengthFivePercentOffEitherWay) {
  const auto frames = renderAndDetect(30, 6);
  for (double factor : {0.95, 1.05}) {
    CameraModel believed = world().sensor.nominal;
    believed.focal_mm *= factor;
    const IdentifyEvaluation evaluation = identifyAll(frames, believed);
    EXPECT_GE(evaluation.solved, 29) << factor;
    EXPECT_EQ(evaluation.frames_with_wrong, 0) << factor;
  }
}

// A camera given 30 % wrong is not identified (the tolerance is exact), but the reason says which
// focal length the frame does fit, so the user knows what to give instead.
TEST(Identify, FocalLengthBeyondTheToleranceIsRefusedAndNamedInTheReason) {
  const auto frames = renderAndDetect(6, 10);
  CameraModel believed = world().sensor.nominal;
  believed.focal_mm *= 1.3;
  int named = 0;
  for (const auto& f : frames) {
    const Identification id = identifyStars(f.spots, believed, world().catalog, world().database);
    EXPECT_FALSE(id.solved);
    if (id.failure != IdentifyFailure::kFocalBeyondTolerance) continue;
    ++named;
    const std::string fits = "but one fits ";
    const auto at = id.reason.find(fits);
    ASSERT_NE(at, std::string::npos) << id.reason;
    EXPECT_NEAR(std::stod(id.reason.substr(at + fits.size())), f.truth.true_camera.focal_mm, 0.01 * f.truth.true_camera.focal_mm)
        << id.reason;
    const std::string widen = "widen --focal-tolerance to ";
    const auto suggestion = id.reason.find(widen);
    ASSERT_NE(suggestion, std::string::npos) << id.reason;
    const double needed_percent = 100.0 * std::abs(f.truth.true_camera.focal_mm / believed.focal_mm - 1.0);
    const double suggested_percent = std::stod(id.reason.substr(suggestion + widen.size()));
    EXPECT_GT(suggested_percent, needed_percent) << id.reason;
    EXPECT_LE(suggested_percent, 100.0 * kWidestFocalTolerance) << id.reason;
  }
  EXPECT_GE(named, 5);
}

TEST(Identify, ToleratesFalseAndMissingSpots) {
  auto frames = renderAndDetect(30, 7);
  for (std::size_t i = 0; i < frames.size(); ++i) perturbSpots(frames[i].spots, {0.1, 3, false}, 3 + i);
  const IdentifyEvaluation evaluation = identifyAll(frames, world().sensor.nominal);
  EXPECT_GE(evaluation.solved, 29);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
}

// Edge ratios cannot tell a mirror image: a frame flipped left-right is identified as one
// (parity -1, its matches where the flipped truth has them), never as a wrong match of the told
// parity; told to search that parity only, it is not identified at all.
TEST(Identify, AMirroredFrameIsIdentifiedAsAMirrorImageAndOnlyAsOne) {
  auto frames = renderAndDetect(10, 8);
  for (auto& f : frames) perturbSpots(f.spots, {0.0, 0, true}, 0);
  IdentifyOptions told_only;
  told_only.parity_search = ParitySearch::kToldOnly;
  for (const auto& f : frames) {
    const Identification id = identifyStars(f.spots, world().sensor.nominal, world().catalog, world().database);
    ASSERT_TRUE(id.solved) << id.reason;
    EXPECT_EQ(id.camera_estimate.parity, -1);
    const IdentificationOutcome outcome = identificationOutcome({f.truth, id});
    EXPECT_EQ(outcome.wrong_matches, 0) << outcome.failure;
    EXPECT_LT(outcome.boresight_error_arcsec, 60.0);
    EXPECT_FALSE(identifyStars(f.spots, world().sensor.nominal, world().catalog, world().database, told_only).solved);
  }
}

// Close pairs of catalog stars, 2 to 6 px apart on the he2016 detector, the brighter within the
// verification depth: where the brighter one's spot is missing, the fainter one's spot (its
// companion perhaps beyond the depth) sits nearer its prediction than any chance spot could.
std::vector<std::pair<int, int>> closePairs(const StarCatalog& catalog, double scale_rad_per_px, std::size_t wanted) {
  std::vector<std::pair<int, int>> pairs;
  const auto& stars = catalog.stars();
  for (int i = 0; i < static_cast<int>(stars.size()) && pairs.size() < wanted; ++i) {
    if (stars[i].vmag > 6.5) continue;
    for (int j : catalog.queryCone(stars[i].unit, 6.0 * scale_rad_per_px, 7.5)) {
      const double separation_px = std::acos(std::min(1.0, stars[i].unit.dot(stars[j].unit))) / scale_rad_per_px;
      if (j != i && separation_px >= 2.0 && stars[j].vmag >= stars[i].vmag) {
        pairs.push_back({i, j});
        break;
      }
    }
  }
  return pairs;
}

TEST(Identify, OfAClosePairWhoseBrighterStarIsMissingTheFainterSpotIsNeverTakenForIt) {
  const auto& w = world();
  const double scale = w.sensor.truth.pitch_mm / w.sensor.truth.focal_mm;
  const auto pairs = closePairs(w.catalog, scale, 40);
  ASSERT_GE(pairs.size(), 20u);
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> offset(-5.0, 5.0), roll(0.0, 360.0);
  std::vector<FrameIdentification> results;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const CatalogStar& brighter = w.catalog.stars()[pairs[k].first];
    const Attitude attitude{brighter.ra_deg + offset(rng) / std::cos(brighter.dec_deg * kDegToRad),
                            std::clamp(brighter.dec_deg + offset(rng), -89.0, 89.0), roll(rng)};
    RenderedFrame frame = renderFrame(w.sensor, w.catalog, attitude, 900 + k);
    SpotList spots = detectSpots(imageFromFrame(frame), detectOptionsFor(w.sensor));
    const auto truth = std::find_if(frame.truth.stars.begin(), frame.truth.stars.end(),
                                    [&](const TruthStar& s) { return s.catalog_id == brighter.id; });
    if (truth == frame.truth.stars.end()) continue;
    std::erase_if(spots.spots, [&](const Spot& s) { return std::hypot(s.x_px - truth->x_px, s.y_px - truth->y_px) < 1.5; });
    results.push_back({frame.truth, identifyStars(spots, w.sensor.nominal, w.catalog, w.database)});
  }
  ASSERT_GE(results.size(), 15u);
  const IdentifyEvaluation evaluation = evaluateIdentification(results);
  EXPECT_EQ(evaluation.frames_with_wrong, 0) << (evaluation.failures.empty() ? "" : evaluation.failures.front().reason);
  EXPECT_GE(evaluation.solved, static_cast<int>(results.size()) - 1);
}

TEST(Identify, TooFewStarsFailsCleanlyWithAReason) {
  SpotList spots;
  spots.width_px = spots.height_px = 1024;
  spots.spots = {{100, 100, 1000}, {500, 500, 900}, {900, 200, 800}};
  const Identification id = identifyStars(spots, world().sensor.nominal, world().catalog, world().database);
  EXPECT_FALSE(id.solved);
  EXPECT_NE(id.reason.find("too few spots"), std::string::npos);
  EXPECT_TRUE(id.matches.empty());
}

TEST(Identify, AttitudeAndFocalScaleAgreeWithTruth) {
  const auto frames = renderAndDetect(10, 9);
  for (const auto& f : frames) {
    const Identification id = identifyStars(f.spots, world().sensor.nominal, world().catalog, world().database);
    ASSERT_TRUE(id.solved);
    // The boresight moves with the fitted principal point, so allow about 1 px of it.
    EXPECT_LT(boresightSeparationDeg(id.attitude, f.truth.attitude) * 3600.0, 90.0);
    EXPECT_LT(std::abs(rollDifferenceDeg(id.attitude, f.truth.attitude)) * 3600.0, 120.0);
    EXPECT_NEAR(id.focal_scale, 44.43 / 43.56, 0.002);
    EXPECT_NEAR(id.camera_estimate.q1, 5e-4, 1e-4);
  }
}

TEST(Identify, WahbaRecoversAKnownRotation) {
  const Eigen::Matrix3d truth = cameraFromInertial({33.0, -12.0, 77.0});
  std::vector<Eigen::Vector3d> inertial = {unitVectorFromRaDec(30, -10), unitVectorFromRaDec(36, -14),
                                           unitVectorFromRaDec(31, -15)};
  std::vector<Eigen::Vector3d> camera;
  for (const auto& v : inertial) camera.push_back(truth * v);
  EXPECT_NEAR((solveWahba(camera, inertial) - truth).norm(), 0.0, 1e-12);
}

// The database and the pattern sizes follow the camera: a 40 deg and an 8 deg field (the he2016
// detector behind other lenses) are identified with the databases derived for them.
TEST(Identify, FieldsFromEightToFortyDegreesAreIdentifiedWithoutAWrongMatch) {
  const auto& w = world();
  for (const char* name : {"sensors/wide40.json", "sensors/narrow8.json"}) {
    const Sensor sensor = loadSensor(assetPath(name));
    const FieldDatabases databases(w.catalog, sensor.nominal, 0.10, "");
    const IdentifyOptions options = identifyOptionsFor(sensor.nominal, w.catalog, 0.10);
    std::mt19937_64 rng(11);
    std::vector<FrameIdentification> results;
    for (int i = 0; i < 12; ++i) {
      RenderedFrame frame = renderFrame(sensor, w.catalog, randomAttitude(rng), 500 + i);
      const SpotList spots = detectSpots(imageFromFrame(frame), detectOptionsFor(sensor));
      results.push_back({frame.truth, identifyStars(spots, sensor.nominal, w.catalog, databases, options)});
    }
    const IdentifyEvaluation evaluation = evaluateIdentification(results);
    EXPECT_GE(evaluation.solved, 10) << name;
    EXPECT_EQ(evaluation.frames_with_wrong, 0) << name;
  }
}

}  // namespace
}  // namespace starcal
