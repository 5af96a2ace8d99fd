// Frames that once went wrong in a campaign, simulated again alone: each test names the campaign
// and the frame, says what went wrong, and checks that it no longer does. A frame of
// `eval-identify --random N --seed S` is rendered with frameSeed(S, k) at randomAttitudes(k + 1,
// S)[k], its clutter drawn with perturbationSeed(S, k); a frame of `run --frames N --seed S` the
// same, without clutter: the path every command takes (simulateFrame).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <utility>

#include "starcal/frames.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/jobs.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

const StarCatalog& bundledCatalog() {
  static const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  return catalog;
}

// The he2016 sensor whose nominal focal length is `factor` times its own (the truth unchanged),
// as a user's sensor file that says so is read.
Sensor he2016WithNominalFocalTimes(double factor) {
  nlohmann::json sensor = readJsonFile(assetPath("sensors/he2016.json"));
  sensor["nominal_camera"]["focal_mm"] = sensor["nominal_camera"]["focal_mm"].get<double>() * factor;
  return sensorFromJson(sensor, "long.json");
}

// Frame `frame` of a campaign of `sensor` at `seed`, with the clutter given, as the rendered
// commands identify it (the focal length known to kRenderedFocalTolerance).
SimulatedFrame campaignFrame(const Sensor& sensor, std::uint64_t seed, int frame, const std::optional<SpotPerturbation>& clutter) {
  const FieldDatabases databases(bundledCatalog(), sensor.nominal, kRenderedFocalTolerance, "");
  const FrameStages stages =
      FrameStages::forSensor(sensor, bundledCatalog(), databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  SimulationOptions options;
  options.perturbation = clutter;
  options.perturbation_seed = perturbationSeed(seed, frame);
  return simulateFrame(stages, randomAttitudes(frame + 1, seed)[frame], frameSeed(seed, frame), options);
}

SimulatedFrame evalIdentifyFrame(std::uint64_t seed, int frame, const SpotPerturbation& clutter = {}) {
  static const Sensor he2016 = loadSensor(assetPath("sensors/he2016.json"));
  return campaignFrame(he2016, seed, frame, clutter);
}

int wrongMatches(const SimulatedFrame& simulated) {
  return evaluateIdentification({{simulated.truth, simulated.identification}}).wrong_matches;
}

// Solved, every match right, and the fit as tight as the centroids (0.1 px).
void expectSolvedTightlyWithoutAWrongMatch(const SimulatedFrame& simulated) {
  ASSERT_TRUE(simulated.identification.solved) << simulated.identification.reason;
  const IdentifyEvaluation evaluation = evaluateIdentification({{simulated.truth, simulated.identification}});
  EXPECT_EQ(evaluation.wrong_matches, 0) << evaluation.failures.front().reason;
  EXPECT_LT(simulated.identification.residual_rms_px, 0.1);
}

// Frame 4839 of `eval-identify --random 10000 --seed 1`: a 3rd-magnitude star on the last row,
// predicted just off the detector, and a 6th-magnitude neighbour 3 px away predicted on it. The
// bright star must own its spot; the neighbour took it (the one wrong match in 10 000 frames).
TEST(IdentifyRegressions, AStarPredictedJustOffTheEdgeStillOwnsTheSpotItMakesThere) {
  expectSolvedTightlyWithoutAWrongMatch(evalIdentifyFrame(1, 4839));
}

// Frame 161 of `eval-identify --random 200 --seed 8007 --false-spots 5 --drop-fraction 0.2` and
// frame 6391 of the same at --seed 33: close pairs (HR 4242 and HR 4241, 3.5 px apart; HR 4971
// and HR 4967, 4.8 px apart, the latter just off the edge) with one spot between them, and a fit
// the false spots and the held principal point had loosened to 0.5 px. The other star took the
// spot; against the final, tight fit such a match stands out and is dropped.
TEST(IdentifyRegressions, AClosePairsOtherSpotThatALooseFitLetInIsDroppedAgainstTheFinalFit) {
  for (const auto& [seed, frame] : {std::pair<std::uint64_t, int>{8007, 161}, {33, 6391}}) {
    const SimulatedFrame simulated = evalIdentifyFrame(seed, frame, {0.2, 5, false});
    ASSERT_TRUE(simulated.identification.solved) << simulated.identification.reason;
    EXPECT_EQ(wrongMatches(simulated), 0) << "seed " << seed << " frame " << frame;
  }
}

// Frame 1046 of `eval-identify --random 10000 --seed 33 --drop-fraction 0.4`: HR 2432's spot is
// dropped, a faint fragment of its image 3.3 px away is left, and a fit with the principal point
// still held 10 px from the truth let it in as the star. Against the final fit it stands out.
TEST(IdentifyRegressions, AMatchThatStandsOutAgainstTheFinalFitIsDroppedAndTheCameraRefitted) {
  expectSolvedTightlyWithoutAWrongMatch(evalIdentifyFrame(33, 1046, {0.4, 0, false}));
}

// Frame 5822 of `eval-identify --random 10000 --seed 33 --drop-fraction 0.4`: HR 8600's spot is
// dropped and HR 8602's, 5.6 px away on the left edge, is left. The fit bent towards it (2.3 px
// its residual, 0.5 px the median); left out, it is 5.6 px from the others' fit, which fits them
// to 0.05 px: it is dropped, and the frame matched again at the tolerance the fit then earns.
TEST(IdentifyRegressions, AWrongMatchTheFitBentTowardsIsFoundByLeavingItOut) {
  expectSolvedTightlyWithoutAWrongMatch(evalIdentifyFrame(33, 5822, {0.4, 0, false}));
}

// `run --frames 50 --seed 1007` of a sensor whose nominal focal length is 15 % long (the truth
// 13 % short of it, beyond the 10 % rendered runs allow): no frame is solved with a camera
// outside the tolerance, and none with a wrong match.
TEST(IdentifyRegressions, ACameraOutsideTheToleranceIsNeverReportedAsSolved) {
  const Sensor long_nominal = he2016WithNominalFocalTimes(1.15);
  for (int frame = 0; frame < 50; ++frame) {
    const SimulatedFrame simulated = campaignFrame(long_nominal, 1007, frame, std::nullopt);
    if (!simulated.identification.solved) continue;
    EXPECT_LE(std::abs(simulated.identification.focal_scale - 1.0), kRenderedFocalTolerance) << "frame " << frame;
    EXPECT_EQ(wrongMatches(simulated), 0) << "frame " << frame;
  }
}

// Frame 878 of `run --frames 1000 --seed 1` with the nominal focal length 14 % long (the truth
// 10.5 % short of it, the tolerance 10 %): its fit stopped at a focal scale of 0.906, inside the
// tolerance, held there by matches that only a camera inside it makes (residual 1.05 px, wrong
// matches). It is refused.
TEST(IdentifyRegressions, AFitHeldInsideTheToleranceByItsOwnMatchesIsRefused) {
  const SimulatedFrame simulated = campaignFrame(he2016WithNominalFocalTimes(1.14), 1, 878, std::nullopt);
  EXPECT_FALSE(simulated.identification.solved);
}

// Frame 837 of the same run: its fit stopped at a focal scale of 0.906 with a distortion bent the
// wrong way (q1 -7.7e-4 against the true +5e-4), 54 of 142 predicted stars matched, 3 of them
// wrong. Grown outwards with wide windows, more stars fit the true camera, beyond the tolerance:
// the frame is refused, and the reason names the focal length it fits (the true 44.43 mm).
TEST(IdentifyRegressions, AFitThatMoreStarsPullBeyondTheToleranceIsRefusedAndTheReasonNamesTheFocalLength) {
  const Identification id = campaignFrame(he2016WithNominalFocalTimes(1.14), 1, 837, std::nullopt).identification;
  EXPECT_FALSE(id.solved);
  EXPECT_EQ(id.failure, IdentifyFailure::kFocalBeyondTolerance) << id.reason;
  EXPECT_NE(id.reason.find("one fits 44.4"), std::string::npos) << id.reason;
}

// Frame 2163 of `run --frames 10000 --seed 1` with the nominal focal length 11 % long (the truth
// 8 % short of it, inside the tolerance): the first fit matched the inner 27 of 60 predicted
// stars with the focal length and the distortion traded against each other (q1 2.3e-5 against the
// true 5e-4, residual 0.77 px, the attitude 0.2 deg off, 2 wrong matches). Grown outwards it is
// the true camera, every star right.
TEST(IdentifyRegressions, AFitThatStopsShortOfTheFrameIsGrownOutwardsToTheTrueCamera) {
  const SimulatedFrame simulated = campaignFrame(he2016WithNominalFocalTimes(1.11), 1, 2163, std::nullopt);
  const Identification& id = simulated.identification;
  ASSERT_TRUE(id.solved) << id.reason;
  EXPECT_EQ(wrongMatches(simulated), 0);
  EXPECT_GE(id.matches.size(), 50u);
  EXPECT_LT(id.residual_rms_px, 0.1);
  EXPECT_NEAR(id.camera_estimate.focal_mm, 44.43, 0.05);
}

}  // namespace
}  // namespace starcal
