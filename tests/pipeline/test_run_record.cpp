// run.json is one typed record: what a run writes is what merge, calibrate and --resume read.
#include <gtest/gtest.h>

#include <string>

#include "starcal/error.hpp"
#include "starcal/json_io.hpp"
#include "starcal/run_record.hpp"

namespace starcal {
namespace {

RunOptions renderedShard() {
  RunOptions options;
  options.sensor = loadSensor(assetPath("sensors/he2016.json"));
  options.sensor_label = "he2016.json";
  options.frames = 40;
  options.seed = 18446744073709551615ull;  // a seed's whole range survives
  options.pointing = Attitude{10.0, 35.0, 2.5};
  options.epoch_year = 2026.96;
  options.shard = Shard{2, 4};
  return options;
}

TEST(RunRecords, WhatARunWritesReadsBackToTheSameRecord) {
  RunOptions photographs;
  photographs.sensor = sensorFromFieldOfView(1280, 960, 11.0, "test");
  photographs.sensor_label = "--fov-deg 11";
  photographs.from_images = "photos";
  photographs.focal_tolerance = 0.2;
  photographs.image_size = ImageSize{1280, 960};
  for (const RunOptions& options : {renderedShard(), photographs}) {
    const nlohmann::json written = toJson(runRecordOf(options));
    EXPECT_EQ(toJson(runRecordFromJson(written, "run.json")), written) << written.dump();
  }
  const RunRecord shard = runRecordFromJson(toJson(runRecordOf(renderedShard())), "run.json");
  ASSERT_TRUE(shard.shard.has_value());
  EXPECT_EQ(shard.shard->label(), "2/4");
  EXPECT_EQ(shard.seed, 18446744073709551615ull);
  ASSERT_TRUE(shard.pointing.has_value());
  EXPECT_EQ(shard.pointing->roll_deg, 2.5);
}

TEST(RunRecords, AMalformedRecordIsRefusedNamingTheFileAndField) {
  nlohmann::json record = toJson(runRecordOf(renderedShard()));
  const auto refusal = [](const nlohmann::json& json) -> std::string {
    try {
      runRecordFromJson(json, "shard-2/run.json");
    } catch (const InputError& error) {
      return error.what();
    }
    return "";
  };
  nlohmann::json bad_shard = record;
  bad_shard["shard"] = "5/4";
  EXPECT_NE(refusal(bad_shard).find("shard-2/run.json: field 'shard'"), std::string::npos) << refusal(bad_shard);
  nlohmann::json no_frames = record;
  no_frames.erase("frames");
  EXPECT_NE(refusal(no_frames).find("field 'frames' is missing"), std::string::npos) << refusal(no_frames);
  EXPECT_NE(refusal(nlohmann::json::array()).find("not a run record"), std::string::npos);
}

}  // namespace
}  // namespace starcal
