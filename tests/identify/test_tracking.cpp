// Tracking: a frame whose attitude is roughly known is identified near it, without patterns, and
// a hint that is stale is said to be so (the caller then searches lost in space).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>

#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct World {
  Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  IdentifyOptions options = identifyOptionsFor(sensor.nominal, catalog, 0.10);
};

const World& world() {
  static const World w;
  return w;
}

struct Frame {
  FrameTruth truth;
  SpotList spots;
};

std::vector<Frame> renderAndDetect(int count, std::uint64_t seed) {
  const auto& w = world();
  std::mt19937_64 rng(seed);
  std::vector<Frame> frames;
  for (int i = 0; i < count; ++i) {
    RenderedFrame frame = renderFrame(w.sensor, w.catalog, randomAttitude(rng), seed * 1000 + i);
    frames.push_back({frame.truth, detectSpots(imageFromFrame(frame), detectOptionsFor(w.sensor))});
  }
  return frames;
}

// The attitude turned by `angle_deg` about a random axis.
Attitude turned(const Attitude& attitude, double angle_deg, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(angle_deg * kDegToRad, axis).toRotationMatrix();
  return attitudeFromCameraFromInertial(turn * cameraFromInertial(attitude));
}

TEST(Tracking, AHintHalfADegreeOffIsConfirmedWithEveryMatchRight) {
  const auto frames = renderAndDetect(30, 21);
  std::mt19937_64 rng(4);
  std::vector<FrameIdentification> results;
  for (const auto& f : frames) {
    const AttitudeHint hint{turned(f.truth.attitude, 0.5, rng), 1.0};
    const Identification id = identifyTracking(f.spots, world().sensor.nominal, world().catalog, hint, world().options);
    EXPECT_EQ(id.mode, "tracking");
    if (id.solved) {
      EXPECT_LT(boresightSeparationDeg(id.attitude, f.truth.attitude), 0.01);
    }
    results.push_back({f.truth, id});
  }
  const IdentifyEvaluation evaluation = evaluateIdentification(results);
  EXPECT_GE(evaluation.solved, 29);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
}

// As a sequence hints a frame: with the camera the frame before was identified with, only the
// attitude is refitted.
TEST(Tracking, AHintWithTheCameraOfTheFrameBeforeIsConfirmedWithEveryMatchRight) {
  const auto frames = renderAndDetect(30, 24);
  const FieldDatabases databases(world().catalog, world().sensor.nominal, 0.10, "");
  std::mt19937_64 rng(6);
  std::vector<FrameIdentification> results;
  int stale_refused = 0;
  for (const auto& f : frames) {
    const Identification before = identifyStars(f.spots, world().sensor.nominal, world().catalog, databases, world().options);
    ASSERT_TRUE(before.solved);
    const AttitudeHint hint{turned(f.truth.attitude, 0.5, rng), 1.0, before.camera_estimate};
    results.push_back({f.truth, identifyTracking(f.spots, world().sensor.nominal, world().catalog, hint, world().options)});
    const AttitudeHint stale{turned(f.truth.attitude, 10.0, rng), 2.0, before.camera_estimate};
    stale_refused += !identifyTracking(f.spots, world().sensor.nominal, world().catalog, stale, world().options).solved;
  }
  const IdentifyEvaluation evaluation = evaluateIdentification(results);
  EXPECT_GE(evaluation.solved, 29);
  EXPECT_EQ(evaluation.frames_with_wrong, 0);
  EXPECT_EQ(stale_refused, 30);
}

TEST(Tracking, AHintTenDegreesOffIsRefusedAsStaleAndNeverGivesAWrongAttitude) {
  const auto frames = renderAndDetect(20, 22);
  std::mt19937_64 rng(5);
  for (const auto& f : frames) {
    const AttitudeHint stale{turned(f.truth.attitude, 10.0, rng), 2.0};
    const Identification id = identifyTracking(f.spots, world().sensor.nominal, world().catalog, stale, world().options);
    EXPECT_FALSE(id.solved) << boresightSeparationDeg(id.attitude, f.truth.attitude);
    EXPECT_NE(id.reason.find("matched no"), std::string::npos) << id.reason;
  }
}

TEST(Tracking, FindsTheStarsLostInSpaceFindsOnTheSameFrames) {
  const auto frames = renderAndDetect(10, 23);
  const FieldDatabases databases(world().catalog, world().sensor.nominal, 0.10, "");
  for (const auto& f : frames) {
    const Identification tracked =
        identifyTracking(f.spots, world().sensor.nominal, world().catalog, AttitudeHint{f.truth.attitude, 1.0}, world().options);
    ASSERT_TRUE(tracked.solved);
    EXPECT_NE(tracked.mode_note.find("confirmed"), std::string::npos);
    const Identification lost = identifyStars(f.spots, world().sensor.nominal, world().catalog, databases, world().options);
    ASSERT_TRUE(lost.solved);
    EXPECT_NEAR(static_cast<double>(tracked.matches.size()), static_cast<double>(lost.matches.size()), 2.0);
    EXPECT_LT(boresightSeparationDeg(tracked.attitude, lost.attitude), 0.002);
  }
}

}  // namespace
}  // namespace starcal
