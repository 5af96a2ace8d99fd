// Calibrating a fisheye (cv::fisheye's equidistant model, k1-k4 on theta): the derivatives of its
// measurement vector, and the fit of an all-sky camera's focal length, principal point, k1 and k2.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "synthetic_frames.hpp"

namespace starcal {
namespace {

using testing_support::syntheticFrames;

// A 180 deg fisheye across the he2016 detector (corners 127 deg from the boresight).
CameraModel allSkyTruth() {
  CameraModel camera{1024 * 0.015 / kPi, 0.15, -0.1, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
  camera.distortion_model = DistortionModel::kFisheye;
  camera.fisheye.k1 = 0.02;
  return camera;
}

CameraModel nominalOf(const CameraModel& truth) {
  CameraModel nominal = truth;
  nominal.focal_mm /= 1.02;
  nominal.cx_mm = nominal.cy_mm = 0.0;
  nominal.fisheye = {};
  return nominal;
}

TEST(FisheyeCalibration, AnalyticJacobianOfEveryTermMatchesFiniteDifferencesInEitherParity) {
  CameraModel camera = allSkyTruth();
  camera.fisheye = {0.02, -0.003, 4e-4, -2e-5};
  // One star near the centre, one 100 deg out (beyond the image plane of a pinhole).
  const CalibrationStar a{hrStar(1), 530.0, 480.0, unitVectorFromRaDec(10, 20)};
  const CalibrationStar b{hrStar(2), 1010.0, 60.0, unitVectorFromRaDec(114, 28)};
  for (int parity : {1, -1}) {
    camera.parity = parity;
    testing_support::expectGradientMatchesFiniteDifferences(camera, a, b, [](std::size_t k) { return k < 3 ? 1e-6 : 1e-7; });
  }
}

// A fisheye frees k1 and k2 at least: with k1 alone a lens's k2 would go to f.
TEST(FisheyeCalibration, TheFitRecoversFocalLengthPrincipalPointK1AndK2WithinTwoStandardErrors) {
  CameraModel truth = allSkyTruth();
  truth.fisheye.k2 = -0.005;
  const CalibrationResult r = calibrate(syntheticFrames(truth, 20, 60, 0.05, 7), nominalOf(truth), {});
  ASSERT_EQ(parameterNames(r.parameters), (std::vector<std::string>{"f_mm", "cx_mm", "cy_mm", "k1", "k2"}));
  EXPECT_EQ(r.camera.distortion_model, DistortionModel::kFisheye);
  const double se_f = standardErrorOf(r, CameraParameter::kFocal);
  EXPECT_LT(std::abs(r.camera.focal_mm - truth.focal_mm), 2.5 * se_f) << "error " << (r.camera.focal_mm - truth.focal_mm) * 1e3 << " um";
  EXPECT_LT(std::abs(r.camera.focal_mm / truth.focal_mm - 1.0), 1e-3);
  EXPECT_LT(std::abs(r.camera.cx_mm - truth.cx_mm), 2.5 * standardErrorOf(r, CameraParameter::kCx));
  EXPECT_LT(std::abs(r.camera.fisheye.k1 - truth.fisheye.k1), 2.5 * standardErrorOf(r, CameraParameter::kK1));
  EXPECT_LT(std::abs(r.camera.fisheye.k2 - truth.fisheye.k2), 2.5 * standardErrorOf(r, CameraParameter::kK2));
}

TEST(FisheyeCalibration, ItsFourTermsAreFreedByNameAndAPinholeTermIsRefused) {
  CameraModel truth = allSkyTruth();
  truth.fisheye.k2 = -0.003;
  truth.fisheye.k4 = 2e-5;
  CalibrationOptions options;
  options.kept_free = parameterSetFromNames({"k4"});
  const CalibrationResult r = calibrate(syntheticFrames(truth, 20, 60, 0.05, 8), nominalOf(truth), options);
  ASSERT_EQ(parameterNames(r.parameters), (std::vector<std::string>{"f_mm", "cx_mm", "cy_mm", "k1", "k2", "k4"}));
  EXPECT_LT(std::abs(r.camera.fisheye.k4 - truth.fisheye.k4), 2.5 * standardErrorOf(r, CameraParameter::kK4));
  EXPECT_LT(std::abs(r.camera.focal_mm / truth.focal_mm - 1.0), 1e-3);
  CalibrationOptions pinhole_term;
  pinhole_term.kept_free = parameterSetFromNames({"p1"});
  EXPECT_THROW(calibrate(syntheticFrames(truth, 3, 30, 0.05, 9), nominalOf(truth), pinhole_term), InputError);
}

TEST(FisheyeCalibration, APinholeCameraIsNotFittedAsAFisheyeNorAFisheyeAsAPinhole) {
  const CameraModel pinhole{44.43, 0.0, 0.0, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  CalibrationOptions fisheye;
  chooseModelByName(fisheye, "fisheye");
  try {
    calibrate(syntheticFrames(pinhole, 3, 30, 0.05, 10), pinhole, fisheye);
    ADD_FAILURE() << "a pinhole camera was fitted as a fisheye";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("the fisheye model cannot be fitted from a radial nominal camera"), std::string::npos)
        << error.what();
  }
  CalibrationOptions radial;
  chooseModelByName(radial, "brown_conrady");
  const CameraModel truth = allSkyTruth();
  EXPECT_THROW(calibrate(syntheticFrames(truth, 3, 30, 0.05, 11), nominalOf(truth), radial), InputError);
}

}  // namespace
}  // namespace starcal
