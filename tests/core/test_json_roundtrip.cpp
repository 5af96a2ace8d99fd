// Every file format starcal writes reads back to the same values: write -> read -> write gives
// the same bytes (sensor, truth, spots, identification).
#include <gtest/gtest.h>

#include "starcal/detect.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct Sample {
  Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  RenderedFrame frame = renderFrame(sensor, catalog, {83.8, -5.4, 30.0}, 9);
  SpotList spots = detectSpots(imageFromFrame(frame), detectOptionsFor(sensor));
};

const Sample& sample() {
  static const Sample s;
  return s;
}

TEST(JsonRoundTrip, SensorWithAndWithoutDetector) {
  const std::string first = toJson(sample().sensor).dump(2);
  EXPECT_EQ(toJson(sensorFromJson(Json::parse(first), "he2016")).dump(2), first);
  const Sensor real = sensorFromFieldOfView(640, 480, 12.0, "flags");
  const std::string geometry_only = toJson(real).dump(2);
  EXPECT_EQ(geometry_only.find("\"detector\""), std::string::npos);
  const Sensor back = sensorFromJson(Json::parse(geometry_only), "real");
  EXPECT_FALSE(back.has_detector);
  EXPECT_EQ(toJson(back).dump(2), geometry_only);
}

TEST(JsonRoundTrip, TruthAndSpots) {
  const std::string truth = toJson(sample().frame.truth).dump(2);
  EXPECT_EQ(toJson(truthFromJson(Json::parse(truth), "truth")).dump(2), truth);
  const std::string spots = toJson(sample().spots).dump(2);
  EXPECT_EQ(toJson(spotListFromJson(Json::parse(spots), "spots")).dump(2), spots);
}

TEST(JsonRoundTrip, SolvedAndFailedIdentifications) {
  const auto& s = sample();
  const FieldDatabases databases(s.catalog, s.sensor.nominal, 0.10, "");
  const Identification solved = identifyStars(s.spots, s.sensor.nominal, s.catalog, databases, identifyOptionsFor(s.sensor.nominal, s.catalog));
  ASSERT_TRUE(solved.solved) << solved.reason;
  SpotList three = s.spots;
  three.spots.resize(3);
  const Identification failed = identifyStars(three, s.sensor.nominal, s.catalog, databases, identifyOptionsFor(s.sensor.nominal, s.catalog));
  ASSERT_FALSE(failed.solved);
  for (const Identification& id : {solved, failed}) {
    const std::string first = toJson(id).dump(2);
    const Identification back = identificationFromJson(Json::parse(first), "id");
    EXPECT_EQ(toJson(back).dump(2), first);
    EXPECT_EQ(back.camera_estimate.focal_mm, id.camera_estimate.focal_mm);  // read back, not dropped
    ASSERT_TRUE(back.nominal_camera.has_value());
    EXPECT_EQ(back.nominal_camera->focal_mm, s.sensor.nominal.focal_mm);
  }
}

}  // namespace
}  // namespace starcal
