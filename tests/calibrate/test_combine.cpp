// Fits on disjoint frames combined through their normal equations (what `merge --combine` does
// for a campaign's shards) agree with one fit over all the frames.
#include <gtest/gtest.h>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "synthetic_frames.hpp"

namespace starcal {
namespace {

const CameraModel kNominal{43.56, 0.0, 0.0, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
const CameraModel kTruth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};

// Frames with centroid noise (px) that says how noisy they are, every star its own HR number
// (no catalog star shared between the parts).
std::vector<CalibrationFrame> noisyFrames(int frames, int stars_per_frame, double noise_px, std::uint64_t seed) {
  std::vector<CalibrationFrame> out = testing_support::syntheticFrames(kTruth, frames, stars_per_frame, noise_px, seed);
  std::int64_t number = 0;
  for (auto& frame : out) {
    frame.residual_rms_px = noise_px;
    for (auto& star : frame.stars) star.catalog_id = hrStar(++number);
  }
  return out;
}

std::vector<CalibrationFrame> slice(const std::vector<CalibrationFrame>& frames, std::size_t begin, std::size_t end) {
  return {frames.begin() + static_cast<std::ptrdiff_t>(begin), frames.begin() + static_cast<std::ptrdiff_t>(end)};
}

TEST(CombineCalibrations, FourPartsAgreeWithOneFitOverAllFramesToAHundredthOfTheirStandardError) {
  const auto frames = noisyFrames(80, 40, 0.05, 11);
  const CalibrationResult whole = calibrate(frames, kNominal);
  std::vector<CalibrationResult> parts;
  for (std::size_t k = 0; k < 4; ++k) parts.push_back(calibrate(slice(frames, 20 * k, 20 * (k + 1)), kNominal));
  const CalibrationResult combined = combineCalibrations(parts);
  ASSERT_EQ(combined.parameters, whole.parameters);
  for (Eigen::Index a = 0; a < whole.values.size(); ++a) {
    EXPECT_LT(std::abs(combined.values[a] - whole.values[a]), 0.01 * whole.standard_errors[a]) << parameterName(whole.parameters[a]);
    EXPECT_NEAR(combined.standard_errors[a] / whole.standard_errors[a], 1.0, 0.1) << parameterName(whole.parameters[a]);
  }
  EXPECT_EQ(combined.frames, whole.frames);
  EXPECT_EQ(combined.stars, whole.stars);
  EXPECT_EQ(combined.pairs, 4 * parts[0].pairs);
  EXPECT_NEAR(combined.rms_after_arcsec, whole.rms_after_arcsec, 0.02 * whole.rms_after_arcsec);
  EXPECT_NEAR(combined.rms_expected_arcsec, whole.rms_expected_arcsec, 1e-12 * whole.rms_expected_arcsec);
  EXPECT_DOUBLE_EQ(combined.camera.focal_mm, combined.values[0]);
  EXPECT_NE(combined.note.find("combined from 4 fits"), std::string::npos) << combined.note;
}

TEST(CombineCalibrations, OnePartIsItself) {
  const CalibrationResult fit = calibrate(noisyFrames(10, 30, 0.05, 12), kNominal);
  const CalibrationResult combined = combineCalibrations({fit});
  for (Eigen::Index a = 0; a < fit.values.size(); ++a) {
    EXPECT_NEAR(combined.values[a], fit.values[a], 1e-12 * std::abs(fit.values[a]) + 1e-18);
    EXPECT_NEAR(combined.standard_errors[a], fit.standard_errors[a], 1e-9 * fit.standard_errors[a]);
  }
}

TEST(CombineCalibrations, PartsThatFittedOtherParametersAreRefusedNamingThem) {
  const auto frames = noisyFrames(10, 30, 0.05, 13);
  CalibrationOptions held;
  held.held = kPrincipalPoint;
  const std::vector<CalibrationResult> parts = {calibrate(frames, kNominal), calibrate(frames, kNominal, held)};
  try {
    combineCalibrations(parts);
    FAIL() << "combined fits of different parameters";
  } catch (const NoSolutionError& error) {
    EXPECT_NE(std::string(error.what()).find("part 2 fitted f_mm, q1, part 1 f_mm, cx_mm, cy_mm, q1"), std::string::npos) << error.what();
  }
  EXPECT_THROW(combineCalibrations({}), NoSolutionError);
}

TEST(CombineCalibrations, TheJsonCarriesWhatCombiningNeedsAndReadsBackExactly) {
  const CalibrationResult fit = calibrate(noisyFrames(10, 30, 0.05, 14), kNominal);
  ASSERT_EQ(fit.information.rows(), 4);
  const CalibrationResult read = calibrationResultFromJson(toJson(fit), "fit.json");
  EXPECT_EQ(toJson(read), toJson(fit));
  nlohmann::json broken = toJson(fit);
  broken["information_matrix"][1] = {1.0, 2.0};
  try {
    calibrationResultFromJson(broken, "fit.json");
    FAIL() << "a ragged information matrix was read";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("fit.json: field 'information_matrix'"), std::string::npos) << error.what();
  }
}

TEST(CombineCalibrations, HonestPartsAgreeAndAPartMovedByTenStandardErrorsIsFoundAndNamed) {
  const auto frames = noisyFrames(80, 40, 0.05, 15);
  std::vector<CalibrationResult> parts;
  for (std::size_t k = 0; k < 4; ++k) parts.push_back(calibrate(slice(frames, 20 * k, 20 * (k + 1)), kNominal));
  for (const PartAgreement& agreement : agreementOfParts(parts)) {
    EXPECT_EQ(agreement.degrees_of_freedom, 4);
    EXPECT_FALSE(disagreesBeyondChance(agreement, parts.size())) << agreement.chi_square;
  }
  parts[2].values[0] += 10.0 * parts[2].standard_errors[0];
  const std::vector<PartAgreement> agreements = agreementOfParts(parts);
  EXPECT_TRUE(disagreesBeyondChance(agreements[2], parts.size())) << agreements[2].chi_square;
  EXPECT_EQ(agreements[2].most_off, "f_mm");
  EXPECT_GT(agreements[2].chi_square, agreements[0].chi_square);
  EXPECT_EQ(agreementOfParts({parts[0]})[0].p_value, 1.0);
}

TEST(CombineCalibrations, TheChiSquareProbabilityIsTheChiSquareDistributions) {
  // Two degrees of freedom: P(chi-square > x) = exp(-x / 2); one: erfc(sqrt(x / 2)).
  CalibrationResult part;
  part.parameters = {CameraParameter::kFocal, CameraParameter::kQ1};
  part.values = Eigen::Vector2d(0.0, 0.0);
  part.standard_errors = Eigen::Vector2d(1.0, 1.0);
  part.correlations = Eigen::Matrix2d::Identity();
  part.information = Eigen::Matrix2d::Identity();
  CalibrationResult other = part;
  for (double x : {0.5, 3.0, 12.0, 40.0}) {
    other.values = Eigen::Vector2d(std::sqrt(2.0 * x), 0.0);  // over the two covariances summed: chi-square x
    const PartAgreement agreement = agreementOfParts({part, other})[0];
    EXPECT_NEAR(agreement.chi_square, x, 1e-9 * x);
    EXPECT_NEAR(agreement.p_value, std::exp(-x / 2.0), 1e-9 * std::exp(-x / 2.0)) << x;
  }
}

TEST(CombineCalibrations, AnInformationMatrixThatIsNotTheFitsIsRefusedNamingTheField) {
  const CalibrationResult fit = calibrate(noisyFrames(10, 30, 0.05, 16), kNominal);
  EXPECT_NO_THROW(requireCombinable(fit, "fit.json"));
  const auto refused = [&](CalibrationResult changed, const std::string& fragment) {
    try {
      requireCombinable(changed, "fit.json");
      ADD_FAILURE() << "accepted; expected " << fragment;
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find("fit.json: " + fragment), std::string::npos) << error.what();
    }
  };
  CalibrationResult changed = fit;
  changed.information.setZero();
  refused(changed, "information_matrix is not positive definite");
  changed.information = -fit.information;
  refused(changed, "information_matrix is not positive definite");
  changed.information = fit.information.col(0) * fit.information.col(0).transpose() / fit.information(0, 0);
  refused(changed, "information_matrix is not positive definite (smallest eigenvalue");
  changed.information = fit.information;
  changed.information(0, 1) *= 1.5;
  refused(changed, "information_matrix is not symmetric");
  changed.information = fit.information;
  changed.information.row(1) *= 1e4;
  changed.information.col(1) *= 1e4;
  refused(changed, "information_matrix is not consistent with the standard errors");
  changed = fit;
  changed.standard_errors[0] = 0.0;
  refused(changed, "parameters.f_mm.standard_error 0 is not positive");
}

}  // namespace
}  // namespace starcal
