#pragma once
// Which catalog a camera's field needs, and the deep one it may need.
//
// The bundled Bright Star Catalogue (HR numbers, complete to about V 6.5) fills every field of
// 8 deg and wider. Narrower fields get the deep catalog: Hipparcos and Tycho-2 stars to V 10.5
// (HIP numbers where the star has one) from Debian's stellarium-data package, read at run time
// (GPL data: never copied into starcal) and converted at first use into a compact cached file.
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "starcal/camera.hpp"
#include "starcal/catalog.hpp"
#include "starcal/types.hpp"

namespace starcal {

// What --catalog may name besides a CSV file of the bundled format.
inline constexpr char kAutomaticCatalog[] = "auto";  // by the field: bsc when it fills it, else deep
inline constexpr char kBundledCatalog[] = "bsc";
inline constexpr char kDeepCatalog[] = "deep";

// A field is filled by a catalog holding this many of its stars, to the depth patterns are made
// of, on average: fewer leave too few four-star patterns (the identifier refuses such a field).
inline constexpr double kMinCatalogStarsPerField = 8.0;
// The bundled catalog's pattern and verification depth: it is complete to about V 6.5.
inline constexpr double kBundledCatalogDepth = 6.5;
// The deep catalog's depth: Stellarium's Tycho-2 file ends at V 10.5.
inline constexpr double kDeepCatalogDepth = 10.5;

// The folder of Stellarium's star files: $STARCAL_STELLARIUM_STARS, else Debian's
// /usr/share/stellarium/stars/default.
std::string stellariumStarsDir();

// The deep catalog, from the cache file in cache_dir when it is there and intact (its checksum and
// the source files' fingerprint agree), else read from the Stellarium files and stored there
// (no cache when cache_dir is empty or not writable). Throws InputError naming the folder and
// how to install it when the files are missing.
StarCatalog loadDeepCatalog(const std::string& cache_dir, const std::string& source_dir = stellariumStarsDir());
// The deep catalog only as cache_dir's converted copy holds it (intact, of these source files):
// nothing is read from the Stellarium files nor written. nullopt when there is no such copy.
std::optional<StarCatalog> cachedDeepCatalog(const std::string& cache_dir, const std::string& source_dir = stellariumStarsDir());

// The bundled catalog (assets/catalog/bsc5.csv) with proper motions. Its source copy has none, so
// each HR star gets its Hipparcos proper motion through stellarium-data's cross-identification
// (cross-id.dat: HR -> HIP; hip_pm.dat: HIP -> mas/yr), read at run time like the deep catalog
// and kept converted in cache_dir. Without those files the stars stay at their J2000.0 positions,
// and properMotionSource() says so.
// Whether a loader may store what it converted in the cache folder (never: `starcal cache list`
// looks at the folder without changing it).
enum class CacheWrites { kStore, kNever };
StarCatalog loadBundledCatalog(const std::string& cache_dir, const std::string& source_dir = stellariumStarsDir(),
                               CacheWrites writes = CacheWrites::kStore);

// A catalog file: the bundled one (by path) through loadBundledCatalog, any other CSV as it is.
StarCatalog loadCatalogFile(const std::string& path, const std::string& cache_dir);

// Mean number of stars no fainter than max_magnitude in a field of the camera's size.
double catalogStarsPerField(const StarCatalog& catalog, const CameraModel& camera, double max_magnitude);

// Whether the bundled catalog fills the camera's field (kMinCatalogStarsPerField to V 6.5).
bool bundledCatalogFills(const StarCatalog& bundled, const CameraModel& camera);

// What `choice` stands for with this camera: the bundled catalog's path, "deep", or the CSV path
// given ("bsc" and "auto" become the bundled path when that is the catalog they mean).
std::string resolvedCatalogChoice(const std::string& choice, const CameraModel& camera);

// The catalog `choice` names for this camera: "auto", "bsc", "deep" or a CSV path.
StarCatalog catalogFor(const std::string& choice, const CameraModel& camera, const std::string& cache_dir);

// What `choice` stands for with identifications already made: "auto" is "deep" when they were
// made with the deep catalog (their star_catalog, or a match naming a deep-catalog star), else
// the bundled catalog's path.
std::string resolvedCatalogChoice(const std::string& choice, const std::vector<Identification>& identifications);


// The catalogs a batch of frames of several cameras needs, each loaded once, when first needed.
// Safe to share between threads.
class CatalogShelf {
 public:
  CatalogShelf(std::string choice, std::string cache_dir);
  CatalogShelf(const CatalogShelf&) = delete;
  CatalogShelf& operator=(const CatalogShelf&) = delete;
  const StarCatalog& forCamera(const CameraModel& camera) const;

 private:
  std::string choice_, cache_dir_;
  mutable std::mutex mutex_;
  mutable std::unique_ptr<StarCatalog> bundled_, deep_, given_;
};

// The depth (V) a catalog is used to for a field: patterns and verification stars to the
// magnitude at which the field holds about 30 of its stars on average (in steps of 0.25 mag),
// never shallower than V 6.5 nor deeper than the catalog is complete. The bundled catalog is
// used to V 6.5, except in a field so wide that it holds more than kMostStarsPerField stars to
// that depth (a fisheye: 5 000 in 180 deg, by its solid angle): there to where it holds that
// many, in steps of 0.25 mag, so that the stars verified are about those a frame's spot list
// (detect's 2000 at most) can hold.
inline constexpr double kMostStarsPerField = 1000.0;
double catalogDepthFor(const StarCatalog& catalog, const CameraModel& camera);

}  // namespace starcal
