// The TAN-SIP header of a solved frame, read by WCSLIB (the reference implementation of FITS
// WCS that astropy and DS9 use), maps every pixel where starcal's own camera model does.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

extern "C" {
#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>
}

#include "starcal/wcs.hpp"

namespace starcal {
namespace {

// Worst disagreement over the detector (grid with the edges and corners), in pixels' angle.
double worstDisagreementPx(const CameraModel& camera, const Attitude& attitude) {
  std::string header = tanSipHeader(camera, attitude);
  int rejected = 0, count = 0;
  wcsprm* wcs = nullptr;
  const int records = static_cast<int>(header.size() / 80);
  EXPECT_EQ(wcspih(header.data(), records, WCSHDR_all, 0, &rejected, &count, &wcs), 0);
  EXPECT_EQ(rejected, 0);
  EXPECT_EQ(count, 1);
  if (count < 1) return 1e9;
  EXPECT_EQ(wcsset(wcs), 0);
  const Eigen::Matrix3d inertial_from_camera = cameraFromInertial(attitude).transpose();
  const double pixel_angle = camera.pitch_mm / camera.focal_mm;
  double worst = 0.0;
  constexpr int kGrid = 33;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Eigen::Vector2d pixel(-0.5 + camera.width_px * i / (kGrid - 1.0), -0.5 + camera.height_px * j / (kGrid - 1.0));
      double pixcrd[2] = {pixel.x() + 1.0, pixel.y() + 1.0}, imgcrd[2], phi, theta, world[2];
      int status = 0;
      EXPECT_EQ(wcsp2s(wcs, 1, 2, pixcrd, imgcrd, &phi, &theta, world, &status), 0);
      const Eigen::Vector3d theirs = unitVectorFromRaDec(world[0], world[1]);
      const Eigen::Vector3d ours = inertial_from_camera * bearingFromPixel(camera, pixel);
      worst = std::max(worst, std::atan2(theirs.cross(ours).norm(), theirs.dot(ours)) / pixel_angle);
    }
  }
  wcsvfree(&count, &wcs);
  return worst;
}

// Worst distance (px) between where WCSLIB's sky-to-pixel (the reverse SIP, AP and BP) puts
// each grid pixel's direction and the pixel itself.
double worstReverseDisagreementPx(const CameraModel& camera, const Attitude& attitude) {
  std::string header = tanSipHeader(camera, attitude);
  int rejected = 0, count = 0;
  wcsprm* wcs = nullptr;
  EXPECT_EQ(wcspih(header.data(), static_cast<int>(header.size() / 80), WCSHDR_all, 0, &rejected, &count, &wcs), 0);
  if (count < 1) return 1e9;
  EXPECT_EQ(wcsset(wcs), 0);
  const Eigen::Matrix3d inertial_from_camera = cameraFromInertial(attitude).transpose();
  double worst = 0.0;
  constexpr int kGrid = 33;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Eigen::Vector2d pixel(camera.width_px * (i + 0.5) / kGrid - 0.5, camera.height_px * (j + 0.5) / kGrid - 0.5);
      double ra = 0.0, dec = 0.0;
      raDecFromUnitVector(inertial_from_camera * bearingFromPixel(camera, pixel), ra, dec);
      double world[2] = {ra, dec}, phi, theta, imgcrd[2], pixcrd[2];
      int status = 0;
      EXPECT_EQ(wcss2p(wcs, 1, 2, world, &phi, &theta, imgcrd, pixcrd, &status), 0);
      worst = std::max(worst, std::hypot(pixcrd[0] - 1.0 - pixel.x(), pixcrd[1] - 1.0 - pixel.y()));
    }
  }
  wcsvfree(&count, &wcs);
  return worst;
}

CameraModel wideCamera() {
  CameraModel c;
  c.focal_mm = 44.43;
  c.pitch_mm = 0.015;
  c.width_px = c.height_px = 1024;
  c.cx_mm = 0.15;
  c.cy_mm = -0.08;
  c.q1 = 5e-4;  // about 15 px at the edge midpoints
  return c;
}

TEST(Wcs, TanSipHeaderAgreesWithTheCameraModelWithinAHundredthOfAPixel) {
  for (const Attitude& attitude : {Attitude{83.8, -5.4, 30.0}, Attitude{10.0, 88.5, -120.0}, Attitude{359.9, -60.0, 200.0}}) {
    EXPECT_LT(worstDisagreementPx(wideCamera(), attitude), 0.01) << attitude.ra_deg;
  }
}

TEST(Wcs, StrongerDistortionOfThreeTermsAndANonSquareDetectorAgreeToo) {
  CameraModel c = wideCamera();
  c.width_px = 1280;
  c.height_px = 960;
  c.q1 = -3e-4;  // barrel, 4 % at the corners
  c.q2 = 2e-7;
  c.q3 = -1e-10;
  EXPECT_LT(worstDisagreementPx(c, {200.0, 20.0, 75.0}), 0.05);
}

TEST(Wcs, UndistortedCameraIsPlainTan) {
  CameraModel c = wideCamera();
  c.q1 = 0.0;
  const std::string header = tanSipHeader(c, {45.0, 10.0, 0.0});
  EXPECT_NE(header.find("'RA---TAN'"), std::string::npos);
  EXPECT_EQ(header.find("A_ORDER"), std::string::npos);
  EXPECT_EQ(header.size() % 80, 0u);
  EXPECT_LT(worstDisagreementPx(c, {45.0, 10.0, 0.0}), 1e-6);
}

// A decentred Brown-Conrady lens, and a mirror image: the SIP terms are fitted to the model in
// both directions (no closed form), and a mirror's CD matrix turns the other way.
TEST(Wcs, ABrownConradyLensAndAMirrorImageAgreeBothWays) {
  CameraModel brown = wideCamera();
  brown.q1 = 0.0;
  brown.distortion_model = DistortionModel::kBrownConrady;
  brown.brown.k1 = 5e-4 * 44.43 * 44.43;
  brown.brown.p1 = 5e-4;
  brown.brown.p2 = -3e-4;
  CameraModel mirrored = wideCamera();
  mirrored.parity = -1;
  CameraModel mirrored_brown = brown;
  mirrored_brown.parity = -1;
  for (const CameraModel& camera : {brown, mirrored, mirrored_brown}) {
    EXPECT_LT(worstDisagreementPx(camera, {83.8, -5.4, 30.0}), 0.01) << describeInPixels(camera);
    EXPECT_LT(worstReverseDisagreementPx(camera, {83.8, -5.4, 30.0}), 0.01) << describeInPixels(camera);
  }
  EXPECT_LT(worstReverseDisagreementPx(wideCamera(), {83.8, -5.4, 30.0}), 0.01);  // the closed form, too
}

// A fisheye's header is ARC (the zenithal equidistant projection, its ideal f theta) with SIP
// terms fitted to its k1-k4: WCSLIB maps every pixel of a 120 deg field, out to its corners 85
// deg from the principal point, where starcal does, both ways.
CameraModel fisheyeCamera(double field_deg) {
  CameraModel c = wideCamera();
  c.q1 = 0.0;
  c.distortion_model = DistortionModel::kFisheye;
  c.focal_mm = c.width_px * c.pitch_mm / (field_deg * kDegToRad);
  c.fisheye.k1 = 0.02;
  c.fisheye.k2 = -0.002;
  return c;
}

TEST(Wcs, AFisheyeIsArcSipAndAgreesBothWays) {
  const CameraModel camera = fisheyeCamera(120.0);
  const std::string header = tanSipHeader(camera, {83.8, -5.4, 30.0});
  EXPECT_NE(header.find("'RA---ARC-SIP'"), std::string::npos);
  EXPECT_NE(header.find("'DEC--ARC-SIP'"), std::string::npos);
  EXPECT_LT(worstDisagreementPx(camera, {83.8, -5.4, 30.0}), 0.01);
  EXPECT_LT(worstReverseDisagreementPx(camera, {83.8, -5.4, 30.0}), 0.01);
  CameraModel undistorted = camera;
  undistorted.fisheye = {};
  EXPECT_NE(tanSipHeader(undistorted, {83.8, -5.4, 30.0}).find("'RA---ARC'"), std::string::npos);
  EXPECT_LT(worstDisagreementPx(undistorted, {10.0, 60.0, 0.0}), 1e-6);
}

}  // namespace
}  // namespace starcal
