// A turning camera's sequences, and a detector's clutter, as the renderer makes them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "starcal/error.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

Sensor he2016() { return loadSensor(assetPath("sensors/he2016.json")); }

TEST(Sequences, FrameKIsKIntervalsOnAtTheRateAboutTheCamerasOwnAxes) {
  const Attitude first{40.0, 10.0, 25.0};
  const auto attitudes = sequenceAttitudes(first, {0.0, 1.0, 0.0}, 0.1, 4);
  ASSERT_EQ(attitudes.size(), 4u);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(boresightSeparationDeg(first, attitudes[k]), 0.1 * k, 1e-9) << k;
  // A turn about the camera's y axis moves every star along x by f * angle.
  const Sensor sensor = he2016();
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  RenderOptions still;
  still.motion_smear = false;
  const RenderedFrame a = renderFrame(sensor, catalog, attitudes[0], 1, still);
  const RenderedFrame b = renderFrame(sensor, catalog, attitudes[1], 1, still);
  const double px_per_deg = sensor.truth.focal_mm / sensor.truth.pitch_mm * kDegToRad;
  int compared = 0;
  for (const TruthStar& s : a.truth.stars) {
    for (const TruthStar& t : b.truth.stars) {
      // Near the centre, on the pinhole image (the lens's distortion stretches the edges).
      if (!(s.catalog_id == t.catalog_id) || std::abs(s.x_ideal_px - 512) > 120 || std::abs(s.y_ideal_px - 512) > 120) continue;
      EXPECT_NEAR(std::abs(t.x_ideal_px - s.x_ideal_px), 0.1 * px_per_deg, 0.03);
      EXPECT_NEAR(t.y_ideal_px, s.y_ideal_px, 0.03);
      ++compared;
    }
  }
  EXPECT_GT(compared, 3);
}

TEST(Sequences, TheTruthRecordsTheRateTheExposureAndWhenTheFrameWasTaken) {
  Motion motion;
  motion.rate_deg_per_s = Eigen::Vector3d(0.2, -0.5, 1.0);
  motion.exposure_s = 0.05;
  motion.interval_s = 0.1;
  const Sensor sensor = sensorInMotion(he2016(), motion);
  RenderedConditions conditions{motion, {}};
  const RenderedFrame frame = renderFrame(sensor, StarCatalog::load(defaultCatalogPath()), {10, 20, 30}, 3,
                                          conditions.optionsOfFrame({}, 7));
  ASSERT_TRUE(frame.truth.motion.has_value());
  EXPECT_EQ(frame.truth.motion->rate_deg_per_s, *motion.rate_deg_per_s);
  EXPECT_EQ(frame.truth.motion->exposure_s, 0.05);
  EXPECT_NEAR(frame.truth.motion->time_s, 0.7, 1e-12);
  const FrameTruth again = truthFromJson(toJson(frame.truth), "truth.json");
  ASSERT_TRUE(again.motion.has_value());
  EXPECT_EQ(again.motion->rate_deg_per_s, *motion.rate_deg_per_s);
  EXPECT_EQ(again.motion->time_s, frame.truth.motion->time_s);
  // A still camera's truth says nothing of motion, as it always did.
  EXPECT_FALSE(renderFrame(he2016(), StarCatalog::load(defaultCatalogPath()), {10, 20, 30}, 3).truth.motion.has_value());
}

TEST(Sequences, AnIntervalShorterThanTheExposureOrATooFastTurnIsRefusedNamingTheOption) {
  Motion motion;
  motion.exposure_s = 0.2;
  motion.interval_s = 0.1;
  try {
    motion.validate(he2016());
    FAIL() << "accepted";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("--interval-ms: 100 ms is shorter than the exposure (200 ms)"), std::string::npos)
        << error.what();
  }
  Motion fast;
  fast.rate_deg_per_s = Eigen::Vector3d(0.0, 120.0, 0.0);
  EXPECT_THROW(fast.validate(he2016()), UsageError);
}

TEST(Clutter, HotPixelsGivenByCountAreThatManyDistinctPixelsOfOneFixedPattern) {
  const Detector detector = he2016().detector;
  const auto hot = hotPixelIndices(detector, 1024, 1024, 500);
  EXPECT_EQ(hot.size(), 500u);
  EXPECT_EQ(std::set<std::size_t>(hot.begin(), hot.end()).size(), 500u);
  EXPECT_EQ(hotPixelIndices(detector, 1024, 1024, 500), hot);  // the sensor's pattern, every frame
}

// A frame of clutter alone: no star, no noise.
RenderedFrame clutterOnly(const Clutter& clutter, std::uint64_t seed) {
  RenderOptions options;
  options.faintest_mag = -99.0;
  options.noise = false;
  options.hot_pixels = false;
  options.clutter = clutter;
  return renderFrame(he2016(), StarCatalog::load(defaultCatalogPath()), {10, 20, 30}, seed, options);
}

TEST(Clutter, RadiationHitsAreBrightSharpTracksNeverSaturatedAndNewInEveryFrame) {
  Clutter clutter;
  clutter.cosmic_rays = 30;
  const RenderedFrame a = clutterOnly(clutter, 1), b = clutterOnly(clutter, 2);
  const Sensor sensor = he2016();
  const double bias = sensor.detector.bias_adu;
  const double background_adu = backgroundElectronsPerPixel(sensor) / sensor.detector.gain_e_per_adu;
  const int full_scale = (1 << sensor.detector.adc_bits) - 1;
  int hit = 0, differ = 0;
  for (std::size_t i = 0; i < a.adu.size(); ++i) {
    const bool lit = a.adu[i] > bias + background_adu + 1.0;
    hit += lit;
    differ += lit != (b.adu[i] > bias + background_adu + 1.0);
    EXPECT_LT(a.adu[i], full_scale);
  }
  // 30 tracks of 1-20 px: between one and about three pixels per pixel of length.
  EXPECT_GT(hit, 30);
  EXPECT_LT(hit, 30 * 20 * 3);
  EXPECT_GT(differ, hit);  // another frame, other hits
  ASSERT_TRUE(a.truth.clutter.has_value());
  EXPECT_EQ(a.truth.clutter->cosmic_rays, 30);
}

TEST(Clutter, StrayLightIsASmoothGradientFromDarkToItsShareOfFullScale) {
  Clutter clutter;
  clutter.stray_light_fraction = 0.2;
  const RenderedFrame frame = clutterOnly(clutter, 4);
  const Sensor sensor = he2016();
  const auto [low, high] = std::minmax_element(frame.adu.begin(), frame.adu.end());
  const double full_scale_e = std::min(sensor.detector.full_well_e,
                                       ((1 << sensor.detector.adc_bits) - 1 - sensor.detector.bias_adu) * sensor.detector.gain_e_per_adu);
  EXPECT_NEAR((*high - *low) * sensor.detector.gain_e_per_adu, 0.2 * full_scale_e, 0.01 * full_scale_e);
  int largest_step = 0;
  for (int y = 0; y < frame.height; ++y) {
    for (int x = 1; x < frame.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * frame.width + x;
      largest_step = std::max(largest_step, std::abs(int(frame.adu[i]) - int(frame.adu[i - 1])));
    }
  }
  EXPECT_LE(largest_step, 2);  // smooth: a count or two from one pixel to the next
}

}  // namespace
}  // namespace starcal
