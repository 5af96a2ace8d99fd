#pragma once
// A camera whose field of view is not known (`--fov-deg MIN:MAX`, or no camera at all for
// images): the field is found from a frame by the multiscale search (identify.hpp), every shared
// database level of the range searched at once. The identification's focal length then gives
// the field, and the frames go on exactly as if `--fov-deg` had named it.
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

// The range searched when images come with no camera at all: from the narrowest field
// identification supports to a wide lens's.
inline constexpr FieldRange kDefaultSearchedFields{kNarrowestIdentifiedFieldDeg, 60.0};

// The levels a search of `range` takes for frames `width_px` wide: those nearest its ends and
// those between, none narrower than narrowestDatabaseLevel(), widest first. InputError naming
// the supported range when the whole range is narrower than identification supports.
std::vector<int> searchedLevels(const FieldRange& range, int width_px);
// A level's field, degrees across `width_px` (capped at the widest field a camera may have).
double levelFieldDeg(int level, int width_px);

struct FoundField {
  double width_deg = 0.0;  // measured by the identification (its focal length)
  double level_deg = 0.0;  // the field of the level that identified it
  int levels_searched = 0;
};

// Safe to share between threads; the levels' catalogs and databases are loaded once each, and
// serve every frame size and every range.
class FieldSearch {
 public:
  // InputError (as searchedLevels) for a range wholly below what identification supports.
  FieldSearch(FieldRange range, std::string catalog_choice, std::string cache_dir);
  // The field of the camera that took `spots`, or nullopt when no level identifies them (the
  // reason in `reason`).
  std::optional<FoundField> search(const SpotList& spots, std::string* reason = nullptr) const;
  // The frame identified by the search: solved on the level whose window holds its focal
  // length (nominal_camera that level's camera), or the reason none did.
  Identification identify(const SpotList& spots) const;
  const FieldRange& range() const { return range_; }
  // The levels of the range for frames of this size, their databases built or loaded (once for
  // each size).
  const std::vector<FieldLevel>& levelsFor(int width_px, int height_px) const;

 private:
  const PatternDatabase& database(const StarCatalog& catalog, const PatternDatabaseOptions& options) const;
  std::vector<FieldLevel> makeLevels(int width_px, int height_px) const;
  FieldRange range_;
  std::string cache_dir_;
  CatalogShelf catalogs_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::unique_ptr<PatternDatabase>> databases_;
  mutable std::mutex levels_mutex_;
  mutable std::map<std::pair<int, int>, std::unique_ptr<const std::vector<FieldLevel>>> levels_;
};

// A level of the shared set as the cache folder holds it: the file of each catalog it may take
// (which one depends on the frame's height: a level near 7 deg takes the bundled catalog for a
// square frame, the deep one for a flatter frame), there or not yet built.
struct CachedLevelFile {
  std::string catalog;    // "bsc" or "deep"
  std::string file_name;  // in the cache folder; empty for a deep level with no converted deep catalog
  bool present = false;
  std::uint64_t bytes = 0;
};
struct CachedLevel {
  double field_deg = 0.0;  // across the width
  std::vector<CachedLevelFile> files;
  bool built() const;      // one of its files is there
};
// The set of kDefaultSearchedFields, which every camera and search takes its levels from, widest
// first. Nothing in the folder is written: the deep catalog is taken from its converted copy
// there, and without one no deep level can be there either.
std::vector<CachedLevel> cachedLevels(const std::string& cache_dir);
// `starcal cache list`: cacheListing with each level's file labelled, then a line of how much of
// the set is built ("the 1-60 deg set: 30 of 30 levels built, 187.9 MB").
std::string cacheReport(const std::string& cache_dir);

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
