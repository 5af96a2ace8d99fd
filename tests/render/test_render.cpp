#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

Sensor he2016() { return loadSensor(assetPath("sensors/he2016.json")); }

// A one-star sky: the star sits at (ra, dec) = (10.3, 35.2), close to the boresight (10, 35).
StarCatalog oneStar(double vmag) {
  CatalogStar star;
  star.id = hrStar(1);
  star.ra_deg = 10.3;
  star.dec_deg = 35.2;
  star.vmag = vmag;
  return StarCatalog({star});
}

struct Moments {
  double x = 0, y = 0, sum = 0;
};

Moments backgroundSubtractedMoments(const RenderedFrame& frame, double x0, double y0, int half, double level) {
  Moments m;
  for (int y = int(y0) - half; y <= int(y0) + half; ++y) {
    for (int x = int(x0) - half; x <= int(x0) + half; ++x) {
      const double v = frame.adu[y * frame.width + x] - level;
      m.x += v * x;
      m.y += v * y;
      m.sum += v;
    }
  }
  m.x /= m.sum;
  m.y /= m.sum;
  return m;
}

TEST(Render, BrightStarCentroidLiesOnTruthAndSignalMatchesPhotometry) {
  Sensor sensor = he2016();
  sensor.detector.full_well_e = 1e7;  // no saturation: this test is about geometry and flux
  sensor.detector.adc_bits = 16;
  sensor.detector.gain_e_per_adu = 20.0;
  const StarCatalog catalog = oneStar(0.5);
  const RenderedFrame frame = renderFrame(sensor, catalog, {10.0, 35.0, 30.0}, 99);
  ASSERT_EQ(frame.truth.stars.size(), 1u);
  const TruthStar& star = frame.truth.stars[0];
  const double level = sensor.detector.bias_adu + backgroundElectronsPerPixel(sensor) / sensor.detector.gain_e_per_adu;
  const Moments m = backgroundSubtractedMoments(frame, star.x_px, star.y_px, 8, level);
  EXPECT_NEAR(m.x, star.x_px, 0.02);
  EXPECT_NEAR(m.y, star.y_px, 0.02);
  const double expected_electrons = electronsFromMagnitude(sensor.photometry, 0.5);
  EXPECT_NEAR(star.electrons, expected_electrons, 1e-6 * expected_electrons);
  EXPECT_NEAR(m.sum * sensor.detector.gain_e_per_adu, expected_electrons, 0.01 * expected_electrons);
}

TEST(Render, PhotometryGivesDocumentedSnrAtMagnitudeSix) {
  const Sensor sensor = he2016();
  EXPECT_NEAR(electronsFromMagnitude(sensor.photometry, 6.0), 2976.0, 5.0);
  EXPECT_GT(expectedSnr(sensor, 6.0), 10.0);
  EXPECT_NEAR(expectedSnr(sensor, 6.0), 47.0, 2.0);
}

TEST(Render, DarkFrameStatisticsMatchBiasDarkAndReadNoise) {
  Sensor sensor = he2016();
  const StarCatalog empty({});
  RenderOptions options;
  options.hot_pixels = false;
  const RenderedFrame frame = renderFrame(sensor, empty, {0, 0, 0}, 5, options);
  double sum = 0, sum2 = 0;
  for (auto v : frame.adu) {
    sum += v;
    sum2 += double(v) * v;
  }
  const double n = frame.adu.size();
  const double mean = sum / n;
  const double variance = sum2 / n - mean * mean;
  const auto& d = sensor.detector;
  const double background_e = backgroundElectronsPerPixel(sensor);
  const double expected_mean = d.bias_adu + background_e / d.gain_e_per_adu;
  const double expected_variance =
      (background_e + d.read_noise_e * d.read_noise_e) / (d.gain_e_per_adu * d.gain_e_per_adu) + 1.0 / 12.0;
  EXPECT_NEAR(mean, expected_mean, 0.01 * expected_mean);
  EXPECT_NEAR(variance, expected_variance, 0.03 * expected_variance);
}

TEST(Render, HotPixelsAreFixedPatternAndBright) {
  const Sensor sensor = he2016();
  const StarCatalog empty({});
  const auto hot = hotPixelIndices(sensor.detector, 1024, 1024);
  EXPECT_NEAR(double(hot.size()), 105.0, 2.0);
  const RenderedFrame a = renderFrame(sensor, empty, {0, 0, 0}, 1);
  const RenderedFrame b = renderFrame(sensor, empty, {50, 10, 0}, 2);
  for (auto index : hot) {
    EXPECT_GT(a.adu[index], 250);
    EXPECT_GT(b.adu[index], 250);
  }
}

TEST(Render, SameSensorAttitudeAndSeedGiveBitIdenticalFrames) {
  const Sensor sensor = he2016();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const Attitude attitude{120.0, -30.0, 45.0};
  const RenderedFrame a = renderFrame(sensor, catalog, attitude, 1234);
  const RenderedFrame b = renderFrame(sensor, catalog, attitude, 1234);
  const RenderedFrame c = renderFrame(sensor, catalog, attitude, 1235);
  EXPECT_EQ(a.adu, b.adu);
  EXPECT_EQ(toJson(a.truth).dump(), toJson(b.truth).dump());
  EXPECT_NE(a.adu, c.adu);
}

TEST(Render, TruthPositionsAgreeWithIndependentOpenCvProjection) {
  const Sensor sensor = he2016();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  std::mt19937_64 rng(8);
  for (int trial = 0; trial < 10; ++trial) {
    const Attitude attitude = randomAttitude(rng);
    const RenderedFrame frame = renderFrame(sensor, catalog, attitude, trial);
    ASSERT_GT(frame.truth.stars.size(), 5u);
    const OpenCvCamera cv_camera = toOpenCv(sensor.truth);
    const Eigen::Matrix3d rotation = openCvFromCameraRotation() * cameraFromInertial(attitude);
    for (const auto& star : frame.truth.stars) {
      if (!star.on_detector) continue;
      const Eigen::Vector3d v = rotation * catalog.stars()[catalog.indexOf(star.catalog_id)].unit;
      std::vector<cv::Point2d> projected;
      cv::projectPoints(std::vector<cv::Point3d>{{v.x(), v.y(), v.z()}}, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0),
                        cv_camera.camera_matrix, cv_camera.distortion, projected);
      EXPECT_NEAR(projected[0].x, star.x_px, 1e-6);
      EXPECT_NEAR(projected[0].y, star.y_px, 1e-6);
      EXPECT_GE(star.x_px, -0.5);
      EXPECT_LE(star.x_px, 1023.5);
    }
  }
}

TEST(Render, MotionSmearElongatesAlongTheTrackAndKeepsMidExposureCentroid) {
  Sensor sensor = he2016();
  sensor.detector.full_well_e = 1e7;
  sensor.detector.adc_bits = 16;
  sensor.detector.gain_e_per_adu = 20.0;
  sensor.angular_rate_deg_per_s = {0.0, 0.5, 0.0};  // 0.1 deg in 0.2 s: about 5 px along x
  const StarCatalog catalog = oneStar(0.5);
  const RenderedFrame frame = renderFrame(sensor, catalog, {10.0, 35.0, 0.0}, 3);
  const TruthStar& star = frame.truth.stars.at(0);
  const double level = sensor.detector.bias_adu + backgroundElectronsPerPixel(sensor) / sensor.detector.gain_e_per_adu;
  const Moments m = backgroundSubtractedMoments(frame, star.x_px, star.y_px, 10, level);
  EXPECT_NEAR(m.x, star.x_px, 0.05);
  EXPECT_NEAR(m.y, star.y_px, 0.05);
  double var_x = 0, var_y = 0, sum = 0;
  for (int y = int(star.y_px) - 10; y <= int(star.y_px) + 10; ++y) {
    for (int x = int(star.x_px) - 10; x <= int(star.x_px) + 10; ++x) {
      const double v = frame.adu[y * frame.width + x] - level;
      var_x += v * (x - m.x) * (x - m.x);
      var_y += v * (y - m.y) * (y - m.y);
      sum += v;
    }
  }
  EXPECT_GT(var_x / sum, 2.0 * var_y / sum);
}

}  // namespace
}  // namespace starcal
