// The camera models beside the paper's radial one: Brown-Conrady as OpenCV defines it, and the
// mirror image (parity -1). Each is checked against OpenCV's own projection, the reference that
// downstream code loads the exported camera into.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "starcal/camera.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

// The he2016 camera with the decentering of a real lens: k1 = q1 f^2 = 0.987, p1 = 5e-4,
// p2 = -3e-4 (about 0.2 px at the corners).
CameraModel decenteredHe2016() {
  CameraModel camera{44.43, 0.15, 0.15, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
  camera.distortion_model = DistortionModel::kBrownConrady;
  camera.brown.k1 = 5e-4 * 44.43 * 44.43;
  camera.brown.p1 = 5e-4;
  camera.brown.p2 = -3e-4;
  return camera;
}

// The largest distance (px) between our pixels and cv::projectPoints of the same directions,
// through the exported camera, over 300 points spread over the detector.
double worstDifferenceFromOpenCvPx(const CameraModel& camera) {
  const OpenCvCamera exported = toOpenCv(camera);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> px(0.0, camera.width_px - 1.0);
  std::vector<cv::Point3d> directions;
  std::vector<Eigen::Vector2d> ours;
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector2d pixel(px(rng), px(rng));
    const Eigen::Vector3d b = openCvFromCameraRotation() * bearingFromPixel(camera, pixel);
    directions.emplace_back(b.x(), b.y(), b.z());
    ours.push_back(pixel);
  }
  std::vector<cv::Point2d> projected;
  cv::projectPoints(directions, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), exported.camera_matrix, exported.distortion, projected);
  double worst = 0.0;
  for (std::size_t i = 0; i < ours.size(); ++i) worst = std::max(worst, std::hypot(projected[i].x - ours[i].x(), projected[i].y - ours[i].y()));
  return worst;
}

TEST(CameraModels, BrownConradyWithDecenteringProjectsAsOpenCvDoes) {
  const CameraModel camera = decenteredHe2016();
  EXPECT_EQ(toOpenCv(camera).distortion.cols, 5);
  EXPECT_LT(worstDifferenceFromOpenCvPx(camera), 1e-6);
}

TEST(CameraModels, RationalAndThinPrismTermsExportTwelveCoefficientsThatOpenCvReproduces) {
  CameraModel camera = decenteredHe2016();
  camera.brown.k2 = 0.3;
  camera.brown.k4 = 0.05;
  camera.brown.s1 = 2e-4;
  camera.brown.s4 = -1e-4;
  const OpenCvCamera exported = toOpenCv(camera);
  ASSERT_EQ(exported.distortion.cols, 12);
  EXPECT_DOUBLE_EQ(exported.distortion.at<double>(0, 5), 0.05);   // k4
  EXPECT_DOUBLE_EQ(exported.distortion.at<double>(0, 11), -1e-4);  // s4
  EXPECT_LT(worstDifferenceFromOpenCvPx(camera), 1e-6);
  camera.brown.s1 = camera.brown.s4 = 0.0;
  EXPECT_EQ(toOpenCv(camera).distortion.cols, 8);
}

TEST(CameraModels, AMirrorImageIsTheImageFlippedAboutThePrincipalPointAndOpenCvHasANegativeFx) {
  CameraModel upright = decenteredHe2016();
  CameraModel mirrored = upright;
  mirrored.parity = -1;
  const Eigen::Vector2d principal = pixelFromMm(upright, {upright.cx_mm, upright.cy_mm});
  const Eigen::Vector3d bearing = Eigen::Vector3d(0.05, -0.08, 1.0).normalized();
  const Eigen::Vector2d a = *pixelFromBearing(upright, bearing), b = *pixelFromBearing(mirrored, bearing);
  EXPECT_NEAR(b.x() - principal.x(), -(a.x() - principal.x()), 1e-9);
  EXPECT_NEAR(b.y(), a.y(), 1e-9);
  EXPECT_LT(toOpenCv(mirrored).camera_matrix(0, 0), 0.0);
  EXPECT_LT(worstDifferenceFromOpenCvPx(mirrored), 1e-6);
  // The radial model mirrors the same way.
  CameraModel radial{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  radial.parity = -1;
  EXPECT_LT(worstDifferenceFromOpenCvPx(radial), 1e-6);
}

TEST(CameraModels, BrownConradyInverseRoundTripsBelowANanometreOverTheDetector) {
  CameraModel camera = decenteredHe2016();
  camera.brown.k2 = -0.2;
  camera.brown.s2 = 1e-4;
  for (int j = 0; j <= 20; ++j) {
    for (int i = 0; i <= 20; ++i) {
      const Eigen::Vector2d distorted = principalMmFromPixel(camera, {1023.0 * i / 20, 1023.0 * j / 20});
      const Eigen::Vector2d ideal = idealFromDistorted(camera, distorted);
      EXPECT_LT((distortedFromIdeal(camera, ideal) - distorted).norm(), 1e-9) << i << "," << j;
    }
  }
}

TEST(CameraModels, ARadialCameraInBrownConradyTermsProjectsTheSame) {
  CameraModel radial{44.43, 0.15, -0.1, 0.015, 1024, 1024, 5e-4, 2e-7, -1e-9};
  const CameraModel brown = withDistortionModel(radial, DistortionModel::kBrownConrady);
  EXPECT_NEAR(brown.brown.k1, 5e-4 * 44.43 * 44.43, 1e-12);
  for (const Eigen::Vector3d& b : {Eigen::Vector3d(0.1, 0.1, 1.0), Eigen::Vector3d(-0.17, 0.05, 1.0)}) {
    EXPECT_LT((*pixelFromBearing(radial, b.normalized()) - *pixelFromBearing(brown, b.normalized())).norm(), 1e-9);
  }
  const CameraModel back = withDistortionModel(brown, DistortionModel::kRadial);
  EXPECT_NEAR(back.q1, radial.q1, 1e-15);
  EXPECT_NEAR(back.q3, radial.q3, 1e-20);
}

TEST(CameraModels, AFoldingBrownConradyLensIsNotInvertibleOnTheDetector) {
  CameraModel camera = decenteredHe2016();
  EXPECT_TRUE(isDistortionInvertibleOnDetector(camera));
  camera.brown.k1 = -3.0;  // the radius turns back before the corner (r = 0.24 in normalised units)
  EXPECT_FALSE(isDistortionInvertibleOnDetector(camera));
}

TEST(CameraModels, TheCameraJsonCarriesTheModelAndTheParityAndReadsBackExactly) {
  CameraModel camera = decenteredHe2016();
  camera.brown.s3 = 1e-5;
  camera.parity = -1;
  const Json json = toJson(camera);
  EXPECT_EQ(json.at("distortion").at("model"), "brown_conrady");
  EXPECT_FALSE(json.contains("q1"));
  EXPECT_FALSE(json.at("distortion").contains("k4"));  // zero rational terms are not written
  EXPECT_EQ(json.at("parity"), -1);
  const CameraModel back = cameraFromJson(FieldReader(json, "camera.json"));
  EXPECT_EQ(back.distortion_model, DistortionModel::kBrownConrady);
  EXPECT_EQ(back.brown.p2, camera.brown.p2);
  EXPECT_EQ(back.brown.s3, camera.brown.s3);
  EXPECT_EQ(back.parity, -1);
  // The radial camera's JSON is what it always was.
  const Json radial = toJson(CameraModel{44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0});
  EXPECT_TRUE(radial.contains("q1"));
  EXPECT_FALSE(radial.contains("distortion"));
  EXPECT_FALSE(radial.contains("parity"));
}

// The one-line error a reader gets, naming the file and the field.
std::string cameraError(const Json& json) {
  try {
    cameraFromJson(FieldReader(json, "lens.json"));
  } catch (const InputError& error) {
    return error.what();
  }
  return "";
}

TEST(CameraModels, ACameraJsonThatSaysTheDistortionWronglyIsRefusedNamingTheField) {
  Json base = {{"focal_mm", 44.43}, {"pitch_mm", 0.015}, {"width_px", 1024}, {"height_px", 1024}};
  Json unknown = base;
  unknown["distortion"] = {{"model", "fisheye_kb"}};
  EXPECT_NE(cameraError(unknown).find("lens.json"), std::string::npos);
  EXPECT_NE(cameraError(unknown).find("'fisheye_kb' is not a distortion model"), std::string::npos);
  Json twice = base;
  twice["q1"] = 5e-4;
  twice["distortion"] = {{"model", "brown_conrady"}, {"k1", 0.98}};
  EXPECT_NE(cameraError(twice).find("given twice"), std::string::npos);
  Json wrong_term = base;
  wrong_term["distortion"] = {{"model", "brown_conrady"}, {"q1", 5e-4}};
  EXPECT_NE(cameraError(wrong_term).find("is not a term of the brown_conrady model"), std::string::npos);
  Json parity = base;
  parity["parity"] = 2;
  EXPECT_NE(cameraError(parity).find("must be 1 or -1"), std::string::npos);
}

}  // namespace
}  // namespace starcal
