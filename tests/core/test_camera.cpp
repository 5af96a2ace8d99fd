#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <cmath>
#include <numbers>
#include <random>

#include "starcal/camera.hpp"

namespace starcal {
namespace {

CameraModel he2016TrueCamera() {
  return {44.43, 0.15, 0.15, 0.015, 1024, 1024, 5e-4, 0.0, 0.0};
}

TEST(Camera, PixelCentreOfTopLeftPixelIsZeroAndDetectorCentreIsZeroMm) {
  const CameraModel camera = he2016TrueCamera();
  const Eigen::Vector2d centre = mmFromPixel(camera, {511.5, 511.5});
  EXPECT_NEAR(centre.norm(), 0.0, 1e-12);
  const Eigen::Vector2d top_left = mmFromPixel(camera, {0.0, 0.0});
  EXPECT_NEAR(top_left.x(), -511.5 * 0.015, 1e-12);
  EXPECT_NEAR(top_left.y(), -511.5 * 0.015, 1e-12);
}

TEST(Camera, DistortionFollowsPaperEquations7And8) {
  const CameraModel camera = he2016TrueCamera();
  const Eigen::Vector2d ideal(3.0, -4.0);  // r = 5 mm
  const Eigen::Vector2d distorted = distortedFromIdeal(camera, ideal);
  EXPECT_NEAR(distorted.x(), 3.0 + 5e-4 * 3.0 * 25.0, 1e-12);
  EXPECT_NEAR(distorted.y(), -4.0 - 5e-4 * 4.0 * 25.0, 1e-12);
}

// The ideal radius r whose distorted radius r (1 + q1 r^2) is r_d, by bisection: independent of
// the camera code's own inverse.
double idealRadiusByBisection(double distorted_mm, double q1) {
  double low = 0.0, high = distorted_mm;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (low + high);
    (mid * (1.0 + q1 * mid * mid) < distorted_mm ? low : high) = mid;
  }
  return 0.5 * (low + high);
}

TEST(Camera, He2016DistortionIs14PxAtEdgeMidpointsAnd37PxInCornersOfTheDetector) {
  CameraModel camera = he2016TrueCamera();
  camera.cx_mm = camera.cy_mm = 0.0;
  struct Place {
    Eigen::Vector2d pixel;
    double expected_px;  // rounded, from the bisection below
  };
  // Edge midpoint: distorted radius 7.68 mm; corner: 7.68 sqrt(2) mm (pixel edges, not centres).
  for (const auto& [pixel, expected_px] : {Place{{-0.5, 511.5}, 13.90}, Place{{-0.5, -0.5}, 36.6}}) {
    const Eigen::Vector2d distorted = mmFromPixel(camera, pixel);
    const double ideal_r = idealRadiusByBisection(distorted.norm(), camera.q1);
    const double displacement_px = (distorted.norm() - ideal_r) / camera.pitch_mm;
    EXPECT_NEAR((distorted - idealFromDistorted(camera, distorted)).norm() / camera.pitch_mm, displacement_px, 1e-6);
    EXPECT_NEAR(displacement_px, expected_px, 0.05);
  }
}

TEST(Camera, IdealDistortedRoundTripBelowMicroPixelEverywhereOnDetector) {
  for (double q1 : {5e-4, -3e-4, 1e-5}) {
    CameraModel camera = he2016TrueCamera();
    camera.q1 = q1;
    double worst_px = 0.0;
    for (double y = -0.5; y <= 1023.5; y += 31.0) {
      for (double x = -0.5; x <= 1023.5; x += 31.0) {
        for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(x, y), Eigen::Vector2d(-0.5, 1023.5),
                                            Eigen::Vector2d(1023.5, -0.5), Eigen::Vector2d(1023.5, 1023.5)}) {
          const Eigen::Vector2d distorted = mmFromPixel(camera, pixel) - Eigen::Vector2d(camera.cx_mm, camera.cy_mm);
          const Eigen::Vector2d back = distortedFromIdeal(camera, idealFromDistorted(camera, distorted));
          worst_px = std::max(worst_px, (back - distorted).norm() / camera.pitch_mm);
        }
      }
    }
    EXPECT_LT(worst_px, 1e-6) << "q1 = " << q1;
  }
}

// Many points inverted together give each point's own inversion, to the bit: the centre, the
// corners, odd counts, and all three distortion terms.
TEST(Camera, InvertingManyPointsAtOnceEqualsOneAtATime) {
  CameraModel camera{43.56, 0.1, -0.05, 0.015, 1024, 1024, 5e-4, -2e-6, 3e-8};
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> mm(-11.0, 11.0);
  std::vector<Eigen::Vector2d> distorted = {{0.0, 0.0}, {10.9, 10.9}, {-10.9, 0.0}};
  for (int k = 0; k < 98; ++k) distorted.emplace_back(mm(rng), mm(rng));
  std::vector<Eigen::Vector2d> together(distorted.size());
  idealFromDistorted(camera, distorted.data(), together.data(), distorted.size());
  for (std::size_t k = 0; k < distorted.size(); ++k) {
    const Eigen::Vector2d alone = idealFromDistorted(camera, distorted[k]);
    EXPECT_EQ(together[k].x(), alone.x()) << k;
    EXPECT_EQ(together[k].y(), alone.y()) << k;
    EXPECT_LT((distortedFromIdeal(camera, alone) - distorted[k]).norm(), 1e-12) << k;
  }
}

TEST(Camera, BearingRoundTripAndEquation1) {
  const CameraModel camera = he2016TrueCamera();
  const Eigen::Vector2d ideal(2.0, -1.0);
  const Eigen::Vector3d w = bearingFromIdeal(camera, ideal);
  const Eigen::Vector3d expected = Eigen::Vector3d(-2.0, 1.0, camera.focal_mm).normalized();
  EXPECT_NEAR((w - expected).norm(), 0.0, 1e-15);
  EXPECT_NEAR((*idealFromBearing(camera, w) - ideal).norm(), 0.0, 1e-12);
  EXPECT_FALSE(idealFromBearing(camera, Eigen::Vector3d(0, 0, -1)).has_value());
  const Eigen::Vector2d pixel(100.25, 900.75);
  EXPECT_NEAR((*pixelFromBearing(camera, bearingFromPixel(camera, pixel)) - pixel).norm(), 0.0, 1e-9);
}

TEST(Camera, BoresightImagesAtPrincipalPoint) {
  const CameraModel camera = he2016TrueCamera();
  const Eigen::Vector2d pixel = *pixelFromBearing(camera, Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(pixel.x(), 511.5 + 10.0, 1e-9);
  EXPECT_NEAR(pixel.y(), 511.5 + 10.0, 1e-9);
}

TEST(Camera, MatchesOpenCvProjectPointsAndUndistortPoints) {
  CameraModel camera = he2016TrueCamera();
  camera.q2 = 2e-6;
  camera.q3 = -1e-8;
  const OpenCvCamera cv_camera = toOpenCv(camera);
  EXPECT_NEAR(cv_camera.distortion.at<double>(0), 5e-4 * 44.43 * 44.43, 1e-12);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> px(0.0, 1023.0);
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> ours;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d pixel(px(rng), px(rng));
    const Eigen::Vector3d opencv_bearing = openCvFromCameraRotation() * bearingFromPixel(camera, pixel);
    object_points.emplace_back(opencv_bearing.x(), opencv_bearing.y(), opencv_bearing.z());
    ours.emplace_back(pixel.x(), pixel.y());
  }
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv_camera.camera_matrix,
                    cv_camera.distortion, projected);
  std::vector<cv::Point2d> undistorted;
  cv::undistortPoints(ours, undistorted, cv_camera.camera_matrix, cv_camera.distortion, cv::noArray(),
                      cv::noArray(), cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  for (int i = 0; i < 200; ++i) {
    EXPECT_NEAR(projected[i].x, ours[i].x, 1e-6);
    EXPECT_NEAR(projected[i].y, ours[i].y, 1e-6);
    // OpenCV's normalised undistorted coordinates equal our ideal position / f (in its frame).
    const Eigen::Vector3d b = openCvFromCameraRotation() * bearingFromPixel(camera, {ours[i].x, ours[i].y});
    EXPECT_NEAR(undistorted[i].x, b.x() / b.z(), 1e-7);
    EXPECT_NEAR(undistorted[i].y, b.y() / b.z(), 1e-7);
  }
}

TEST(Camera, FieldAngleOfHe2016IsAboutFourteenDegreesToTheCorner) {
  CameraModel nominal{43.56, 0, 0, 0.015, 1024, 1024, 0, 0, 0};
  // The corner of the detector's last pixel: 512 px of 15 um from the centre along both axes.
  const double corner_mm = std::hypot(512 * 0.015, 512 * 0.015);
  EXPECT_NEAR(maxFieldAngleRad(nominal), std::atan(corner_mm / 43.56), 1e-9);
  EXPECT_NEAR(maxFieldAngleRad(nominal) * 180 / std::numbers::pi, 14.0, 0.01);
}

TEST(Camera, StrongBarrelDistortionIsNotInvertibleOnDetector) {
  CameraModel camera = he2016TrueCamera();
  EXPECT_TRUE(isDistortionInvertibleOnDetector(camera));
  camera.q1 = -5e-3;  // slope 1 + 3 q1 r^2 turns negative before the corners (r = 10.9 mm)
  EXPECT_FALSE(isDistortionInvertibleOnDetector(camera));
}

}  // namespace
}  // namespace starcal
