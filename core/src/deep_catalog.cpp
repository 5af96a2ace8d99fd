#include "starcal/deep_catalog.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <charconv>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <string_view>
#include <unordered_map>
#include <unordered_set>

#include "starcal/cache_folder.hpp"
#include "starcal/checksum.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/stellarium_stars.hpp"

namespace starcal {
namespace {

constexpr double kSkySquareDegrees = 41252.96;
constexpr char kCacheMagic[8] = {'S', 'C', 'D', 'E', 'E', 'P', 'C', '\n'};
// Bump when the record layout, its checksum or the way stars are chosen from the source changes.
// 2: the pattern cache's checksum (starcal/checksum.hpp) instead of one of its own.
constexpr std::uint32_t kCacheVersion = 2;

// One star of the cache file, fixed width and little-endian as the machine writes it.
struct CachedStar {
  std::int64_t number;
  std::uint8_t catalogue;
  std::uint8_t padding[3];
  float vmag;
  double ra_deg, dec_deg;
  float pm_ra_mas_per_year, pm_dec_mas_per_year;
};
static_assert(sizeof(CachedStar) == 40);

std::string readBinaryFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return {};
  std::string bytes(static_cast<std::size_t>(std::max<std::streamoff>(0, in.tellg())), '\0');
  in.seekg(0);
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!in) return {};
  return bytes;
}

// The Stellarium star files (stars_<level>_*.cat) in the folder, sorted by name.
std::vector<std::string> sourceFiles(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(dir, error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("stars_", 0) == 0 && name.size() > 4 && name.compare(name.size() - 4, 4, ".cat") == 0 &&
        name.find("hip") == std::string::npos) {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The source files as one fingerprint of their names, sizes and modification times (as make
// judges a file; hashing their 9 MB took longer than reading the cache): a cache made from other
// files, or from these before a package upgrade, is never used.
std::uint64_t sourceFingerprint(const std::vector<std::string>& files) {
  PayloadChecksum checksum;
  checksum.add(&kCacheVersion, sizeof kCacheVersion);
  for (const auto& file : files) {
    const std::string name = std::filesystem::path(file).filename().string();
    std::error_code error;
    const std::uint64_t size = std::filesystem::file_size(file, error);
    const auto modified = std::filesystem::last_write_time(file, error).time_since_epoch().count();
    checksum.add(name.data(), name.size());
    checksum.add(&size, sizeof size);
    checksum.add(&modified, sizeof modified);
  }
  return checksum.value();
}

// A HIP number names one star: Stellarium gives the components of some double stars a record each
// under their system's HIP number (6 513 numbers at V <= 10.5). The first record (the brightest
// file's) keeps the number; the others are named by their record, so that no id means two stars.
std::vector<CatalogStar> starsFromStellarium(const std::string& dir) {
  std::vector<CatalogStar> stars;
  std::unordered_set<std::int32_t> named;
  for (const StellariumStar& source : readStellariumStars(dir, kDeepCatalogDepth)) {
    CatalogStar star;
    const int level = std::clamp(source.level, 0, 8);
    const bool hip = source.hip > 0 && named.insert(source.hip).second;
    star.id = hip ? StarId{Catalogue::kHIP, source.hip}
                  : StarId{Catalogue::kStellarium, level * kStellariumLevelStride + source.record};
    star.ra_deg = source.ra_deg;
    star.dec_deg = source.dec_deg;
    star.vmag = source.vmag;
    star.pm_ra_mas_per_year = source.pm_ra_mas_per_year;
    star.pm_dec_mas_per_year = source.pm_dec_mas_per_year;
    stars.push_back(std::move(star));
  }
  return stars;
}

// A cache file of fixed-size records: magic, version, the source files' fingerprint, the record
// count and a payload checksum, then the records as the machine lays them out.
template <class Record>
std::string recordFileBytes(const char (&magic)[8], std::uint32_t version, std::uint64_t fingerprint,
                            const std::vector<Record>& records) {
  PayloadChecksum payload;
  payload.add(records.data(), records.size() * sizeof(Record));
  const std::uint64_t count = records.size(), checksum = payload.value();
  std::string bytes(magic, sizeof magic);
  auto append = [&](const void* data, std::size_t size) { bytes.append(static_cast<const char*>(data), size); };
  append(&version, sizeof version);
  append(&fingerprint, sizeof fingerprint);
  append(&count, sizeof count);
  append(&checksum, sizeof checksum);
  append(records.data(), records.size() * sizeof(Record));
  return bytes;
}

// The records of such a file, or nothing for a missing, damaged, older or other-source one.
template <class Record>
std::optional<std::vector<Record>> recordsFromFile(const std::string& path, const char (&magic)[8], std::uint32_t version,
                                                   std::uint64_t fingerprint) {
  constexpr std::size_t kHeaderBytes = sizeof magic + 4 + 8 + 8 + 8;
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) return std::nullopt;
  const std::string bytes = readBinaryFile(path);
  if (bytes.size() < kHeaderBytes || std::memcmp(bytes.data(), magic, sizeof magic) != 0) return std::nullopt;
  std::uint32_t stored_version;
  std::uint64_t stored_fingerprint, count, checksum;
  std::size_t offset = sizeof magic;
  for (auto [out, size] : {std::pair<void*, std::size_t>{&stored_version, 4}, {&stored_fingerprint, 8}, {&count, 8}, {&checksum, 8}}) {
    std::memcpy(out, bytes.data() + offset, size);
    offset += size;
  }
  if (stored_version != version || stored_fingerprint != fingerprint || count > bytes.size() / sizeof(Record) ||
      kHeaderBytes + count * sizeof(Record) != bytes.size()) {
    return std::nullopt;
  }
  PayloadChecksum payload;
  payload.add(bytes.data() + kHeaderBytes, count * sizeof(Record));
  if (payload.value() != checksum) return std::nullopt;
  std::vector<Record> records(count);
  std::memcpy(records.data(), bytes.data() + kHeaderBytes, count * sizeof(Record));
  return records;
}

std::string cacheBytes(const std::vector<CatalogStar>& stars, std::uint64_t fingerprint) {
  std::vector<CachedStar> records(stars.size());
  for (std::size_t i = 0; i < stars.size(); ++i) {
    const CatalogStar& s = stars[i];
    CachedStar& r = records[i];
    std::memset(&r, 0, sizeof r);
    r.number = s.id.number;
    r.catalogue = static_cast<std::uint8_t>(s.id.catalogue);
    r.vmag = static_cast<float>(s.vmag);
    r.ra_deg = s.ra_deg;
    r.dec_deg = s.dec_deg;
    r.pm_ra_mas_per_year = static_cast<float>(s.pm_ra_mas_per_year);
    r.pm_dec_mas_per_year = static_cast<float>(s.pm_dec_mas_per_year);
  }
  return recordFileBytes(kCacheMagic, kCacheVersion, fingerprint, records);
}

// The stars of a cache file, or nothing for a missing, damaged, older or other-source file.
std::optional<std::vector<CatalogStar>> starsFromCache(const std::string& path, std::uint64_t fingerprint) {
  const auto records = recordsFromFile<CachedStar>(path, kCacheMagic, kCacheVersion, fingerprint);
  if (!records) return std::nullopt;
  std::vector<CatalogStar> stars;
  stars.reserve(records->size());
  for (const CachedStar& r : *records) {
    if (r.catalogue > static_cast<std::uint8_t>(Catalogue::kStellarium)) return std::nullopt;
    CatalogStar& star = stars.emplace_back();
    star.id = {static_cast<Catalogue>(r.catalogue), r.number};
    star.vmag = r.vmag;
    star.ra_deg = r.ra_deg;
    star.dec_deg = r.dec_deg;
    star.pm_ra_mas_per_year = r.pm_ra_mas_per_year;
    star.pm_dec_mas_per_year = r.pm_dec_mas_per_year;
  }
  return stars;
}

// The stars as the cache stores them (float magnitudes and motions), so that a catalog read from
// the source and one read from the cache are the same to the bit, and so are their databases.
void roundAsCached(std::vector<CatalogStar>& stars) {
  for (auto& s : stars) {
    s.vmag = static_cast<float>(s.vmag);
    s.pm_ra_mas_per_year = static_cast<float>(s.pm_ra_mas_per_year);
    s.pm_dec_mas_per_year = static_cast<float>(s.pm_dec_mas_per_year);
  }
}

// The pinhole field (width x height, square degrees) as a share of the whole sky. A fisheye's
// by its solid angle, its distortion left out: the detector in the equidistant plane, each
// element of it dA / f^2 seeing sin(theta) / theta as much sky (a 180 deg square field sees 0.64
// of the sky, not its 180 x 180 square degrees' 0.79).
double fieldShareOfSky(const CameraModel& camera) {
  const FieldOfView fov = fieldOfView(camera);
  if (isPinhole(camera.distortion_model)) return fov.width_deg * fov.height_deg / kSkySquareDegrees;
  constexpr int kSteps = 128;
  const double half_w = 0.5 * fov.width_deg * kDegToRad, half_h = 0.5 * fov.height_deg * kDegToRad;
  double steradians = 0.0;
  for (int j = 0; j < kSteps; ++j) {
    for (int i = 0; i < kSteps; ++i) {
      const double theta = std::hypot(half_w * (2.0 * (i + 0.5) / kSteps - 1.0), half_h * (2.0 * (j + 0.5) / kSteps - 1.0));
      steradians += (theta > 0.0 ? std::sin(theta) / theta : 1.0) * (4.0 * half_w * half_h) / (kSteps * kSteps);
    }
  }
  return steradians / (4.0 * kPi);
}

std::string deepDescription() { return "deep (Hipparcos + Tycho-2 to V 10.5, Stellarium)"; }
constexpr char kDeepMotions[] = "Hipparcos and Tycho-2's, from stellarium-data's star files";

// Writes a cache file whole or not at all; a cache that cannot be written costs time on the next
// call, nothing else.
// A cache that cannot be written costs a conversion on every run, nothing else: said once, not
// fatal. `what` names the file for that line ("the deep catalog").
void storeInCache(const std::string& cache_dir, const std::string& path, const std::string& bytes, const std::string& what) {
  const std::uint64_t limit = cacheLimitBytes();  // a bad limit is told, not swallowed below
  try {
    std::error_code error;
    std::filesystem::create_directories(cache_dir, error);
    writeAtomicallyWith(path, [&](const std::string& temporary) {
      FileWriter file(temporary, path);
      file.write(bytes.data(), bytes.size());
      file.finish(Durability::kLater);
    });
    evictOldestBeyond(cache_dir, limit, path);
  } catch (const OutputError& error) {
    warnCacheNotWritten(cache_dir, what, error.problem());
  } catch (const std::exception& error) {
    warnCacheNotWritten(cache_dir, what, error.what());
  }
}

// ---- Proper motions for the bundled catalog ----------------------------------------------------
// Its source copy (xplanet's BSC) has none. Each HR star gets its Hipparcos proper motion through
// Stellarium's cross-identification: cross-id.dat (HIP, component, SAO, HD, HR) and hip_pm.dat (HIP,
// pmRA cos dec, pmDec in mas/yr), read at run time like the deep catalog and kept converted in
// the cache (reading the 4.4 MB of text took longer than a one-frame identify).

constexpr char kMotionsMagic[8] = {'S', 'C', 'B', 'S', 'C', 'P', 'M', '\n'};
constexpr std::uint32_t kMotionsVersion = 1;

struct HrMotion {
  std::int32_t hr;
  float pm_ra_mas_per_year, pm_dec_mas_per_year;
};
static_assert(sizeof(HrMotion) == 12);

// The tab-separated fields of each line that is not a comment.
template <class Visit>
void forEachTabbedLine(const std::string& text, Visit visit) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + start, end - start);
    start = end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line.front() == '#') continue;
    fields.clear();
    for (std::size_t from = 0;;) {
      const std::size_t tab = line.find('\t', from);
      fields.push_back(line.substr(from, tab == std::string_view::npos ? std::string_view::npos : tab - from));
      if (tab == std::string_view::npos) break;
      from = tab + 1;
    }
    visit(fields);
  }
}

template <class T>
bool parsed(std::string_view field, T& value) {
  const auto [end, error] = std::from_chars(field.data(), field.data() + field.size(), value);
  return error == std::errc() && end == field.data() + field.size();
}

// Each HR star's Hipparcos motion, by HR number (the first HIP number a HR number is given).
std::vector<HrMotion> motionsFromStellarium(const std::string& cross_id_path, const std::string& hip_pm_path) {
  std::unordered_map<std::int32_t, std::pair<float, float>> motion_of_hip;
  forEachTabbedLine(readTextFile(hip_pm_path), [&](const std::vector<std::string_view>& f) {
    std::int32_t hip = 0;
    double pm_ra = 0.0, pm_dec = 0.0;
    if (f.size() >= 3 && parsed(f[0], hip) && parsed(f[1], pm_ra) && parsed(f[2], pm_dec)) {
      motion_of_hip.emplace(hip, std::pair<float, float>{static_cast<float>(pm_ra), static_cast<float>(pm_dec)});
    }
  });
  std::map<std::int32_t, std::int32_t> hip_of_hr;
  forEachTabbedLine(readTextFile(cross_id_path), [&](const std::vector<std::string_view>& f) {
    std::int32_t hip = 0, hr = 0;
    // HIP, component letter (A, B, or none), SAO, HD, HR.
    if (f.size() >= 5 && parsed(f[0], hip) && parsed(f[4], hr) && hr > 0) hip_of_hr.emplace(hr, hip);
  });
  std::vector<HrMotion> motions;
  for (const auto& [hr, hip] : hip_of_hr) {
    if (const auto found = motion_of_hip.find(hip); found != motion_of_hip.end()) {
      motions.push_back({hr, found->second.first, found->second.second});
    }
  }
  return motions;
}

std::string bundledOrCsv(const std::string& choice) { return choice == kBundledCatalog ? defaultCatalogPath() : choice; }

bool isBundledCatalog(const std::string& path) {
  std::error_code error;
  return path == defaultCatalogPath() || std::filesystem::equivalent(path, defaultCatalogPath(), error);
}

}  // namespace

std::string stellariumStarsDir() {
  if (const char* dir = std::getenv("STARCAL_STELLARIUM_STARS"); dir && *dir) return dir;
  return "/usr/share/stellarium/stars/default";
}

namespace {

std::string deepCacheName(std::uint64_t fingerprint) {
  char name[64];
  std::snprintf(name, sizeof name, "deep-catalog-v%u-%016llx.bin", kCacheVersion, static_cast<unsigned long long>(fingerprint));
  return name;
}

}  // namespace

std::optional<StarCatalog> cachedDeepCatalog(const std::string& cache_dir, const std::string& source_dir) {
  const std::vector<std::string> files = sourceFiles(source_dir);
  if (files.empty() || cache_dir.empty()) return std::nullopt;
  const std::uint64_t fingerprint = sourceFingerprint(files);
  auto cached = starsFromCache(joinPath(cache_dir, deepCacheName(fingerprint)), fingerprint);
  if (!cached) return std::nullopt;
  return StarCatalog(std::move(*cached), deepDescription(), kDeepCatalogDepth, kDeepMotions);
}

StarCatalog loadDeepCatalog(const std::string& cache_dir, const std::string& source_dir) {
  const std::vector<std::string> files = sourceFiles(source_dir);
  if (files.empty()) {
    throw InputError(source_dir + ": no Stellarium star files (stars_*.cat) for the deep catalog a field narrower "
                     "than about 7 deg needs: install them with 'apt-get install stellarium-data', or set "
                     "STARCAL_STELLARIUM_STARS to their folder");
  }
  const std::uint64_t fingerprint = sourceFingerprint(files);
  const std::string path = cache_dir.empty() ? "" : joinPath(cache_dir, deepCacheName(fingerprint));
  if (!path.empty()) {
    if (auto cached = starsFromCache(path, fingerprint)) {
      return StarCatalog(std::move(*cached), deepDescription(), kDeepCatalogDepth, kDeepMotions);
    }
  }
  std::vector<CatalogStar> stars = starsFromStellarium(source_dir);
  roundAsCached(stars);
  if (!path.empty()) storeInCache(cache_dir, path, cacheBytes(stars, fingerprint), "the deep catalog");
  return StarCatalog(std::move(stars), deepDescription(), kDeepCatalogDepth, kDeepMotions);
}

StarCatalog loadBundledCatalog(const std::string& cache_dir, const std::string& source_dir, CacheWrites writes) {
  const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  const std::string cross_id = joinPath(source_dir, "cross-id.dat"), hip_pm = joinPath(source_dir, "hip_pm.dat");
  std::error_code error;
  if (!std::filesystem::is_regular_file(cross_id, error) || !std::filesystem::is_regular_file(hip_pm, error)) {
    return StarCatalog(bundled.stars(), bundled.description(), kBundledCatalogDepth,
                       "none: " + source_dir + " holds no cross-id.dat and hip_pm.dat (apt-get install stellarium-data), "
                       "so the BSC stars stay at their J2000.0 positions");
  }
  const std::uint64_t fingerprint = sourceFingerprint({cross_id, hip_pm});
  char name[64];
  std::snprintf(name, sizeof name, "bsc-motions-v%u-%016llx.bin", kMotionsVersion, static_cast<unsigned long long>(fingerprint));
  const std::string path = cache_dir.empty() ? "" : joinPath(cache_dir, name);
  std::optional<std::vector<HrMotion>> motions =
      path.empty() ? std::nullopt : recordsFromFile<HrMotion>(path, kMotionsMagic, kMotionsVersion, fingerprint);
  if (!motions) {
    motions = motionsFromStellarium(cross_id, hip_pm);
    if (!path.empty() && writes == CacheWrites::kStore) storeInCache(cache_dir, path, recordFileBytes(kMotionsMagic, kMotionsVersion, fingerprint, *motions),
                                    "the bundled catalog's proper motions");
  }
  std::vector<CatalogStar> stars = bundled.stars();
  int moved = 0;
  for (CatalogStar& star : stars) {
    const auto found = std::lower_bound(motions->begin(), motions->end(), star.id.number,
                                        [](const HrMotion& m, std::int64_t hr) { return m.hr < hr; });
    if (found == motions->end() || found->hr != star.id.number) continue;
    star.pm_ra_mas_per_year = found->pm_ra_mas_per_year;
    star.pm_dec_mas_per_year = found->pm_dec_mas_per_year;
    ++moved;
  }
  char source[160];
  std::snprintf(source, sizeof source, "Hipparcos, through stellarium-data's cross-id.dat and hip_pm.dat (%d of %zu stars)",
                moved, stars.size());
  return StarCatalog(std::move(stars), bundled.description(), kBundledCatalogDepth, source);
}

StarCatalog loadCatalogFile(const std::string& path, const std::string& cache_dir) {
  return isBundledCatalog(path) ? loadBundledCatalog(cache_dir) : StarCatalog::load(path);
}

double catalogStarsPerField(const StarCatalog& catalog, const CameraModel& camera, double max_magnitude) {
  return static_cast<double>(catalog.countToMagnitude(max_magnitude)) * fieldShareOfSky(camera);
}

bool bundledCatalogFills(const StarCatalog& bundled, const CameraModel& camera) {
  return catalogStarsPerField(bundled, camera, kBundledCatalogDepth) >= kMinCatalogStarsPerField;
}

std::string resolvedCatalogChoice(const std::string& choice, const CameraModel& camera) {
  if (choice == kDeepCatalog) return kDeepCatalog;
  if (choice != kAutomaticCatalog) return bundledOrCsv(choice);
  return bundledCatalogFills(StarCatalog::load(defaultCatalogPath()), camera) ? defaultCatalogPath() : kDeepCatalog;
}

StarCatalog catalogFor(const std::string& choice, const CameraModel& camera, const std::string& cache_dir) {
  if (choice == kDeepCatalog) return loadDeepCatalog(cache_dir);
  if (choice != kAutomaticCatalog) return loadCatalogFile(bundledOrCsv(choice), cache_dir);
  StarCatalog bundled = loadBundledCatalog(cache_dir);
  if (bundledCatalogFills(bundled, camera)) return bundled;
  return loadDeepCatalog(cache_dir);
}

std::string resolvedCatalogChoice(const std::string& choice, const std::vector<Identification>& identifications) {
  if (choice != kAutomaticCatalog) return resolvedCatalogChoice(choice, CameraModel{});
  for (const auto& id : identifications) {
    if (id.star_catalog.rfind("deep", 0) == 0) return kDeepCatalog;
    for (const auto& match : id.matches) {
      if (match.catalog_id.catalogue != Catalogue::kHR) return kDeepCatalog;
    }
  }
  return defaultCatalogPath();
}


CatalogShelf::CatalogShelf(std::string choice, std::string cache_dir)
    : choice_(std::move(choice)), cache_dir_(std::move(cache_dir)) {}

const StarCatalog& CatalogShelf::forCamera(const CameraModel& camera) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto loaded = [](std::unique_ptr<StarCatalog>& slot, auto load) -> const StarCatalog& {
    if (!slot) slot = std::make_unique<StarCatalog>(load());
    return *slot;
  };
  if (choice_ == kDeepCatalog) return loaded(deep_, [&] { return loadDeepCatalog(cache_dir_); });
  if (choice_ != kAutomaticCatalog) return loaded(given_, [&] { return loadCatalogFile(bundledOrCsv(choice_), cache_dir_); });
  const StarCatalog& bundled = loaded(bundled_, [&] { return loadBundledCatalog(cache_dir_); });
  if (bundledCatalogFills(bundled, camera)) return bundled;
  return loaded(deep_, [&] { return loadDeepCatalog(cache_dir_); });
}

double catalogDepthFor(const StarCatalog& catalog, const CameraModel& camera) {
  constexpr double kStarsPerFieldWanted = 30.0;
  const double deepest = catalog.completeToMagnitude();
  if (deepest <= kBundledCatalogDepth) {
    double depth = kBundledCatalogDepth;
    while (depth > 2.0 && catalogStarsPerField(catalog, camera, depth) > kMostStarsPerField) depth -= 0.25;
    return depth;
  }
  for (double depth = kBundledCatalogDepth; depth < deepest; depth += 0.25) {
    if (catalogStarsPerField(catalog, camera, depth) >= kStarsPerFieldWanted) return depth;
  }
  return deepest;
}

}  // namespace starcal
