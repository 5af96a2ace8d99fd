// The paper's own computation of its Table 2 (section 3): every frame calibrated alone by least
// squares on the stars a case or an incidence-angle band selects, the per-frame focal lengths
// averaged; its cases at the paper's pointing, with the bright stars and with the deep catalog.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "../core/scratch_folder.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/experiment.hpp"
#include "starcal/json_io.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

const Sensor& he2016() {
  static const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  return sensor;
}

// A noise-free frame: `count` directions spread evenly over a cone of `max_deg` about the
// boresight (a golden-angle spiral turned by `turn_rad`), imaged by the true camera; those on the
// detector are kept. The reference of each star is its camera-frame direction: inter-star angles
// do not depend on the attitude.
CalibrationFrame evenlySpreadFrame(const CameraModel& truth, double max_deg, int count, double turn_rad) {
  CalibrationFrame frame;
  frame.name = "spread";
  const double golden_angle = kPi * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < count; ++k) {
    const double alpha = max_deg * kDegToRad * std::sqrt((k + 0.5) / count);
    const double azimuth = turn_rad + k * golden_angle;
    const Eigen::Vector3d bearing(std::sin(alpha) * std::cos(azimuth), std::sin(alpha) * std::sin(azimuth), std::cos(alpha));
    const auto pixel = pixelFromBearing(truth, bearing);
    if (!pixel || !isOnDetector(truth, *pixel)) continue;
    frame.stars.push_back({hrStar(k + 1), pixel->x(), pixel->y(), bearing});
  }
  return frame;
}

StarFilter everyStar() {
  return [](const CalibrationStar&) { return true; };
}

// ---- Per-frame fits and their average ------------------------------------------------------

TEST(PerFrameFits, AverageIsTheMeanOfEachFramesOwnFitAndAnUndeterminedFrameIsCountedNotAveraged) {
  const Sensor& sensor = he2016();
  std::vector<CalibrationFrame> frames = {evenlySpreadFrame(sensor.truth, 3.0, 40, 0.0),
                                          evenlySpreadFrame(sensor.truth, 5.0, 60, 1.0),
                                          evenlySpreadFrame(sensor.truth, 8.0, 80, 2.0)};
  CalibrationFrame two_stars = frames[0];
  two_stars.stars.resize(2);
  frames.push_back(two_stars);
  const CalibrationOptions options = perFrameOptions(PerFrameFit::kPaperFocalAndPrincipalPoint);

  const PerFrameAverage average = averagePerFrameFits(frames, sensor.nominal, options, everyStar());

  double mean = 0.0;
  for (int i = 0; i < 3; ++i) mean += calibrateWithPolicy({frames[i]}, sensor.nominal, options).camera.focal_mm / 3.0;
  EXPECT_EQ(average.frames, 4);
  EXPECT_EQ(average.determined, 3);
  EXPECT_NE(average.reason.find("only 2 distinct stars"), std::string::npos) << average.reason;
  EXPECT_NEAR(average.mean_focal_mm, mean, 1e-12);
  EXPECT_GT(average.frame_spread_mm, 0.0);  // the frames' fits differ: distortion biases each by its stars
  EXPECT_EQ(average.fewest_stars, 2);
  // The average of the per-frame fits is not the fit of the frames pooled.
  const double pooled = calibrateWithPolicy({frames[0], frames[1], frames[2]}, sensor.nominal, options).camera.focal_mm;
  EXPECT_GT(std::abs(average.mean_focal_mm - pooled), 1e-4);
}

TEST(PerFrameFits, ThePaperFitFreesFAloneOrFCxCyAndEveryFitIsPlainLeastSquares) {
  const Sensor& sensor = he2016();
  const CalibrationFrame frame = evenlySpreadFrame(sensor.truth, 8.0, 60, 0.5);
  const std::pair<PerFrameFit, std::size_t> expected[] = {{PerFrameFit::kPaperFocal, 1},
                                                          {PerFrameFit::kPaperFocalAndPrincipalPoint, 3},
                                                          {PerFrameFit::kJoint, 4}};
  for (const auto& [fit, parameters] : expected) {
    const CalibrationOptions options = perFrameOptions(fit);
    EXPECT_FALSE(options.robust) << toString(fit);  // eq. 6: (A^T A)^-1 A^T R
    EXPECT_EQ(calibrateWithPolicy({frame}, sensor.nominal, options).parameters.size(), parameters) << toString(fit);
  }
}

TEST(PerFrameFits, ACasesStarsAreTheOnesCalibrateItselfSelects) {
  const Sensor& sensor = he2016();
  const std::vector<CalibrationFrame> frames = {evenlySpreadFrame(sensor.truth, 4.0, 120, 0.0)};
  for (StarSelection selection : {StarSelection::kCase1, StarSelection::kCase2, StarSelection::kCase3}) {
    CalibrationOptions by_calibrate = perFrameOptions(PerFrameFit::kPaperFocalAndPrincipalPoint);
    by_calibrate.selection = selection;
    const CalibrationResult own = calibrateWithPolicy(frames, sensor.nominal, by_calibrate);
    const PerFrameAverage filtered = averagePerFrameFits(frames, sensor.nominal, perFrameOptions(PerFrameFit::kPaperFocalAndPrincipalPoint),
                                                         caseStars(selection, sensor.nominal));
    EXPECT_EQ(filtered.mean_stars, own.stars) << toString(selection);
    EXPECT_DOUBLE_EQ(filtered.mean_focal_mm, own.camera.focal_mm) << toString(selection);
  }
}

// ---- The curve behind Table 2 ---------------------------------------------------------------

TEST(IncidenceBands, ThePaperModelsFocalErrorRisesWithTheBandAndFollowsEq14WhileTheJointModelStaysTrue) {
  const Sensor& sensor = he2016();
  std::vector<CalibrationFrame> frames;
  for (int i = 0; i < 3; ++i) frames.push_back(evenlySpreadFrame(sensor.truth, 14.0, 1500, 0.7 * i));
  double previous = -1.0;
  for (double from : {1.0, 3.0, 5.0, 7.0, 9.0}) {
    const StarFilter band = incidenceBand(from, from + 1.0, sensor.nominal);
    const double paper = averagePerFrameFits(frames, sensor.nominal, perFrameOptions(PerFrameFit::kPaperFocal), band).mean_focal_mm -
                         sensor.truth.focal_mm;
    const double joint = averagePerFrameFits(frames, sensor.nominal, perFrameOptions(PerFrameFit::kJoint), band).mean_focal_mm -
                         sensor.truth.focal_mm;
    EXPECT_GT(paper, previous) << "band " << from;
    previous = paper;
    if (from < 3.0) continue;
    // Eq. 14: a star at radius r makes the paper's model read f off by about q1 f r^2 (nearer the
    // centre the principal point, held 0.15 mm from the true one, weighs as much as distortion).
    const double r_mm = sensor.truth.focal_mm * std::tan((from + 0.5) * kDegToRad);
    const double eq14 = sensor.truth.q1 * sensor.truth.focal_mm * r_mm * r_mm;
    EXPECT_NEAR(paper, eq14, 0.25 * eq14) << "band " << from;
    EXPECT_LT(std::abs(joint), 1e-3) << "band " << from;  // q1 is fitted, not absorbed by f
  }
}

// ---- The paper's pointing -------------------------------------------------------------------

const testing_support::ScratchFolder& scratch() {
  static const testing_support::ScratchFolder folder("starcal_paper_computation_test");
  return folder;
}

const StarCatalog& deep() {
  static const StarCatalog catalog = catalogFor(kDeepCatalog, he2016().nominal, (scratch().path() / "cache").string());
  return catalog;
}

TEST(PaperPointing, TheDeepMagnitudeIsTheShallowestGivingEveryCaseItsStars) {
  const double magnitude = deepMagnitudeForCases(deep(), he2016(), kPaperPointing);
  for (int stars : catalogStarsPerCase(deep(), he2016(), kPaperPointing, magnitude)) EXPECT_GE(stars, kStarsPerCaseWanted);
  const auto shallower = catalogStarsPerCase(deep(), he2016(), kPaperPointing, magnitude - 0.5);
  EXPECT_LT(*std::min_element(shallower.begin(), shallower.end()), kStarsPerCaseWanted) << "at V " << magnitude - 0.5;
}

TEST(PaperPointing, Case1IsDeterminedWithTheDeepCatalogButNotWithTheStarsAMv6SensorSees) {
  const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  PaperComputationOptions options;
  options.frames = 3;
  options.seeds = 1;
  const PaperTable2Reproduction reproduction = runHe2016PaperComputation(he2016(), bundled, deep(), options);
  ASSERT_EQ(reproduction.variants.size(), 2u);
  const PaperVariantResult& bright = reproduction.variants[0];
  const PaperVariantResult& faint = reproduction.variants[1];
  EXPECT_EQ(bright.magnitude_limit, he2016().magnitude_limit);
  EXPECT_LT(bright.catalog_stars_per_case[0], 3);  // about two stars within 2 deg of RA 10, Dec 35
  for (const PaperCaseResult& c : bright.cases) {
    if (c.selection != StarSelection::kCase1) continue;
    EXPECT_EQ(c.per_seed.at(0).determined, 0);
    EXPECT_NE(c.per_seed.at(0).reason.find("distinct stars"), std::string::npos) << c.per_seed.at(0).reason;
  }
  for (const PaperCaseResult& c : faint.cases) {
    EXPECT_GT(c.per_seed.at(0).determined, 0) << toString(c.selection) << ", " << toString(c.fit);
    EXPECT_GE(c.per_seed.at(0).fewest_stars, 5) << toString(c.selection) << ", " << toString(c.fit);
    EXPECT_EQ(c.error_mm.seeds, 1);
  }
  // The ordering the paper found: case 1 < case 2 < case 3.
  auto error = [&](StarSelection selection) {
    for (const PaperCaseResult& c : faint.cases) {
      if (c.selection == selection && c.fit == PerFrameFit::kPaperFocal) return c.error_mm.mean;
    }
    return 0.0;
  };
  EXPECT_LT(std::abs(error(StarSelection::kCase1)), error(StarSelection::kCase2));
  EXPECT_LT(error(StarSelection::kCase2), error(StarSelection::kCase3));
  // The curve is drawn for the deep variant only, and each of the paper's numbers is placed on it.
  EXPECT_TRUE(bright.bands.empty());
  EXPECT_FALSE(faint.bands.empty());
  EXPECT_EQ(faint.paper_points.size(), 6u);
  EXPECT_EQ(faint.ratios.size(), 4u);
}

}  // namespace
}  // namespace starcal
