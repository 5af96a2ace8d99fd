#pragma once
// run.json: what makes a run the run it is (not --resume or --force). Written when a run claims
// its folder; read back by merge (the run's options, and that its shards are of one run) and by
// calibrate (one run, one catalog). `--resume` compares a folder's run.json with its own, field
// by field, so that a folder of another run is never taken for this one's.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "starcal/attitude.hpp"
#include "starcal/image_io.hpp"
#include "starcal/run.hpp"

namespace starcal {

struct RunRecord {
  std::string sensor_label;         // "sensor": the file name or the flags
  nlohmann::json sensor_contents;   // the sensor as toJson(Sensor) wrote it
  std::string catalog;              // the CSV's file name, or "deep"
  std::optional<std::string> catalog_checksum;  // by content too (absent in early folders)
  std::string centroid_method;
  std::optional<double> epoch_year;
  // The frames' time and place as given (toJson(SkyOptions)); absent when none was.
  std::optional<nlohmann::json> sky;
  std::optional<double> track_hint_deg;  // --track, with its hint uncertainty
  // Rendered frames' sequence spacing and clutter, as given; absent when none was (the rate and
  // exposure are the sensor's, in sensor_contents).
  std::optional<nlohmann::json> conditions;
  // A rendered run: its frames, seed, fixed pointing (none: random attitudes) and saved images.
  int frames = 0;
  std::uint64_t seed = 0;
  std::optional<Attitude> pointing;
  SaveFrames save_frames = SaveFrames::kAll;
  // A run of images: their folder, the focal tolerance, and the one size a folder of several
  // cameras had this run take.
  std::string from_images;
  double focal_tolerance = 0.0;
  std::optional<ImageSize> image_size;
  std::optional<Shard> shard;
  bool rendered() const { return from_images.empty(); }
};

RunRecord runRecordOf(const RunOptions& options);
nlohmann::json toJson(const RunRecord& record);
// InputError naming the file and field for a record that is not one.
RunRecord runRecordFromJson(const nlohmann::json& json, const std::string& file);
RunRecord loadRunRecord(const std::string& path);

}  // namespace starcal
