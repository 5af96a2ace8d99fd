// Calibrating a lens with decentering: the Brown-Conrady fit, its derivatives, its accuracy and
// its standard errors, and what leaving the decentering out of the model does to f.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "synthetic_frames.hpp"

namespace starcal {
namespace {

using testing_support::syntheticFrames;

const CameraModel kNominal{43.56, 0.0, 0.0, 0.015, 1024, 1024, 0.0, 0.0, 0.0};

// The he2016 camera with its q1 as k1 = q1 f^2, and decentering p1 = 5e-4, p2 = -3e-4.
CameraModel decenteredTruth() {
  CameraModel camera{44.43, 0.15, 0.15, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
  camera.distortion_model = DistortionModel::kBrownConrady;
  camera.brown.k1 = 5e-4 * 44.43 * 44.43;
  camera.brown.p1 = 5e-4;
  camera.brown.p2 = -3e-4;
  return camera;
}

CalibrationOptions brownConrady() {
  CalibrationOptions options;
  options.distortion_model = DistortionModel::kBrownConrady;
  return options;
}

double valueOf(const CalibrationResult& r, CameraParameter p) {
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    if (r.parameters[a] == p) return r.values[a];
  }
  return NAN;
}

TEST(BrownConrady, AnalyticJacobianOfEveryTermMatchesFiniteDifferencesInEitherParity) {
  CameraModel camera = decenteredTruth();
  camera.brown.k2 = -0.1;
  camera.brown.k3 = 0.2;
  camera.brown.k4 = 0.01;
  camera.brown.k5 = -0.02;
  camera.brown.k6 = 0.03;
  camera.brown.s1 = 1e-4;
  camera.brown.s2 = -2e-4;
  camera.brown.s3 = 3e-4;
  camera.brown.s4 = -1e-4;
  const CalibrationStar a{hrStar(1), 100.0, 900.0, unitVectorFromRaDec(10, 20)};
  const CalibrationStar b{hrStar(2), 800.0, 300.0, unitVectorFromRaDec(14, 28)};
  for (int parity : {1, -1}) {
    camera.parity = parity;
    testing_support::expectGradientMatchesFiniteDifferences(camera, a, b, [](std::size_t k) { return k == 0 ? 1e-5 : k < 3 ? 1e-6 : 1e-7; });
  }
}

TEST(BrownConrady, TheFitRecoversFocalLengthPrincipalPointAndDecenteringWithinTwoStandardErrors) {
  const CameraModel truth = decenteredTruth();
  const CalibrationResult r = calibrate(syntheticFrames(truth, 100, 40, 0.05, 3), kNominal, brownConrady());
  ASSERT_EQ(parameterNames(r.parameters), (std::vector<std::string>{"f_mm", "cx_mm", "cy_mm", "k1", "p1", "p2"}));
  EXPECT_EQ(r.camera.distortion_model, DistortionModel::kBrownConrady);
  EXPECT_LT(std::abs(r.camera.focal_mm - truth.focal_mm), 2.0 * standardErrorOf(r, CameraParameter::kFocal));
  EXPECT_LT(std::abs(r.camera.focal_mm - truth.focal_mm), 0.2e-3) << "error " << (r.camera.focal_mm - truth.focal_mm) * 1e3 << " um";
  for (CameraParameter p : {CameraParameter::kCx, CameraParameter::kCy, CameraParameter::kK1, CameraParameter::kP1, CameraParameter::kP2}) {
    EXPECT_LT(std::abs(valueOf(r, p) - parameterValue(truth, p)), 2.5 * standardErrorOf(r, p)) << parameterName(p);
  }
}

// Pairs sharing stars are correlated in this model as in the radial one: the sandwich's standard
// errors must match the spread over independent noise.
TEST(BrownConrady, StandardErrorsMatchTheSpreadOverRepeatedCentroidNoise) {
  const CameraModel truth = decenteredTruth();
  constexpr int kRepetitions = 30;
  const CameraParameter checked[] = {CameraParameter::kFocal, CameraParameter::kK1, CameraParameter::kP1, CameraParameter::kP2};
  std::vector<std::vector<double>> values(4);
  std::vector<double> mean_se(4, 0.0);
  for (int k = 0; k < kRepetitions; ++k) {
    const CalibrationResult r = calibrate(syntheticFrames(truth, 8, 25, 0.1, 200 + k), kNominal, brownConrady());
    for (int c = 0; c < 4; ++c) {
      values[c].push_back(valueOf(r, checked[c]));
      mean_se[c] += standardErrorOf(r, checked[c]) / kRepetitions;
    }
  }
  for (int c = 0; c < 4; ++c) {
    double mean = 0.0, square = 0.0;
    for (double x : values[c]) mean += x / kRepetitions;
    for (double x : values[c]) square += (x - mean) * (x - mean) / (kRepetitions - 1.0);
    const double ratio = std::sqrt(square) / mean_se[c];
    // 30 repetitions estimate a spread to about 13 %: allow 0.65-1.5.
    EXPECT_GT(ratio, 0.65) << parameterName(checked[c]);
    EXPECT_LT(ratio, 1.5) << parameterName(checked[c]);
  }
}

// The paper's point, one step on: distortion left out of the model moves the principal point.
// To first order a shift of the principal point is a rotation plus the field (x^2, x y), which is
// part of p2's (r^2 + 2 x^2, 2 x y): a radial-only fit hides the decentering there, with a
// residual hardly above the full model's, and a principal point off by many standard errors.
TEST(BrownConrady, LeavingTheDecenteringOutMovesThePrincipalPointByManyStandardErrors) {
  const CameraModel truth = decenteredTruth();
  const auto frames = syntheticFrames(truth, 100, 40, 0.05, 5);
  const CalibrationResult radial = calibrate(frames, kNominal, {});
  const CalibrationResult brown = calibrate(frames, kNominal, brownConrady());
  EXPECT_GE(radial.rms_after_arcsec, brown.rms_after_arcsec);
  const double shift_mm = std::hypot(radial.camera.cx_mm - truth.cx_mm, radial.camera.cy_mm - truth.cy_mm);
  EXPECT_GT(shift_mm, 5.0 * std::max(standardErrorOf(radial, CameraParameter::kCx), standardErrorOf(radial, CameraParameter::kCy)));
  EXPECT_LT(std::abs(brown.camera.cy_mm - truth.cy_mm), 3.0 * standardErrorOf(brown, CameraParameter::kCy));  // 3 sigma
}

// By the same first-order identity, a thin prism's (r^2, 0) is p2's field minus twice the
// principal point's: with cx, p2 and s1 all free the star angles cannot separate them, and the
// fit says so rather than share the distortion out at random. With the principal point held
// (known from another source) the prism term is fitted.
TEST(BrownConrady, AThinPrismTermIsFittedWithThePrincipalPointHeldAndRefusedAsDegenerateWithout) {
  CameraModel truth = decenteredTruth();
  truth.brown.s1 = 4e-4;
  const auto frames = syntheticFrames(truth, 60, 40, 0.05, 9);
  CalibrationOptions options = brownConrady();
  options.kept_free.add(CameraParameter::kS1);
  EXPECT_THROW(calibrate(frames, kNominal, options), NoSolutionError);
  CameraModel nominal = kNominal;
  nominal.cx_mm = truth.cx_mm;
  nominal.cy_mm = truth.cy_mm;
  options.held = kPrincipalPoint;
  const CalibrationResult r = calibrate(frames, nominal, options);
  EXPECT_LT(std::abs(valueOf(r, CameraParameter::kS1) - 4e-4), 2.5 * standardErrorOf(r, CameraParameter::kS1));
  EXPECT_LT(std::abs(r.camera.focal_mm - truth.focal_mm), 2.5 * standardErrorOf(r, CameraParameter::kFocal));
}

}  // namespace
}  // namespace starcal

namespace starcal {
namespace {

// What the data choose, over 20 seeds of 100 frames of 40 stars (0.05 px noise): no distortion,
// the radial model or Brown-Conrady, as the truth has it, in at least 19 of 20.
std::string chosenModel(const CameraModel& truth, std::uint64_t seed) {
  const CalibrationResult r = calibrateWithPolicy(testing_support::syntheticFrames(truth, 100, 40, 0.05, seed), kNominal, {});
  if (r.model == CalibrationModel::kPaper) return "none";
  return r.model_choice ? r.model_choice->chosen : "no choice made";
}

TEST(ModelChoice, TheDataChooseTheTrueModelInNineteenOfTwentySeeds) {
  CameraModel none{44.43, 0.15, 0.15, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
  CameraModel radial = none;
  radial.q1 = 5e-4;
  const std::pair<const char*, CameraModel> truths[] = {{"none", none}, {"radial", radial}, {"brown_conrady", decenteredTruth()}};
  for (const auto& [model, truth] : truths) {
    int right = 0;
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
      const std::string chosen = chosenModel(truth, 500 + seed);
      right += chosen == model;
      if (chosen != model) std::printf("%s truth, seed %d: %s chosen\n", model, static_cast<int>(500 + seed), chosen.c_str());
    }
    EXPECT_GE(right, 19) << model;
  }
}

TEST(ModelChoice, TheChoiceIsSaidWithBothCandidatesAndAHeldPrincipalPointRulesDecenteringOut) {
  const auto frames = testing_support::syntheticFrames(decenteredTruth(), 100, 40, 0.05, 77);
  const CalibrationResult free = calibrateWithPolicy(frames, kNominal, {});
  ASSERT_TRUE(free.model_choice);
  ASSERT_EQ(free.model_choice->candidates.size(), 2u);
  EXPECT_EQ(free.model_choice->candidates[0].model, "radial");
  EXPECT_GT(free.model_choice->statistic, free.model_choice->threshold);
  EXPECT_LE(free.model_choice->candidates[1].robust_sigma_arcsec, free.model_choice->candidates[0].robust_sigma_arcsec * 1.01);
  EXPECT_NE(describeModelChoice(free).find("model: brown_conrady, chosen by the data"), std::string::npos);
  CalibrationOptions held;
  held.held = kPrincipalPoint;
  const CalibrationResult r = calibrateWithPolicy(frames, kNominal, held);
  ASSERT_TRUE(r.model_choice);
  EXPECT_EQ(r.model_choice->chosen, "radial");
  EXPECT_NE(r.model_choice->reason.find("not tried: with the principal point held"), std::string::npos);
  // A model named is fitted as named: no choice.
  CalibrationOptions named;
  named.distortion_model = DistortionModel::kRadial;
  EXPECT_FALSE(calibrateWithPolicy(frames, kNominal, named).model_choice);
}

}  // namespace
}  // namespace starcal

namespace starcal {
namespace {

TEST(ModelChoice, ATermOnlyBrownConradyHasPicksThatModelAndATermTheModelLacksIsRefused) {
  const auto frames = testing_support::syntheticFrames(decenteredTruth(), 30, 30, 0.05, 9);
  CalibrationOptions free_p1;
  free_p1.kept_free.add(CameraParameter::kP1);
  EXPECT_EQ(calibrate(frames, kNominal, free_p1).camera.distortion_model, DistortionModel::kBrownConrady);
  CalibrationOptions radial_with_p1 = free_p1;
  radial_with_p1.distortion_model = DistortionModel::kRadial;
  try {
    calibrate(frames, kNominal, radial_with_p1);
    ADD_FAILURE() << "a radial fit freeing p1 was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(std::string(error.what()), "hold/free: p1 is not a term of the radial model (its terms: f, cx, cy, q1, q2, q3)");
  }
}

}  // namespace
}  // namespace starcal
