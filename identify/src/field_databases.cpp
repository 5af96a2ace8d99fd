// The databases a camera uses: the shared levels of field (kDatabaseLevelStep apart in focal
// length), the one nearest the nominal camera's and those of its tolerance's ends, each built once
// or read from the cache folder. pattern_db.cpp makes one database, pattern_storage.cpp packs,
// stores and reads it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "starcal/cache_folder.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"

namespace starcal {

double databaseLevelFocalWidths(int level) {
  const double twenty_degrees = 0.5 / std::tan(0.5 * 20.0 * kDegToRad);
  return twenty_degrees * std::pow(kDatabaseLevelStep, level);
}

double databaseLevelOf(double focal_widths) {
  return std::log(focal_widths / databaseLevelFocalWidths(0)) / std::log(kDatabaseLevelStep);
}

int narrowestDatabaseLevel() {
  const double narrowest_focal_widths = 0.5 / std::tan(0.5 * kNarrowestIdentifiedFieldDeg * kDegToRad);
  const double window_steps = std::log(1.0 + kLevelScaleWindow) / std::log(kDatabaseLevelStep);
  return static_cast<int>(std::ceil(databaseLevelOf(narrowest_focal_widths) - window_steps));
}

int nearestDatabaseLevel(double focal_widths) {
  return std::min(static_cast<int>(std::lround(databaseLevelOf(focal_widths))), narrowestDatabaseLevel());
}

CameraModel atNearestDatabaseLevel(const CameraModel& camera) {
  const double focal_widths = camera.focal_mm / camera.pitch_mm / camera.width_px;
  CameraModel level = camera;
  level.focal_mm = databaseLevelFocalWidths(nearestDatabaseLevel(focal_widths)) * camera.width_px * camera.pitch_mm;
  return level;
}

void requireIdentifiableField(const CameraModel& nominal, double focal_tolerance) {
  CameraModel widest = nominal;
  widest.focal_mm /= 1.0 + focal_tolerance;
  const double field_deg = fieldOfView(nominal).width_deg, widest_deg = fieldOfView(widest).width_deg;
  // A hair below the limit is the limit written with rounding (a 2 deg sensor file).
  if (widest_deg >= kNarrowestIdentifiedFieldDeg * (1.0 - 1e-4)) return;
  char text[320];
  std::snprintf(text, sizeof text,
                "the camera's field of view, %.3f deg across the width (at most %.3f deg within the focal tolerance of %.0f %%), is "
                "narrower than identification supports (%g deg and wider): its catalogs hold too few stars for a narrower field",
                field_deg, widest_deg, 100.0 * focal_tolerance, kNarrowestIdentifiedFieldDeg);
  throw InputError(text);
}

FieldDatabases::FieldDatabases(const StarCatalog& catalog, const CameraModel& nominal, double focal_tolerance,
                               std::string cache_dir)
    : catalog_(catalog), cache_dir_(std::move(cache_dir)) {
  requireIdentifiableField(nominal, focal_tolerance);
  // The level nearest the nominal field first: every camera takes the shared levels' databases,
  // so that a new camera, or a new guess of one, adds no file to the cache.
  options_.push_back(patternOptionsFor(atNearestDatabaseLevel(nominal), catalog));
  for (double factor : {1.0 + focal_tolerance, 1.0 / (1.0 + focal_tolerance)}) {
    CameraModel other = nominal;
    other.focal_mm *= factor;
    const PatternDatabaseOptions candidate = patternOptionsFor(atNearestDatabaseLevel(other), catalog);
    const bool seen = std::any_of(options_.begin(), options_.end(), [&](const PatternDatabaseOptions& o) {
      return o.max_edge_deg == candidate.max_edge_deg && o.density_radius_deg == candidate.density_radius_deg &&
             o.max_magnitude == candidate.max_magnitude;
    });
    if (!seen) options_.push_back(candidate);
  }
  databases_.resize(options_.size());
}

const PatternDatabase& FieldDatabases::at(int index) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = databases_.at(static_cast<std::size_t>(index));
  if (!slot) slot = std::make_unique<PatternDatabase>(cachedPatternDatabase(catalog_, options_[index], cache_dir_));
  return *slot;
}

std::string defaultPatternCacheDir() {
  if (const char* dir = std::getenv("STARCAL_CACHE_DIR")) return dir;
  if (const char* dir = std::getenv("XDG_CACHE_HOME"); dir && *dir) return std::string(dir) + "/starcal";
  if (const char* home = std::getenv("HOME"); home && *home) return std::string(home) + "/.cache/starcal";
  return "";
}

PatternDatabase cachedPatternDatabase(const StarCatalog& catalog, const PatternDatabaseOptions& options,
                                      const std::string& cache_dir, bool* loaded) {
  if (loaded) *loaded = false;
  if (cache_dir.empty()) return PatternDatabase::build(catalog, options);
  const std::string path = joinPath(cache_dir, PatternDatabase::cacheFileName(catalog, options));
  const std::uint64_t limit = cacheLimitBytes();  // a bad limit is told before the work, not swallowed below
  if (auto db = PatternDatabase::load(path, catalog, options)) {
    keepWhileRunning(path);  // in use: eviction spares it
    if (loaded) *loaded = true;
    return std::move(*db);
  }
  PatternDatabase db = PatternDatabase::build(catalog, options);
  try {
    std::error_code error;
    std::filesystem::create_directories(cache_dir, error);
    db.save(path, catalog);
    evictOldestBeyond(cache_dir, limit, path);
  } catch (const OutputError& error) {
    // A cache that cannot be written costs a rebuild on every run, nothing else: said, not fatal.
    warnCacheNotWritten(cache_dir, "the pattern database", error.problem());
  } catch (const std::exception& error) {
    warnCacheNotWritten(cache_dir, "the pattern database", error.what());
  }
  return db;
}

}  // namespace starcal
