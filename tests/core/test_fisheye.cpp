// The equidistant fisheye, as cv::fisheye defines it: an all-sky or meteor camera's lens, whose
// field reaches 90 degrees from the boresight and beyond. Checked against OpenCV's own
// cv::fisheye::projectPoints, the reference that downstream code loads the exported camera into.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/camera.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

// The he2016 detector behind a fisheye of `field_deg` across its width, its principal point
// 10 px off the centre, with the four terms of a real lens.
CameraModel fisheye(double field_deg) {
  CameraModel camera{0.0, 0.15, -0.1, 0.015, 1024, 1024, 0.0, 0.0, 0.0};
  camera.focal_mm = camera.width_px * camera.pitch_mm / (field_deg * kDegToRad);
  camera.distortion_model = DistortionModel::kFisheye;
  camera.fisheye = {0.02, -0.003, 4e-4, -2e-5};
  return camera;
}

TEST(Fisheye, AStarAtThetaFromTheBoresightIsImagedAtFThetaDOnItsAzimuth) {
  const CameraModel camera = fisheye(180.0);
  for (double theta_deg : {1.0, 30.0, 60.0, 89.0, 90.0, 110.0, 125.0}) {
    const double theta = theta_deg * kDegToRad, azimuth = 0.7;
    // Boresight +z; the image point lies opposite the direction's transverse part (eq. 1's signs).
    const Eigen::Vector3d bearing(std::sin(theta) * std::cos(azimuth), std::sin(theta) * std::sin(azimuth), std::cos(theta));
    const auto pixel = pixelFromBearing(camera, bearing);
    ASSERT_TRUE(pixel) << theta_deg;
    const Fisheye& k = camera.fisheye;
    const double t = theta * theta;
    const double theta_d = theta * (1 + t * (k.k1 + t * (k.k2 + t * (k.k3 + t * k.k4))));
    const Eigen::Vector2d expected = pixelFromPrincipalMm(camera, -camera.focal_mm * theta_d * Eigen::Vector2d(std::cos(azimuth), std::sin(azimuth)));
    EXPECT_LT((*pixel - expected).norm(), 1e-9) << theta_deg;
    EXPECT_LT(std::acos(std::min(1.0, bearingFromPixel(camera, *pixel).dot(bearing))), 1e-12) << theta_deg;
  }
  EXPECT_FALSE(pixelFromBearing(camera, {0.0, 0.0, -1.0}));  // straight behind: no azimuth, no pixel
}

TEST(Fisheye, ItsFieldIsWidthOverFocalLengthAndItsCornersLieBeyondNinetyDegrees) {
  const CameraModel camera = fisheye(180.0);
  EXPECT_NEAR(fieldOfView(camera).width_deg, 180.0, 1e-9);
  EXPECT_GT(maxFieldAngleRad(camera) * kRadToDeg, 120.0);  // the corners of a square detector
  EXPECT_TRUE(isDistortionInvertibleOnDetector(camera));
}

// Within 90 degrees of the boresight (where cv::fisheye takes theta from X/Z), the exported K and
// k1-k4 reproduce starcal's pixels, in either parity.
TEST(Fisheye, OpenCvsFisheyeProjectionOfTheExportedCameraGivesTheSamePixels) {
  for (int parity : {1, -1}) {
    CameraModel camera = fisheye(180.0);
    camera.parity = parity;
    const OpenCvCamera exported = toOpenCv(camera);
    ASSERT_TRUE(exported.fisheye);
    ASSERT_EQ(exported.distortion.total(), 4u);
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> px(0.0, camera.width_px - 1.0);
    std::vector<cv::Point3d> directions;
    std::vector<Eigen::Vector2d> ours;
    while (ours.size() < 300) {
      const Eigen::Vector2d pixel(px(rng), px(rng));
      const Eigen::Vector3d b = openCvFromCameraRotation() * bearingFromPixel(camera, pixel);
      if (b.z() < std::cos(88.0 * kDegToRad)) continue;
      directions.emplace_back(b.x(), b.y(), b.z());
      ours.push_back(pixel);
    }
    std::vector<cv::Point2d> projected;
    cv::fisheye::projectPoints(directions, projected, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), exported.camera_matrix, exported.distortion);
    double worst = 0.0;
    for (std::size_t i = 0; i < ours.size(); ++i) worst = std::max(worst, std::hypot(projected[i].x - ours[i].x(), projected[i].y - ours[i].y()));
    EXPECT_LT(worst, 1e-6) << "parity " << parity;
  }
}

TEST(Fisheye, TheCameraJsonCarriesItsFourTermsAndReadsBackExactly) {
  const CameraModel camera = fisheye(120.0);
  const Json json = toJson(camera);
  EXPECT_EQ(json.at("distortion").at("model"), "fisheye");
  EXPECT_EQ(json.at("distortion").at("k4"), camera.fisheye.k4);
  EXPECT_FALSE(json.at("distortion").contains("p1"));
  const CameraModel back = cameraFromJson(FieldReader(json, "camera.json"));
  EXPECT_EQ(back.distortion_model, DistortionModel::kFisheye);
  EXPECT_EQ(back.fisheye.k1, camera.fisheye.k1);
  EXPECT_EQ(back.fisheye.k4, camera.fisheye.k4);
  EXPECT_EQ(parameterValue(back, CameraParameter::kK2), camera.fisheye.k2);  // its k1-k4 by their names
}

TEST(Fisheye, APinholeLensAndAFisheyeAreNotConvertedIntoEachOther) {
  CameraModel pinhole{44.43, 0.0, 0.0, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
  EXPECT_THROW(withDistortionModel(pinhole, DistortionModel::kFisheye), InputError);
  EXPECT_THROW(withDistortionModel(fisheye(120.0), DistortionModel::kBrownConrady), InputError);
  Json lens = toJson(fisheye(120.0));
  lens["distortion"]["p1"] = 1e-4;
  try {
    cameraFromJson(FieldReader(lens, "lens.json"));
    ADD_FAILURE() << "a fisheye with p1 was read";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("is not a term of the fisheye model"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace starcal
