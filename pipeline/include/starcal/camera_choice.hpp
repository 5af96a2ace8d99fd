#pragma once
// How every command is told its camera, and the rules that turn that into a sensor: a sensor
// file; a real camera by its field of view across the width or by focal length and pixel pitch,
// its pixel count then read from the data; or a field range to search on the first frames.
// The CLI's --sensor/--fov-deg/--focal-mm/--pitch-mm map onto it one to one.
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "starcal/field_search.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

// The sensor file of the commands that render when none is given: the paper's camera.
std::string defaultSensorPath();

// Ranges a camera given by its geometry must lie in (a focal length of 100 m or a pitch of 1 cm
// is a typing mistake, not a camera).
inline constexpr double kShortestFocalMm = 0.1, kLongestFocalMm = 1e5;
inline constexpr double kSmallestPitchMm = 1e-4, kLargestPitchMm = 1.0;
inline constexpr double kNarrowestGivenFieldDeg = 0.5;

// The camera a command goes on with; when its field was searched, the range searched, the field
// found, on which frame, and over how many database levels.
struct SearchedField {
  Sensor sensor;
  std::optional<FieldRange> range;  // set when the field was searched
  bool default_range = false;       // the range searched for images given no camera at all
  double width_deg = 0.0;
  std::string frame;
  int levels_searched = 0;
};

// A command's field searches, each made once: a folder of several cameras searched over one
// range loads that range's catalogs and databases once. Filled from one thread; each search is
// safe to share.
class FieldSearches {
 public:
  const FieldSearch& of(const FieldRange& range, const std::string& catalog);

 private:
  std::map<std::string, std::unique_ptr<FieldSearch>> searches_;
};

struct CameraChoice {
  std::string sensor;                    // a sensor JSON file
  double fov_deg = 0.0;                  // > 0: a real camera of this field across the width
  std::optional<FieldRange> fov_range;   // a field to search in
  double focal_mm = 0.0, pitch_mm = 0.0; // > 0: a real camera of this focal length and pitch

  bool givesGeometry() const { return fov_deg > 0.0 || focal_mm > 0.0; }
  bool givesCamera() const { return givesGeometry() || !sensor.empty(); }
  bool searchesField() const { return fov_range.has_value(); }
  // Images' field is searched: a range given, or no camera at all (kDefaultSearchedFields).
  bool searchesImages() const { return searchesField() || !givesCamera(); }

  // --fov-deg's text: a field W (deg across the width) or a range MIN:MAX to search; InputError
  // naming --fov-deg for anything else.
  void setFieldOfView(const std::string& text);
  // UsageError naming the option: two ways of giving the camera at once, a focal length without
  // its pitch, or a number outside its range.
  void validate() const;
  // The sensor for data of width x height px; `fallback` (a sensor file) when no camera was
  // given. The fallback is a rendering preset: data of another size are refused (UsageError)
  // rather than identified with a camera that did not take them. `what` names the data.
  Sensor resolve(int width_px, int height_px, const std::string& fallback, const std::string& what) const;
  // With a field range: the field searched on these frames' spots in turn (the first the search
  // identifies gives it); NoSolutionError naming the range when none does.
  // `searches` keeps the search for the next camera of the command (none: made for this one).
  SearchedField search(const std::vector<SpotList>& frames, const std::vector<std::string>& names, const std::string& catalog,
                       FieldSearches* searches = nullptr) const;
  // What summary.json records as the sensor (the searched field when there was a search).
  std::string label(const std::string& fallback, const SearchedField& found) const;
};

// "field of view 11.020 deg across the width, searched in 2:30 on a.png (8 database levels at
// once)"; empty when the field was not searched.
std::string describeSearch(const SearchedField& found);

// The camera of spot files (identify): searched on the first that read when a range is given.
SearchedField cameraOfSpotFiles(const CameraChoice& camera, const std::vector<std::string>& spot_files,
                                const std::string& catalog);
// The camera of a run: rendering needs a sensor file (default: defaultSensorPath()); images are
// searched on the first that read over the range given, or over kDefaultSearchedFields when no
// camera is given at all. `images` are the run's, of one size.
SearchedField cameraOfRun(const CameraChoice& camera, const std::string& from_images, const std::vector<std::string>& images,
                          const std::string& catalog, FieldSearches* searches = nullptr);

}  // namespace starcal
