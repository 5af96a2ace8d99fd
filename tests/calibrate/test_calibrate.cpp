#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core/persistence.hpp>
#include <random>
#include <Eigen/Geometry>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "starcal/robust.hpp"
#include "synthetic_frames.hpp"

namespace starcal {
namespace {

using testing_support::syntheticFrames;

const CameraModel kNominal{43.56, 0.0, 0.0, 0.015, 1024, 1024, 0.0, 0.0, 0.0};

// The calibration options' rules, in the library, in the words of the options' names: every
// door (calibrate, run, merge, Python) is refused so before a fit.
TEST(Calibrate, OptionsOutsideTheirRulesAreRefusedNamingTheOption) {
  const auto refusal = [](void (*change)(CalibrationOptions&)) {
    CalibrationOptions options;
    change(options);
    try {
      validate(options);
    } catch (const std::exception& error) {
      return std::string(error.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(refusal([](CalibrationOptions&) {}), "accepted");
  EXPECT_EQ(refusal([](CalibrationOptions& o) { o.distortion_terms = kMostDistortionTerms + 1; }), "distortion_terms: must be 1, 2 or 3");
  EXPECT_EQ(refusal([](CalibrationOptions& o) { o.distortion_terms = 0; }), "distortion_terms: must be 1, 2 or 3");
  EXPECT_EQ(refusal([](CalibrationOptions& o) { o.epsilon_mm = -1.0; }), "epsilon_mm: must be a positive number (mm)");
  EXPECT_EQ(refusal([](CalibrationOptions& o) { o.gamma_deg = NAN; }), "gamma_deg: must be a positive number (deg)");
  EXPECT_EQ(refusal([](CalibrationOptions& o) { o.held.add(CameraParameter::kFocal); }),
            "hold: f cannot be held or freed: it is always fitted");
  EXPECT_EQ(refusal([](CalibrationOptions& o) {
              o.held.add(CameraParameter::kCx);
              o.kept_free.add(CameraParameter::kCx);
            }),
            "hold and free name the same parameter");
}

TEST(Calibrate, BetaMaxOfThePaperIsTwoDegrees) {
  EXPECT_NEAR(betaMaxRad(5e-4, 43.56, 0.05) * 180.0 / kPi, 1.99, 0.01);
}

TEST(Calibrate, PaperModelRecoversFocalAndPrincipalPointExactlyWithoutDistortion) {
  const CameraModel truth{44.43, 0.15, -0.12, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
  CalibrationOptions options;
  options.model = CalibrationModel::kPaper;
  const CalibrationResult r = calibrate(syntheticFrames(truth, 20, 15, 0.0, 1), kNominal, options);
  EXPECT_NEAR(r.camera.focal_mm, 44.43, 1e-8);
  EXPECT_NEAR(r.camera.cx_mm, 0.15, 1e-8);
  EXPECT_NEAR(r.camera.cy_mm, -0.12, 1e-8);
  EXPECT_LT(r.rms_after_arcsec, 1e-4);
}

// "Held" means kept at the nominal camera's value, for a distortion term as for the principal
// point: a user's nominal q1 survives --hold q1 (and the focal length is fitted through it).
TEST(Calibrate, AHeldDistortionTermKeepsTheNominalValueAndTheFitUsesIt) {
  const CameraModel truth{44.43, 0.0, 0.0, 0.015, 1024, 1024, 1e-4, 0.0, 0.0};
  CameraModel nominal = kNominal;
  nominal.q1 = 1e-4;
  CalibrationOptions options;
  options.held.add(CameraParameter::kQ1);
  const CalibrationResult r = calibrate(syntheticFrames(truth, 20, 15, 0.0, 3), nominal, options);
  EXPECT_EQ(r.camera.q1, 1e-4);
  EXPECT_EQ(std::count(r.parameters.begin(), r.parameters.end(), CameraParameter::kQ1), 0);
  EXPECT_NEAR(r.camera.focal_mm, 44.43, 1e-7);  // exact only because the held q1 is the true one
  // The paper's model has no distortion term: its q is 0 whatever the nominal camera says.
  options.model = CalibrationModel::kPaper;
  EXPECT_EQ(calibrate(syntheticFrames(truth, 20, 15, 0.0, 3), nominal, options).camera.q1, 0.0);
}

TEST(Calibrate, JointModelRecoversAllFourWithDistortion) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  const CalibrationResult r = calibrate(syntheticFrames(truth, 20, 15, 0.0, 2), kNominal, {});
  EXPECT_NEAR(r.camera.focal_mm, 44.43, 1e-7);
  EXPECT_NEAR(r.camera.cx_mm, 0.15, 1e-7);
  EXPECT_NEAR(r.camera.cy_mm, 0.15, 1e-7);
  EXPECT_NEAR(r.camera.q1, 5e-4, 1e-10);
  // The paper's model on the same data is pulled by the distortion it ignores.
  CalibrationOptions paper;
  paper.model = CalibrationModel::kPaper;
  const CalibrationResult p = calibrate(syntheticFrames(truth, 20, 15, 0.0, 2), kNominal, paper);
  EXPECT_GT(std::abs(p.camera.focal_mm - 44.43), 0.1);
}

TEST(Calibrate, JointModelWithCentroidNoiseReachesSubMicronFocalAccuracy) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  const CalibrationResult r = calibrate(syntheticFrames(truth, 100, 40, 0.05, 3), kNominal, {});
  // Sub-micron, and known to be: a standard error of at most 0.3 um.
  EXPECT_NEAR(r.camera.focal_mm, 44.43, 1e-3) << "error " << (r.camera.focal_mm - 44.43) * 1e3 << " um";
  EXPECT_LT(r.standard_errors[0], 0.3e-3);
  EXPECT_NEAR(r.camera.q1, 5e-4, 2.5e-6);
  // The reported error is consistent with the actual error (within 5 sigma).
  EXPECT_LT(std::abs(r.camera.focal_mm - 44.43), 5.0 * r.standard_errors[0]);
}

// Pairs that share a star are correlated: the reported standard errors must still match the
// spread of the estimates over independent noise (formal ones would be 2-3x too small here).
TEST(Calibrate, StandardErrorsMatchTheSpreadOverRepeatedCentroidNoise) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  constexpr int kRepetitions = 40;
  std::vector<double> focal, q1;
  double focal_se = 0.0, q1_se = 0.0;
  for (int k = 0; k < kRepetitions; ++k) {
    const CalibrationResult r = calibrate(syntheticFrames(truth, 6, 20, 0.1, 100 + k), kNominal, {});
    focal.push_back(r.camera.focal_mm);
    q1.push_back(r.camera.q1);
    focal_se += r.standard_errors[0] / kRepetitions;
    q1_se += r.standard_errors[3] / kRepetitions;
  }
  auto spread = [](const std::vector<double>& v) {
    double mean = 0.0, square = 0.0;
    for (double x : v) mean += x / v.size();
    for (double x : v) square += (x - mean) * (x - mean) / (v.size() - 1.0);
    return std::sqrt(square);
  };
  // 40 repetitions estimate a spread to about 11 %: allow 0.7-1.4.
  EXPECT_GT(spread(focal) / focal_se, 0.7);
  EXPECT_LT(spread(focal) / focal_se, 1.4);
  EXPECT_GT(spread(q1) / q1_se, 0.7);
  EXPECT_LT(spread(q1) / q1_se, 1.4);
}

TEST(Calibrate, QualityIsWeakForADozenStarsAndGoodForManyFrames) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  const CalibrationQuality few = assessCalibration(calibrate(syntheticFrames(truth, 1, 12, 0.1, 7), kNominal, {}));
  EXPECT_TRUE(few.weak);
  EXPECT_NE(std::find(few.warnings.begin(), few.warnings.end(), "only 12 stars"), few.warnings.end());
  CalibrationOptions fixed_point;
  fixed_point.held = kPrincipalPoint;
  const CalibrationQuality many = assessCalibration(calibrate(syntheticFrames(truth, 50, 40, 0.05, 8), kNominal, fixed_point));
  EXPECT_FALSE(many.weak);
  EXPECT_EQ(many.held, (std::vector<std::string>{"cx_mm", "cy_mm"}));
}

TEST(Calibrate, AnalyticJacobianMatchesFiniteDifferences) {
  const CameraModel camera{44.0, 0.1, -0.2, 0.015, 1024, 1024, 4e-4, 2e-6, -1e-8};
  const CalibrationStar a{hrStar(1), 100.0, 900.0, unitVectorFromRaDec(10, 20)};
  const CalibrationStar b{hrStar(2), 800.0, 300.0, unitVectorFromRaDec(14, 28)};
  const PairResidual analytic = pairResidual(camera, a, b);
  const double steps[6] = {1e-5, 1e-6, 1e-6, 1e-9, 1e-11, 1e-13};
  for (int p = 0; p < 6; ++p) {
    CameraModel plus = camera, minus = camera;
    double* fields_plus[6] = {&plus.focal_mm, &plus.cx_mm, &plus.cy_mm, &plus.q1, &plus.q2, &plus.q3};
    double* fields_minus[6] = {&minus.focal_mm, &minus.cx_mm, &minus.cy_mm, &minus.q1, &minus.q2, &minus.q3};
    *fields_plus[p] += steps[p];
    *fields_minus[p] -= steps[p];
    const double numeric = (pairResidual(plus, a, b).residual - pairResidual(minus, a, b).residual) / (2 * steps[p]);
    EXPECT_NEAR(analytic.gradient[p], numeric, 1e-6 * std::max(1.0, std::abs(numeric))) << "parameter " << p;
  }
}

// The normal equations the solver builds (J^T r over every pair of every frame) against finite
// differences of the solver's own residuals: the gradient of (1/2) sum r^2.
TEST(Calibrate, SolversNormalEquationsMatchFiniteDifferencesOfItsOwnResiduals) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  const auto frames = syntheticFrames(truth, 3, 12, 0.3, 11);
  const CameraModel camera{44.0, 0.1, -0.2, 0.015, 1024, 1024, 4e-4, 2e-6, -1e-8};
  const PairLinearisation at = lineariseAllPairs(frames, camera);
  ASSERT_EQ(at.residuals.size(), 3u * 66u);
  auto half_sum_of_squares = [&](const CameraModel& c) {
    double sum = 0.0;
    for (double r : lineariseAllPairs(frames, c).residuals) sum += 0.5 * r * r;
    return sum;
  };
  const double steps[6] = {1e-5, 1e-6, 1e-6, 1e-9, 1e-11, 1e-13};
  for (int p = 0; p < 6; ++p) {
    CameraModel plus = camera, minus = camera;
    double* fields_plus[6] = {&plus.focal_mm, &plus.cx_mm, &plus.cy_mm, &plus.q1, &plus.q2, &plus.q3};
    double* fields_minus[6] = {&minus.focal_mm, &minus.cx_mm, &minus.cy_mm, &minus.q1, &minus.q2, &minus.q3};
    *fields_plus[p] += steps[p];
    *fields_minus[p] -= steps[p];
    const double numeric = (half_sum_of_squares(plus) - half_sum_of_squares(minus)) / (2 * steps[p]);
    EXPECT_NEAR(at.gradient_rhs[p], numeric, 1e-5 * std::max(std::abs(numeric), 1e-12)) << "parameter " << p;
  }
  // J^T J is symmetric and positive semi-definite.
  EXPECT_LT((at.normal - at.normal.transpose()).norm(), 1e-12 * at.normal.norm());
}

// The solver sums the normal equations per star (O(n) for n(n-1)/2 pairs) and takes the pairs
// that Huber down-weights out one by one: it must equal the plain sum over pairs.
TEST(Calibrate, PerStarNormalEquationsEqualTheSumOverPairsWithHuberWeights) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  auto frames = syntheticFrames(truth, 4, 30, 0.3, 12);
  frames[1].stars[3].x_px += 40.0;  // a bad match: its pairs are far beyond the Huber threshold
  const CameraModel camera{44.0, 0.1, -0.2, 0.015, 1024, 1024, 4e-4, 2e-6, -1e-8};
  // The solver's own robust scale, kMadToSigma median |r|: some pairs beyond 3 of it are down-weighted.
  std::vector<double> absolute;
  for (double r : lineariseAllPairs(frames, camera).residuals) absolute.push_back(std::abs(r));
  std::nth_element(absolute.begin(), absolute.begin() + absolute.size() / 2, absolute.end());
  const double robust_scale = kMadToSigma * absolute[absolute.size() / 2];
  const PairLinearisation at = lineariseAllPairs(frames, camera, robust_scale);
  Eigen::MatrixXd normal = Eigen::MatrixXd::Zero(6, 6);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(6);
  int down_weighted = 0;
  for (const auto& frame : frames) {
    for (std::size_t i = 0; i < frame.stars.size(); ++i) {
      for (std::size_t j = i + 1; j < frame.stars.size(); ++j) {
        const PairResidual pair = pairResidual(camera, frame.stars[i], frame.stars[j]);
        const double limit = 3.0 * robust_scale;  // Huber: full weight within 3 robust sigmas
        const double weight = std::abs(pair.residual) > limit ? limit / std::abs(pair.residual) : 1.0;
        down_weighted += weight < 1.0;
        normal += weight * pair.gradient * pair.gradient.transpose();
        rhs += weight * pair.residual * pair.gradient;
      }
    }
  }
  ASSERT_GT(down_weighted, 10);           // some pairs down-weighted
  ASSERT_LT(down_weighted, 4 * 435 / 2);  // and most at full weight
  EXPECT_LT((at.normal - normal).norm(), 1e-11 * normal.norm());
  EXPECT_LT((at.gradient_rhs - rhs).norm(), 1e-11 * rhs.norm());
}

// With a handful of central stars the sandwich's middle matrix, a difference, can lose positive
// definiteness: the covariance is repaired, the correlations stay within [-1, 1], and the
// quality says that its standard errors are rough.
// Keeping every pair's value (for medians without further passes) is only a matter of memory:
// without it the fit, its standard errors and the outliers it names are the same to the bit.
TEST(Calibrate, KeepingPairValuesOrNotGivesTheSameResultToTheBit) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  std::vector<CalibrationFrame> frames = syntheticFrames(truth, 12, 30, 0.05, 11);
  for (int f = 0; f < 12; f += 3) frames[f].stars[4].x_px += 25.0;  // four wrong matches
  CalibrationOptions none_kept;
  none_kept.pair_values_kept_at_most = 0;
  const CalibrationResult kept = calibrate(frames, kNominal, {});
  const CalibrationResult passes = calibrate(frames, kNominal, none_kept);
  EXPECT_EQ(kept.iterations, passes.iterations);
  for (Eigen::Index a = 0; a < kept.values.size(); ++a) {
    EXPECT_EQ(kept.values[a], passes.values[a]) << parameterName(kept.parameters[a]);
    EXPECT_EQ(kept.standard_errors[a], passes.standard_errors[a]) << parameterName(kept.parameters[a]);
  }
  EXPECT_EQ(kept.rms_after_arcsec, passes.rms_after_arcsec);
  ASSERT_EQ(kept.outliers.size(), passes.outliers.size());
  EXPECT_GE(kept.outliers.size(), 4u);
  for (std::size_t k = 0; k < kept.outliers.size(); ++k) {
    EXPECT_EQ(kept.outliers[k].frame, passes.outliers[k].frame);
    EXPECT_EQ(kept.outliers[k].catalog_id, passes.outliers[k].catalog_id);
    EXPECT_EQ(kept.outliers[k].median_residual_arcsec, passes.outliers[k].median_residual_arcsec);
  }
  for (int f = 0; f < 12; f += 3) {
    const std::string name = "synthetic" + std::to_string(f);
    EXPECT_TRUE(std::any_of(kept.outliers.begin(), kept.outliers.end(),
                            [&](const auto& o) { return o.frame == name && o.catalog_id == hrStar(5); }))
        << name;
  }
}

// A pair's angle error (measured minus catalog separation) is exact, whether it is a fraction of
// an arcsecond or several degrees (the series and atan2 ranges of its evaluation).
TEST(Calibrate, PairAngleErrorsAreExactFromArcsecondsToDegrees) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> pixel(5.0, 1018.0), unit(-1.0, 1.0);
  std::vector<CalibrationFrame> frames(1);
  for (int s = 0; s < 60; ++s) {
    const double x = pixel(rng), y = pixel(rng);
    // The catalog direction is the measured one turned by up to ~10 degrees, more for later stars.
    const double turn = 1e-6 * std::pow(10.0, 5.3 * s / 59.0) * unit(rng);
    const Eigen::Vector3d axis = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)).normalized();
    const Eigen::Vector3d reference = Eigen::AngleAxisd(turn, axis) * bearingFromPixel(kNominal, {x, y});
    frames[0].stars.push_back({hrStar(s + 1), x, y, reference});
  }
  const auto errors = pairAngleErrors(frames, kNominal);
  auto angle = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    const long double cross = a.cross(b).norm(), dot = a.dot(b);
    return std::atan2(cross, dot);
  };
  std::size_t k = 0, large = 0;
  const auto& stars = frames[0].stars;
  for (std::size_t i = 0; i < stars.size(); ++i) {
    for (std::size_t j = i + 1; j < stars.size(); ++j, ++k) {
      const Eigen::Vector3d wi = bearingFromPixel(kNominal, {stars[i].x_px, stars[i].y_px});
      const Eigen::Vector3d wj = bearingFromPixel(kNominal, {stars[j].x_px, stars[j].y_px});
      const long double expected = (angle(wi, wj) - angle(stars[i].reference, stars[j].reference)) * 180.0L / kPi * 3600.0L;
      const double tolerance = 1e-9 + 1e-12 * std::abs(static_cast<double>(expected));
      EXPECT_NEAR(errors[k].error_arcsec, static_cast<double>(expected), tolerance) << "pair " << i << ", " << j;
      large += std::abs(errors[k].error_arcsec) > 0.1 * 206264.8;
    }
  }
  EXPECT_GT(large, 0u);  // some pairs beyond the series' range, evaluated by atan2
}

TEST(Calibrate, AnIndefiniteSandwichIsRepairedAndFlagged) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  int flagged = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    auto frames = syntheticFrames(truth, 4, 40, 0.1, seed);
    CalibrationOptions options;
    options.model = CalibrationModel::kPaper;
    options.selection = StarSelection::kCase1;
    CalibrationResult result;
    try {
      result = calibrate(frames, kNominal, options);
    } catch (const NoSolutionError&) {
      continue;
    }
    EXPECT_LE(result.correlations.cwiseAbs().maxCoeff(), 1.0 + 1e-12) << "seed " << seed;
    EXPECT_TRUE(result.standard_errors.allFinite()) << "seed " << seed;
    if (result.covariance_negative_eigenvalues == 0) continue;
    ++flagged;
    const CalibrationQuality quality = assessCalibration(result);
    EXPECT_TRUE(quality.weak);
    EXPECT_TRUE(std::any_of(quality.warnings.begin(), quality.warnings.end(),
                            [](const std::string& w) { return w.find("negative eigenvalue") != std::string::npos; }));
  }
  EXPECT_GT(flagged, 0) << "no seed exercised the repair";
}

TEST(Calibrate, DegenerateInputsGiveAClearErrorNotAWrongAnswer) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  // One pair.
  auto one_pair = syntheticFrames(truth, 1, 2, 0.0, 4);
  EXPECT_THROW(calibrate(one_pair, kNominal, {}), NoSolutionError);
  // The same two stars seen in 100 frames.
  std::vector<CalibrationFrame> repeated(100, one_pair[0]);
  try {
    calibrate(repeated, kNominal, {});
    FAIL();
  } catch (const NoSolutionError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate"), std::string::npos) << e.what();
  }
  // Collinear stars through the centre: their radii fix f and q1 poorly together with cx, cy.
  auto collinear = syntheticFrames(truth, 30, 10, 0.0, 5);
  for (auto& frame : collinear) {
    for (auto& star : frame.stars) star.y_px = 511.5;
  }
  EXPECT_THROW(calibrate(collinear, kNominal, {}), NoSolutionError);
  // All stars at one point.
  auto one_point = syntheticFrames(truth, 30, 10, 0.0, 6);
  for (auto& frame : one_point) {
    for (auto& star : frame.stars) {
      star.x_px = 300.0;
      star.y_px = 400.0;
    }
  }
  EXPECT_THROW(calibrate(one_point, kNominal, {}), NoSolutionError);
}

TEST(Calibrate, SelectionCasesFollowTheIncidenceAngle) {
  const CameraModel truth{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  const auto frames = syntheticFrames(truth, 200, 30, 0.0, 7);
  CalibrationOptions options;
  options.model = CalibrationModel::kPaper;
  options.selection = StarSelection::kCase1;
  const CalibrationResult inner = calibrate(frames, kNominal, options);
  options.selection = StarSelection::kCase3;
  const CalibrationResult outer = calibrate(frames, kNominal, options);
  EXPECT_LT(inner.stars, outer.stars);
  EXPECT_LT(std::abs(inner.camera.focal_mm - 44.43), std::abs(outer.camera.focal_mm - 44.43));
}

TEST(Calibrate, OpenCvYamlIsReadBackByFileStorage) {
  const CameraModel camera{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  const std::string path = (std::filesystem::temp_directory_path() / "starcal_camera.yaml").string();
  writeOpenCvYaml(path, camera);
  cv::FileStorage storage(path, cv::FileStorage::READ);
  ASSERT_TRUE(storage.isOpened());
  cv::Mat k, d;
  storage["camera_matrix"] >> k;
  storage["distortion_coefficients"] >> d;
  EXPECT_NEAR(k.at<double>(0, 0), 44.43 / 0.015, 1e-9);
  EXPECT_NEAR(k.at<double>(0, 2), 511.5 + 10.0, 1e-9);
  EXPECT_NEAR(d.at<double>(0), 5e-4 * 44.43 * 44.43, 1e-12);
  EXPECT_EQ(static_cast<int>(storage["image_width"]), 1024);
  storage.release();
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace starcal

#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

TEST(Calibrate, EndToEndSeededRunMeetsTheJointModelAccuracy) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const PatternDatabase database = PatternDatabase::build(catalog, {});
  const DetectOptions detect = detectOptionsFor(sensor);
  std::mt19937_64 rng(21);
  std::vector<Identification> ids;
  for (int i = 0; i < 40; ++i) {
    const RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), 500 + i);
    ids.push_back(identifyStars(detectSpots(imageFromFrame(frame), detect), sensor.nominal, catalog, database));
  }
  const CalibrationResult r = calibrate(calibrationFrames(ids, catalog), sensor.nominal, {});
  EXPECT_NEAR(r.camera.focal_mm, sensor.truth.focal_mm, 1e-3);  // 1 um
  EXPECT_NEAR(r.camera.cx_mm, sensor.truth.cx_mm, 2e-3);
  EXPECT_NEAR(r.camera.cy_mm, sensor.truth.cy_mm, 2e-3);
  EXPECT_NEAR(r.camera.q1, sensor.truth.q1, 0.005 * sensor.truth.q1);
  EXPECT_LT(r.rms_after_arcsec, 1.5 * pairAngleRmsArcsec(calibrationFrames(ids, catalog), sensor.truth));
}

}  // namespace
}  // namespace starcal
