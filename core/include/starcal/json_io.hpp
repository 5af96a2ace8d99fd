#pragma once
// JSON readers and writers for the shared types. Every reader names the file and the field
// that is wrong in the InputError it throws.
#include <nlohmann/json.hpp>

#include "starcal/files.hpp"
#include <cstdint>
#include <string>

#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

using Json = nlohmann::json;

// Reads fields of one JSON object, with "file: field 'a.b': problem" errors.
class FieldReader {
 public:
  FieldReader(const Json& object, std::string file, std::string prefix = "");
  double number(const char* key) const;                   // required, finite
  double number(const char* key, double fallback) const;  // optional, finite
  int integer(const char* key) const;                     // a whole number within int's range
  int integer(const char* key, int fallback) const;
  // Optional, 0 to 2^64 - 1, exactly as written: an integer literal (a float may be rounded).
  std::uint64_t wholeNumber(const char* key, std::uint64_t fallback) const;
  std::string text(const char* key) const;
  std::string text(const char* key, const std::string& fallback) const;
  bool boolean(const char* key, bool fallback) const;
  bool has(const char* key) const;
  FieldReader object(const char* key) const;
  const Json& array(const char* key) const;
  FieldReader element(const Json& item, const char* array_key, std::size_t index) const;
  [[noreturn]] void fail(const char* key, const std::string& problem) const;
  const std::string& file() const { return file_; }

 private:
  const Json* find(const char* key) const;
  std::string fieldName(const char* key) const;
  const Json& object_;
  std::string file_;
  std::string prefix_;
};

Json readJsonFile(const std::string& path);
// Writes atomically (temporary file in the same folder, then rename).
void writeJsonFile(const std::string& path, const Json& value, Durability durability = Durability::kSynced);

Json toJson(const CameraModel& camera);
CameraModel cameraFromJson(const FieldReader& fields);
// A camera's "distortion" object ({"model": "brown_conrady", "k1": ..., "p1": ...}; coefficients
// not given are 0) read into `camera`: InputError naming the field for an unknown model or a
// term the model does not have.
void distortionFromJson(const FieldReader& fields, CameraModel& camera);
Json toJson(const Attitude& attitude);
Attitude attitudeFromJson(const FieldReader& fields);

Json toJson(const Sensor& sensor);
// A sensor file a user writes is refused for a field it does not know, named with the nearest
// known one (a misspelt `q_1` would otherwise be read as q1 = 0).
Sensor sensorFromJson(const Json& json, const std::string& file);
// starcal's own copy of a sensor (run.json's `sensor_contents`), read as written: a field it
// does not know (from another version of starcal) is ignored.
Sensor sensorFromOwnJson(const Json& json, const std::string& file);
Sensor loadSensor(const std::string& path);
// Throws InputError if any value is NaN, infinite, negative where it must not be, or absurd.
void validateSensor(const Sensor& sensor, const std::string& file);
void validateCamera(const CameraModel& camera, const std::string& file, const std::string& section);

// A star id as "catalog_id" (the number) and "catalog" ("HIP", "STL"; left out for HR, so that
// files of the bundled catalogue's stars read and write as they always did).
void addStarId(Json& out, const StarId& id);
StarId starIdFrom(const FieldReader& fields);

Json toJson(const FrameTruth& truth);
FrameTruth truthFromJson(const Json& json, const std::string& file);
FrameTruth loadTruth(const std::string& path);

Json toJson(const SpotList& spots);
SpotList spotListFromJson(const Json& json, const std::string& file);
SpotList loadSpots(const std::string& path);

Json toJson(const Identification& identification);
Identification identificationFromJson(const Json& json, const std::string& file);
Identification loadIdentification(const std::string& path);

}  // namespace starcal
