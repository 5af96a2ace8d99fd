#include "starcal/run_record.hpp"

#include "starcal/catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"
#include "starcal/run_folder.hpp"

namespace starcal {

RunRecord runRecordOf(const RunOptions& options) {
  RunRecord record;
  record.sensor_label = options.sensor_label;
  record.sensor_contents = toJson(options.renderedSensor());
  record.catalog = catalogRecordName(options.catalog);
  record.catalog_checksum = catalogRecordChecksum(options.catalog);
  record.centroid_method = options.method;
  record.epoch_year = options.epoch_year;
  if (options.sky.given()) record.sky = toJson(options.sky);
  if (options.track) record.track_hint_deg = options.hint_deg;
  if (options.conditions.motion.interval_s || options.conditions.clutter.given()) {
    const Clutter& clutter = options.conditions.clutter;
    nlohmann::json conditions = {{"cosmic_rays", clutter.cosmic_rays}, {"stray_light_fraction", clutter.stray_light_fraction}};
    if (clutter.hot_pixels) conditions["hot_pixels"] = *clutter.hot_pixels;
    if (options.conditions.motion.interval_s) conditions["interval_s"] = *options.conditions.motion.interval_s;
    record.conditions = conditions;
  }
  if (options.simulate()) {
    record.frames = options.frames;
    record.seed = options.seed;
    record.pointing = options.pointing;
    record.save_frames = options.framesToSave();
  } else {
    record.from_images = options.from_images;
    record.focal_tolerance = options.focal_tolerance;
    record.image_size = options.image_size;
  }
  if (options.shard.count > 1) record.shard = options.shard;
  return record;
}

nlohmann::json toJson(const RunRecord& record) {
  nlohmann::json json;
  json["sensor"] = record.sensor_label;
  json["sensor_contents"] = record.sensor_contents;
  json["catalog"] = record.catalog;
  if (record.catalog_checksum) json["catalog_checksum"] = *record.catalog_checksum;
  json["centroid_method"] = record.centroid_method;
  if (record.epoch_year) json["epoch_year"] = *record.epoch_year;
  if (record.sky) json["sky"] = *record.sky;
  if (record.track_hint_deg) json["track_hint_deg"] = *record.track_hint_deg;
  if (record.conditions) json["conditions"] = *record.conditions;
  if (record.rendered()) {
    json["frames"] = record.frames;
    json["seed"] = record.seed;
    json["pointing"] = record.pointing ? toJson(*record.pointing) : nlohmann::json();
    json["save_frames"] = toString(record.save_frames);
  } else {
    json["from_images"] = record.from_images;
    json["focal_tolerance"] = record.focal_tolerance;
    if (record.image_size) json["image_size"] = {record.image_size->width_px, record.image_size->height_px};
  }
  if (record.shard) json["shard"] = record.shard->label();
  return json;
}

namespace {

ImageSize imageSizeFrom(const FieldReader& fields) {
  const nlohmann::json& size = fields.array("image_size");
  const bool pair = size.size() == 2 && size[0].is_number_integer() && size[1].is_number_integer();
  if (!pair || !(size[0].get<long long>() > 0 && size[1].get<long long>() > 0 && size[0].get<long long>() < (1LL << 31) &&
                 size[1].get<long long>() < (1LL << 31))) {
    fields.fail("image_size", "is not [width, height] in pixels");
  }
  return ImageSize{size[0].get<int>(), size[1].get<int>()};
}

}  // namespace

RunRecord runRecordFromJson(const nlohmann::json& json, const std::string& file) {
  if (!json.is_object()) throw InputError(file + ": not a run record (run.json holds an object)");
  const FieldReader fields(json, file);
  RunRecord record;
  record.sensor_label = fields.text("sensor");
  fields.object("sensor_contents");  // present, and an object
  record.sensor_contents = json.at("sensor_contents");
  record.catalog = fields.text("catalog");
  if (fields.has("catalog_checksum")) record.catalog_checksum = fields.text("catalog_checksum");
  record.centroid_method = fields.text("centroid_method");
  if (fields.has("epoch_year")) record.epoch_year = fields.number("epoch_year");
  if (fields.has("track_hint_deg")) record.track_hint_deg = fields.number("track_hint_deg");
  if (fields.has("conditions")) {
    fields.object("conditions");  // present, and an object
    record.conditions = json.at("conditions");
  }
  if (fields.has("sky")) {
    fields.object("sky");  // present, and an object
    record.sky = json.at("sky");
  }
  if (fields.has("from_images")) {
    record.from_images = fields.text("from_images");
    record.focal_tolerance = fields.number("focal_tolerance");
    if (fields.has("image_size")) record.image_size = imageSizeFrom(fields);
  } else {
    record.frames = fields.integer("frames");
    if (!fields.has("seed")) fields.fail("seed", "is missing");
    record.seed = fields.wholeNumber("seed", 0);
    if (fields.has("pointing")) record.pointing = attitudeFromJson(fields.object("pointing"));
    try {
      record.save_frames = saveFramesFromString(fields.text("save_frames"));
    } catch (const InputError& error) {
      fields.fail("save_frames", error.what());
    }
  }
  if (fields.has("shard")) {
    try {
      record.shard = shardFromString(fields.text("shard"));
    } catch (const InputError& error) {
      fields.fail("shard", error.what());
    }
  }
  return record;
}

RunRecord loadRunRecord(const std::string& path) { return runRecordFromJson(readJsonFile(path), path); }

}  // namespace starcal
