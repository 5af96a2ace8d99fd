#pragma once
// A camera whose field of view is not known (`--fov-deg MIN:MAX`): the field is found from a
// frame by identifying it on a ladder of fields from the widest down, each rung a nominal
// camera known to +-kFieldSearchTolerance and the rungs overlapping, until one identifies it.
// The identification's focal length then gives the field, and the frames go on exactly as if
// `--fov-deg` had named it.
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "starcal/deep_catalog.hpp"
#include "starcal/identify.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

struct FieldRange {
  double min_deg = 0.0, max_deg = 0.0;  // across the image width
};
// "MIN:MAX" (degrees, 0.5 <= MIN < MAX <= 170) as a range; a single number is no range
// (nullopt). InputError naming --fov-deg otherwise.
std::optional<FieldRange> fieldRangeFromString(const std::string& text);

// How far each rung's nominal focal length may be off. The rungs are every other shared database
// level (identify.hpp), (1 + tolerance)^2 apart in focal length, so that their tolerances meet and
// the levels between hold their tolerances' ends: a search of any range, and any camera's
// tolerance, take the same levels' databases, each built and cached once.
inline constexpr double kFieldSearchTolerance = 0.15;

// The rungs' fields (degrees across `width_px`: the levels' fields, whatever the pixel count),
// widest first, covering the range.
std::vector<double> fieldLadder(const FieldRange& range, int width_px);

struct FoundField {
  double width_deg = 0.0;  // measured by the identification (its focal length)
  double rung_deg = 0.0;   // the rung that identified it
  int rungs_tried = 0;
};

// Safe to share between threads; the rungs' catalogs and databases are loaded once each.
class FieldSearch {
 public:
  FieldSearch(FieldRange range, std::string catalog_choice, std::string cache_dir);
  // The field of the camera that took `spots`, or nullopt when no rung identifies them (the
  // reason of the last rung in `reason`).
  std::optional<FoundField> search(const SpotList& spots, std::string* reason = nullptr) const;
  const FieldRange& range() const { return range_; }

 private:
  const FieldDatabases& databasesFor(const StarCatalog& catalog, const CameraModel& nominal) const;
  std::optional<FoundField> searchRungs(const SpotList& spots, ParitySearch parity, std::string* reason) const;
  FieldRange range_;
  std::string cache_dir_;
  CatalogShelf catalogs_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::unique_ptr<FieldDatabases>> databases_;
};

// Frames the field is searched on before the search gives up.
inline constexpr int kFieldSearchFrames = 5;

// The camera of the first of `frames` (up to kFieldSearchFrames of them, in order) that the search
// identifies: a nominal camera of the field it measured, as `--fov-deg W` of that field gives it.
// Every door that takes a field range (identify, run --from-images, Python's
// starcal.search_fov) finds its camera here, so they find the same one. Nothing when no frame is
// identified; `reason` then holds the last frame's reason.
struct SearchedCamera {
  Sensor sensor;
  FoundField found;
  int frame = -1;  // which of `frames`
};
std::optional<SearchedCamera> searchCamera(const FieldSearch& search, const std::vector<SpotList>& frames,
                                           const std::string& what, std::string* reason = nullptr);

}  // namespace starcal
