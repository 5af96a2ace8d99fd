#include "starcal/field_search.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "starcal/cache_folder.hpp"
#include "starcal/camera.hpp"
#include "starcal/error.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

double focalPxForField(double width_deg, int width_px) { return 0.5 * width_px / std::tan(0.5 * width_deg * kDegToRad); }
double fieldForFocalPx(double focal_px, int width_px) { return 2.0 * std::atan(0.5 * width_px / focal_px) * kRadToDeg; }

}  // namespace

std::optional<FieldRange> fieldRangeFromString(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) return std::nullopt;
  FieldRange range;
  char* end = nullptr;
  range.min_deg = std::strtod(text.c_str(), &end);
  const bool min_ok = end == text.c_str() + colon;
  range.max_deg = std::strtod(text.c_str() + colon + 1, &end);
  const bool max_ok = colon + 1 < text.size() && *end == '\0';
  if (!min_ok || !max_ok || !(range.min_deg >= 0.5) || !(range.max_deg <= kWidestFieldOfViewDeg) || !(range.min_deg < range.max_deg)) {
    char limit[32];
    std::snprintf(limit, sizeof limit, "%g", kWidestFieldOfViewDeg);
    throw InputError("--fov-deg: '" + text + "' is neither a field of view W nor a range MIN:MAX with 0.5 <= MIN < MAX <= " + limit + " (deg)");
  }
  return range;
}

double levelFieldDeg(int level, int width_px) {
  return std::min(fieldForFocalPx(databaseLevelFocalWidths(level) * width_px, width_px), kWidestFieldOfViewDeg);
}

std::vector<int> searchedLevels(const FieldRange& range, int width_px) {
  // A hair below the limit is the limit written with rounding.
  if (range.max_deg < kNarrowestIdentifiedFieldDeg * (1.0 - 1e-4)) {
    char text[200];
    std::snprintf(text, sizeof text, "--fov-deg %g:%g: the whole range is narrower than identification supports (%g deg and wider)",
                  range.min_deg, range.max_deg, kNarrowestIdentifiedFieldDeg);
    throw InputError(text);
  }
  // The narrowest level's window takes the narrowest field identified; a range reaching below it
  // searches the fields the levels hold.
  const double shortest = focalPxForField(range.max_deg, width_px) / width_px;
  const double longest = focalPxForField(range.min_deg, width_px) / width_px;
  return databaseLevelsBetween(shortest, longest);
}

FieldSearch::FieldSearch(FieldRange range, std::string catalog_choice, std::string cache_dir)
    : range_(range), cache_dir_(cache_dir), catalogs_(std::move(catalog_choice), std::move(cache_dir)) {
  searchedLevels(range_, 1);  // a range below what identification supports is refused before any work
}

const PatternDatabase& FieldSearch::database(const StarCatalog& catalog, const PatternDatabaseOptions& options) const {
  const std::string key = PatternDatabase::cacheFileName(catalog, options);
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = databases_[key];
  if (!slot) slot = std::make_unique<PatternDatabase>(cachedPatternDatabase(catalog, options, cache_dir_));
  return *slot;
}

const std::vector<FieldLevel>& FieldSearch::levelsFor(int width_px, int height_px) const {
  std::lock_guard<std::mutex> lock(levels_mutex_);
  auto& slot = levels_[{width_px, height_px}];
  if (!slot) slot = std::make_unique<const std::vector<FieldLevel>>(makeLevels(width_px, height_px));
  return *slot;
}

std::vector<FieldLevel> FieldSearch::makeLevels(int width_px, int height_px) const {
  std::vector<FieldLevel> levels;
  for (int level : searchedLevels(range_, width_px)) {
    FieldLevel searched;
    searched.level = level;
    searched.nominal = sensorFromFieldOfView(width_px, height_px, levelFieldDeg(level, width_px), "--fov-deg").nominal;
    searched.catalog = &catalogs_.forCamera(searched.nominal);
    searched.database = &database(*searched.catalog, patternOptionsFor(searched.nominal, *searched.catalog));
    searched.options = levelIdentifyOptions(searched.nominal, *searched.catalog);
    levels.push_back(std::move(searched));
  }
  return levels;
}

Identification FieldSearch::identify(const SpotList& spots) const {
  return identifyAcrossLevels(spots, levelsFor(spots.width_px, spots.height_px), ParitySearch::kToldThenMirrored);
}

std::optional<FoundField> FieldSearch::search(const SpotList& spots, std::string* reason) const {
  const Identification id = identify(spots);
  if (reason) *reason = id.reason;
  if (!id.solved) return std::nullopt;
  FoundField found;
  found.levels_searched = static_cast<int>(levelsFor(spots.width_px, spots.height_px).size());  // as identify() took them
  found.level_deg = fieldOfView(*id.nominal_camera).width_deg;
  found.width_deg = fieldForFocalPx(id.nominal_camera->focal_mm / id.nominal_camera->pitch_mm * id.focal_scale, spots.width_px);
  return found;
}

bool CachedLevel::built() const {
  return std::any_of(files.begin(), files.end(), [](const CachedLevelFile& file) { return file.present; });
}

std::vector<CachedLevel> cachedLevels(const std::string& cache_dir) {
  requireCacheFolder(cache_dir);
  constexpr int kWidth = 1024;  // the levels' fields are the same at every pixel count
  // Read only: a listing changes nothing in the folder.
  const StarCatalog bundled = loadBundledCatalog(cache_dir, stellariumStarsDir(), CacheWrites::kNever);
  std::optional<std::optional<StarCatalog>> deep;  // looked for once, at the first deep level
  std::vector<CachedLevel> levels;
  for (int level : searchedLevels(kDefaultSearchedFields, kWidth)) {
    CachedLevel cached;
    cached.field_deg = levelFieldDeg(level, kWidth);
    // A square frame and one of 2:1, the tallest and the flattest usual: the catalog is chosen by
    // the stars the whole frame holds.
    for (int height : {kWidth, kWidth / 2}) {
      const CameraModel camera = sensorFromFieldOfView(kWidth, height, cached.field_deg, "level").nominal;
      CachedLevelFile file;
      const bool needs_deep = !bundledCatalogFills(bundled, camera);  // as CatalogShelf chooses
      file.catalog = needs_deep ? kDeepCatalog : kBundledCatalog;
      const bool seen = std::any_of(cached.files.begin(), cached.files.end(), [&](const CachedLevelFile& f) { return f.catalog == file.catalog; });
      if (seen) continue;
      if (needs_deep && !deep) deep = cachedDeepCatalog(cache_dir);
      if (!needs_deep || *deep) {
        const StarCatalog& catalog = needs_deep ? **deep : bundled;
        file.file_name = PatternDatabase::cacheFileName(catalog, patternOptionsFor(camera, catalog));
        std::error_code error;
        const std::filesystem::path path = std::filesystem::path(cache_dir) / file.file_name;
        file.present = std::filesystem::is_regular_file(path, error);
        if (file.present) file.bytes = std::filesystem::file_size(path, error);
      }
      cached.files.push_back(file);
    }
    levels.push_back(cached);
  }
  return levels;
}

std::string cacheReport(const std::string& cache_dir) {
  const std::vector<CachedLevel> levels = cachedLevels(cache_dir);
  std::map<std::string, std::string> labels;
  int built = 0;
  std::uint64_t bytes = 0;
  char text[200];
  for (const CachedLevel& level : levels) {
    for (const CachedLevelFile& file : level.files) {
      std::snprintf(text, sizeof text, "level of %.2f deg, %s catalog", level.field_deg, file.catalog.c_str());
      if (!file.file_name.empty()) labels[file.file_name] = text;
      bytes += file.bytes;
    }
    built += level.built() ? 1 : 0;
  }
  std::snprintf(text, sizeof text, "the %g-%g deg set that every camera and search takes: %d of %zu levels built, %.1f MB%s\n",
                kDefaultSearchedFields.min_deg, kDefaultSearchedFields.max_deg, built, levels.size(), bytes / 1e6,
                built == static_cast<int>(levels.size()) ? "" : " (the others are built when a camera or search first needs them)");
  return cacheListing(cache_dir, labels) + text;
}

std::optional<SearchedCamera> searchCamera(const FieldSearch& search, const std::vector<SpotList>& frames,
                                           const std::string& what, std::string* reason) {
  if (reason) *reason = "no frame";
  for (std::size_t k = 0; k < frames.size() && k < static_cast<std::size_t>(kFieldSearchFrames); ++k) {
    if (const auto found = search.search(frames[k], reason)) {
      return SearchedCamera{sensorFromFieldOfView(frames[k].width_px, frames[k].height_px, found->width_deg, what), *found,
                            static_cast<int>(k)};
    }
  }
  return std::nullopt;
}

}  // namespace starcal
