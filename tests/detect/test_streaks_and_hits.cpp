// Spots of a moving camera, drawn out into streaks, and the radiation hits and hot pixels a
// detector in orbit shows: what detection makes of them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "starcal/detect.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

// `count` he2016 frames at random attitudes, rendered with `motion` and `clutter`, detected.
std::vector<FrameDetection> detectedFrames(int count, const Motion& motion, const Clutter& clutter) {
  const Sensor sensor = sensorInMotion(loadSensor(assetPath("sensors/he2016.json")), motion);
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  std::mt19937_64 rng(17);
  std::vector<FrameDetection> frames;
  RenderOptions options;
  options.clutter = clutter;
  for (int i = 0; i < count; ++i) {
    RenderedFrame frame = renderFrame(sensor, catalog, randomAttitude(rng), frameSeed(17, i), options);
    SpotList spots = detectSpots(countsFromFrame(frame), detectOptionsFor(sensor));
    frames.push_back({std::move(frame.truth), std::move(spots)});
  }
  return frames;
}

Motion turning(double rate_deg_s, double exposure_s) {
  Motion motion;
  motion.rate_deg_per_s = Eigen::Vector3d(0.0, rate_deg_s, 0.0);
  motion.exposure_s = exposure_s;
  return motion;
}

TEST(Streaks, AStarSmearedAtOneDegreePerSecondIsMeasuredAtMidExposureToATenthOfAPixel) {
  // 0.1 deg in 100 ms: 5.2 px along x for the he2016 camera.
  const std::vector<FrameDetection> frames = detectedFrames(20, turning(1.0, 0.1), {});
  const DetectionEvaluation evaluation = evaluateDetection(frames);
  EXPECT_GT(evaluation.centroid_snr_ge_20.stars, 500);
  EXPECT_LE(evaluation.centroid_snr_ge_20.rms_per_axis_px, 0.1);
  EXPECT_LT(std::abs(evaluation.centroid_snr_ge_20.bias_x_px), 0.02);
  EXPECT_GT(evaluation.completenessSnrGe10(), 0.98);
  // Each streak says how long it is and which way it runs (medians: a streak with a neighbour
  // in its window, or at the detector's edge, is measured longer).
  std::vector<double> lengths, angles;
  for (const FrameDetection& frame : frames) {
    EXPECT_NE(frame.spots.note.find("measured as streaks"), std::string::npos);
    for (const Spot& spot : frame.spots.spots) {
      if (spot.snr < 60 || spot.length_px == 0.0) continue;
      lengths.push_back(spot.length_px);
      angles.push_back(std::abs(std::remainder(spot.angle_deg, 180.0)));
      EXPECT_GT(spot.elongation, 1.3);
    }
  }
  ASSERT_GT(lengths.size(), 100u);
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  std::nth_element(angles.begin(), angles.begin() + angles.size() / 2, angles.end());
  EXPECT_NEAR(lengths[lengths.size() / 2], 5.2, 0.25);
  EXPECT_LT(angles[angles.size() / 2], 1.5);
}

TEST(Streaks, AStillCamerasStarsAreRoundSpotsAsAlways) {
  for (const FrameDetection& frame : detectedFrames(3, {}, {})) {
    EXPECT_EQ(frame.spots.note, "");
    for (const Spot& spot : frame.spots.spots) EXPECT_EQ(spot.length_px, 0.0);
  }
}

TEST(Streaks, ASpotListsStreaksAndRejectionsReadBackFromJson) {
  const std::vector<FrameDetection> frames = detectedFrames(1, turning(1.0, 0.1), {});
  const SpotList& spots = frames[0].spots;
  const SpotList again = spotListFromJson(toJson(spots), "frame.spots.json");
  ASSERT_EQ(again.spots.size(), spots.spots.size());
  EXPECT_EQ(again.spots[0].length_px, spots.spots[0].length_px);
  EXPECT_EQ(again.spots[0].angle_deg, spots.spots[0].angle_deg);
  EXPECT_EQ(again.rejected_spikes, spots.rejected_spikes);
}

TEST(RadiationAndHotPixels, FiveHundredHotPixelsAndFiftyHitsLeaveAtMostOneFalseSpotPerFrame) {
  Clutter clutter;
  clutter.hot_pixels = 500;
  clutter.cosmic_rays = 50;
  const std::vector<FrameDetection> frames = detectedFrames(30, {}, clutter);
  const DetectionEvaluation evaluation = evaluateDetection(frames);
  EXPECT_LE(evaluation.falseDetectionsPerFrame(), 1.0);
  EXPECT_GT(evaluation.completenessSnrGe10(), 0.98);
  // Detection says what it rejected: the hot pixels as spikes, most hits as sharp tracks.
  EXPECT_GT(evaluation.rejected_spikes, 30 * 450);
  EXPECT_GT(evaluation.rejected_tracks, 30 * 20);
}

TEST(RadiationAndHotPixels, WithoutHitsNoStarIsRejectedAsATrack) {
  // The sensor's own hot pixels only: what is rejected as a track then is never a star.
  const std::vector<FrameDetection> frames = detectedFrames(30, {}, {});
  const DetectionEvaluation evaluation = evaluateDetection(frames);
  EXPECT_EQ(evaluation.false_detections, 0);
  EXPECT_GT(evaluation.completenessSnrGe10(), 0.995);
}

}  // namespace
}  // namespace starcal
