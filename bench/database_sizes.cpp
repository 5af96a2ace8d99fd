// The pattern databases that identify every field from 1 deg to 60 deg: those of the shared
// levels the field search takes (`--fov-deg 1:60`), which every known camera's tolerance takes too.
// Each is built (not read from a cache) and its cache file's size and build time printed; the
// last line is their total on disk. Usage: build/bench/database_sizes [MIN:MAX]
#include <chrono>
#include <cstdio>
#include <set>
#include <string>

#include "starcal/deep_catalog.hpp"
#include "starcal/field_search.hpp"
#include "starcal/identify.hpp"
#include "starcal/sensor.hpp"

int main(int argc, char** argv) {
  using namespace starcal;
  const FieldRange range = *fieldRangeFromString(argc > 1 ? argv[1] : "1:60");
  constexpr int kWidthPx = 3000, kHeightPx = 2000;  // the levels' fields do not depend on the size
  CatalogShelf catalogs(kAutomaticCatalog, defaultPatternCacheDir());
  std::set<std::string> seen;
  double total_mb = 0.0, total_s = 0.0;
  std::printf("%9s %9s %7s %9s %10s %9s %8s\n", "level deg", "edge deg", "catalog", "stars", "patterns", "file MB", "build s");
  for (int level : searchedLevels(range, kWidthPx)) {
    const double field_deg = levelFieldDeg(level, kWidthPx);
    const CameraModel nominal = sensorFromFieldOfView(kWidthPx, kHeightPx, field_deg, "database_sizes").nominal;
    const StarCatalog& catalog = catalogs.forCamera(nominal);
    const PatternDatabaseOptions options = patternOptionsFor(nominal, catalog);
    if (!seen.insert(PatternDatabase::cacheFileName(catalog, options)).second) continue;
    const auto start = std::chrono::steady_clock::now();
    const PatternDatabase database = PatternDatabase::build(catalog, options);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double megabytes = database.fileBytes() / 1e6;
    total_mb += megabytes;
    total_s += seconds;
    std::printf("%9.2f %9.3f %7s %9d %10zu %9.1f %8.2f\n", field_deg, options.max_edge_deg,
                options.nearest_neighbours > 0 ? "deep" : "bsc", database.patternStarCount(), database.size(), megabytes, seconds);
  }
  std::printf("%zu databases for fields %g-%g deg: %.1f MB on disk, built in %.1f s\n", seen.size(), range.min_deg,
              range.max_deg, total_mb, total_s);
}
