#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "starcal/cache_folder.hpp"
#include "starcal/checksum.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/parallel.hpp"

namespace starcal {
namespace {

// Bump when the file layout or the way patterns are formed changes: older files are rebuilt.
// 3: a faster payload checksum, and the key array aligned to 4 bytes for reading it in place.
// 4: 32-bit star indices (the deep catalog holds more than 65 535 stars).
constexpr std::uint32_t kCacheVersion = 4;
constexpr char kCacheMagic[8] = {'S', 'C', 'P', 'A', 'T', 'D', 'B', '\n'};
constexpr int kRatioBins = 64;  // per ratio; 5 ratios x 6 bits fit a 32-bit key

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// FNV-1a over raw bytes: a fingerprint, not a defence against a forged file.
class Fingerprint {
 public:
  template <class T>
  void add(const T& value) {
    addBytes(&value, sizeof(T));
  }
  void addBytes(const void* data, std::size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) hash_ = (hash_ ^ bytes[i]) * 1099511628211ULL;
  }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 14695981039346656037ULL;
};

std::uint64_t cacheKey(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  Fingerprint f;
  f.add(kCacheVersion);
  f.add(catalog.contentsChecksum());
  f.add(options.max_magnitude);
  f.add(options.density_radius_deg);
  f.add(options.density_count);
  f.add(options.max_edge_deg);
  f.add(options.ratio_tolerance);
  if (options.nearest_neighbours > 0) {  // older keys stay as they were
    f.add(options.nearest_neighbours);
    f.add(options.min_edge_deg);
  }
  return f.value();
}

// A set of catalog stars in cubes of the unit vectors' space twice as wide as the chord of
// `radius`: the stars within `radius` of a direction lie in the 2 x 2 x 2 cubes nearest it (8 hash
// lookups a query, not the 27 of cubes one chord wide). Asking these cubes instead
// of the catalog's cone (which holds every star, in the set or not) makes thinning the deep
// catalog's 593 247 stars, and finding each pattern star's neighbours, take a fraction of a second.
class StarCells {
 public:
  StarCells(const StarCatalog& catalog, double radius_rad)
      : stars_(catalog.stars()), min_dot_(std::cos(radius_rad)), chord_(2.0 * std::sin(0.5 * radius_rad)), cell_(2.0 * chord_) {}
  void add(int index) { cells_.at(keyOf(cellOf(stars_[index].unit))).push_back({stars_[index].unit, index}); }
  // Calls visit(index) for each star of the set within the radius of `unit` until it returns false.
  template <class Visit>
  void forEachNear(const Eigen::Vector3d& unit, Visit visit) const {
    // The cubes the ball of the chord around `unit` overlaps: from the one holding unit - chord.
    const std::array<long, 3> low = cellOf(unit - Eigen::Vector3d::Constant(chord_));
    for (long dx = 0; dx <= 1; ++dx) {
      for (long dy = 0; dy <= 1; ++dy) {
        for (long dz = 0; dz <= 1; ++dz) {
          const std::vector<Member>* found = cells_.find(keyOf({low[0] + dx, low[1] + dy, low[2] + dz}));
          if (!found) continue;
          for (const Member& other : *found) {
            if (other.unit.dot(unit) >= min_dot_ && !visit(other.index)) return;
          }
        }
      }
    }
  }
  // Stars of the set within the radius of `unit`, counted up to `enough`.
  int countNear(const Eigen::Vector3d& unit, int enough) const {
    int count = 0;
    forEachNear(unit, [&](int) { return ++count < enough; });
    return count;
  }

 private:
  std::array<long, 3> cellOf(const Eigen::Vector3d& v) const {
    return {static_cast<long>(std::floor(v.x() / cell_)), static_cast<long>(std::floor(v.y() / cell_)),
            static_cast<long>(std::floor(v.z() / cell_))};
  }
  static std::uint64_t keyOf(const std::array<long, 3>& c) {
    // Cells span at most +-1/cell_ < 2^20 per axis for radii above 0.0002 deg.
    return (static_cast<std::uint64_t>(c[0] + (1 << 20)) << 42) | (static_cast<std::uint64_t>(c[1] + (1 << 20)) << 21) |
           static_cast<std::uint64_t>(c[2] + (1 << 20));
  }
  // A member's direction is kept beside its index: a query reads the cells' members in a row,
  // not the catalog's stars scattered through memory.
  struct Member {
    Eigen::Vector3d unit;
    int index;
  };
  const std::vector<CatalogStar>& stars_;
  double min_dot_, chord_, cell_;
  // Open addressing over a power-of-two table (the standard map's buckets made thinning the
  // deep catalog a third slower): the cells' keys, and for each the index of its members.
  class CellTable {
   public:
    const std::vector<Member>* find(std::uint64_t key) const {
      if (keys_.empty()) return nullptr;
      for (std::size_t slot = slotOf(key);; slot = (slot + 1) & (keys_.size() - 1)) {
        if (slots_[slot] < 0) return nullptr;
        if (keys_[slot] == key) return &members_[static_cast<std::size_t>(slots_[slot])];
      }
    }
    std::vector<Member>& at(std::uint64_t key) {
      if (2 * (members_.size() + 1) > keys_.size()) grow();
      std::size_t slot = slotOf(key);
      for (; slots_[slot] >= 0; slot = (slot + 1) & (keys_.size() - 1)) {
        if (keys_[slot] == key) return members_[static_cast<std::size_t>(slots_[slot])];
      }
      keys_[slot] = key;
      slots_[slot] = static_cast<int>(members_.size());
      return members_.emplace_back();
    }

   private:
    std::size_t slotOf(std::uint64_t key) const { return static_cast<std::size_t>((key * 0x9e3779b97f4a7c15ULL) >> 20) & (keys_.size() - 1); }
    void grow() {
      const std::vector<std::uint64_t> old_keys = std::move(keys_);
      const std::vector<int> old_slots = std::move(slots_);
      keys_.assign(std::max<std::size_t>(64, 2 * old_keys.size()), 0);
      slots_.assign(keys_.size(), -1);
      for (std::size_t k = 0; k < old_keys.size(); ++k) {
        if (old_slots[k] < 0) continue;
        std::size_t slot = slotOf(old_keys[k]);
        while (slots_[slot] >= 0) slot = (slot + 1) & (keys_.size() - 1);
        keys_[slot] = old_keys[k];
        slots_[slot] = old_slots[k];
      }
    }
    std::vector<std::uint64_t> keys_;
    std::vector<int> slots_;  // index into members_, -1: empty
    std::vector<std::vector<Member>> members_;
  };
  CellTable cells_;
};

// Stars that may take part in patterns: the brightest, thinned so that dense regions do not
// drown the database (at most `count` stars within `radius` of each kept star).
std::vector<int> patternStars(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(catalog.stars().size()); ++i) {
    if (catalog.stars()[i].vmag <= options.max_magnitude) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return catalog.stars()[a].vmag < catalog.stars()[b].vmag; });
  std::vector<int> kept;
  StarCells near(catalog, options.density_radius_deg * kDegToRad);
  for (int index : order) {
    if (near.countNear(catalog.stars()[index].unit, options.density_count) < options.density_count) {
      kept.push_back(index);
      near.add(index);
    }
  }
  return kept;
}

struct BuiltPattern {
  std::uint32_t key;
  PatternDatabase::Pattern pattern;
  std::array<std::uint16_t, 5> ratios;
};

std::uint32_t keyOfBins(const std::array<int, 5>& bins) {
  std::uint32_t key = 0;
  for (int b : bins) key = key * kRatioBins + static_cast<std::uint32_t>(std::clamp(b, 0, kRatioBins - 1));
  return key;
}

// The pattern of four catalog stars, unless two of them nearly coincide (unstable ratios).
void addPattern(const std::array<int, 4>& set, const StarCatalog& catalog, const PatternDatabaseOptions& options,
                double bin_width, std::vector<BuiltPattern>& out) {
  const auto& all = catalog.stars();
  const std::array<Eigen::Vector3d, 4> v = {all[set[0]].unit, all[set[1]].unit, all[set[2]].unit, all[set[3]].unit};
  const auto edges = sortedEdges(v);
  if (edges[0] < options.min_edge_deg * kDegToRad) return;
  BuiltPattern built;
  std::array<int, 5> bins;
  for (int r = 0; r < 5; ++r) {
    const double ratio = edges[r] / edges[5];
    built.ratios[r] = static_cast<std::uint16_t>(std::lround(ratio * 65535.0));
    bins[r] = static_cast<int>(ratio / bin_width);
  }
  built.key = keyOfBins(bins);
  for (int s = 0; s < 4; ++s) built.pattern.stars[s] = static_cast<std::uint32_t>(set[s]);
  out.push_back(built);
}

// Each pattern star's `nearest_neighbours` nearest pattern stars within max_edge, nearest first
// (ties by catalog index), by position in `stars`.
struct NearestPatternStars {
  std::vector<int> neighbours;  // nearest_neighbours a star, -1 where it has fewer
  std::vector<int> position;    // a catalog star's position in `stars`, -1 for other stars
  int per_star = 0;
  const int* of(int position_in_stars) const { return neighbours.data() + static_cast<std::size_t>(position_in_stars) * per_star; }
  bool hasNeighbour(int position_in_stars, int catalog_index) const {
    const int* list = of(position_in_stars);
    return std::find(list, list + per_star, catalog_index) != list + per_star;
  }
};

NearestPatternStars nearestPatternStars(const std::vector<int>& stars, const StarCatalog& catalog, const StarCells& pattern_cells,
                                        int per_star) {
  const auto& all = catalog.stars();
  NearestPatternStars nearest;
  nearest.per_star = per_star;
  nearest.neighbours.assign(stars.size() * static_cast<std::size_t>(per_star), -1);
  nearest.position.assign(all.size(), -1);
  for (std::size_t p = 0; p < stars.size(); ++p) nearest.position[stars[p]] = static_cast<int>(p);
  constexpr int kChunk = 256;
  const int chunks = (static_cast<int>(stars.size()) + kChunk - 1) / kChunk;
  parallelFor(chunks, defaultThreadCount(), [&](int c) {
    std::vector<std::pair<double, int>> by_distance;
    for (int p = c * kChunk; p < std::min<int>(stars.size(), (c + 1) * kChunk); ++p) {
      const int a = stars[p];
      by_distance.clear();
      pattern_cells.forEachNear(all[a].unit, [&](int b) {
        if (b != a) by_distance.push_back({-all[a].unit.dot(all[b].unit), b});
        return true;
      });
      const auto keep = std::min<std::size_t>(by_distance.size(), static_cast<std::size_t>(per_star));
      std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(keep), by_distance.end());
      int* list = nearest.neighbours.data() + static_cast<std::size_t>(p) * per_star;
      for (std::size_t k = 0; k < keep; ++k) list[k] = by_distance[k].second;
    }
  });
  return nearest;
}

// Every 4-set of the star at `position` and three of its nearest pattern stars, all within
// max_edge of each other, its stars in ascending index order. A set that several of its stars
// reach is made once, by the first of them in catalog order, so no duplicate is ever stored.
void nearestNeighbourPatternsFrom(int position, const std::vector<int>& stars, const StarCatalog& catalog,
                                  const NearestPatternStars& nearest, const PatternDatabaseOptions& options, double bin_width,
                                  std::vector<BuiltPattern>& out) {
  const auto& all = catalog.stars();
  const double min_dot = std::cos(options.max_edge_deg * kDegToRad);
  const int a = stars[position];
  const int* list = nearest.of(position);
  int n = 0;
  while (n < nearest.per_star && list[n] >= 0) ++n;
  // Another star of the set, earlier in catalog order, that reaches the set itself.
  const auto madeEarlier = [&](const std::array<int, 4>& set) {
    for (int x : set) {
      if (x >= a) return false;  // the set is sorted
      const int x_position = nearest.position[x];
      bool reaches = true;
      for (int y : set) reaches = reaches && (y == x || nearest.hasNeighbour(x_position, y));
      if (reaches) return true;
    }
    return false;
  };
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      for (int k = j + 1; k < n; ++k) {
        std::array<int, 4> set = {a, list[i], list[j], list[k]};
        if (all[set[1]].unit.dot(all[set[2]].unit) < min_dot || all[set[1]].unit.dot(all[set[3]].unit) < min_dot ||
            all[set[2]].unit.dot(all[set[3]].unit) < min_dot) {
          continue;
        }
        std::sort(set.begin(), set.end());
        if (madeEarlier(set)) continue;
        addPattern(set, catalog, options, bin_width, out);
      }
    }
  }
}

// Every 4-set of pattern stars within max_edge of each other whose lowest catalog index is `a`.
void patternsFrom(int a, const StarCatalog& catalog, const std::vector<std::uint8_t>& is_pattern_star,
                  const PatternDatabaseOptions& options, double bin_width, std::vector<BuiltPattern>& out) {
  const auto& all = catalog.stars();
  const double max_edge = options.max_edge_deg * kDegToRad;
  const double min_dot = std::cos(max_edge);
  std::vector<int> near;
  for (int b : catalog.queryCone(all[a].unit, max_edge, options.max_magnitude)) {
    if (b > a && is_pattern_star[b]) near.push_back(b);
  }
  std::sort(near.begin(), near.end());
  const int n = static_cast<int>(near.size());
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (all[near[i]].unit.dot(all[near[j]].unit) < min_dot) continue;
      for (int k = j + 1; k < n; ++k) {
        if (all[near[i]].unit.dot(all[near[k]].unit) < min_dot) continue;
        if (all[near[j]].unit.dot(all[near[k]].unit) < min_dot) continue;
        addPattern({a, near[i], near[j], near[k]}, catalog, options, bin_width, out);
      }
    }
  }
}

template <class T>
void writeSpan(std::ofstream& out, std::span<const T> values) {
  out.write(reinterpret_cast<const char*>(values.data()), static_cast<std::streamsize>(values.size_bytes()));
}

// The cache file: header, patterns, ratios, zero padding to 4 bytes, keys.
constexpr std::size_t kHeaderBytes = sizeof kCacheMagic + 4 + 8 + 8 + 8 + 8;
std::size_t keysOffset(std::size_t count) {
  const std::size_t after_ratios = kHeaderBytes + count * (sizeof(PatternDatabase::Pattern) + sizeof(std::array<std::uint16_t, 5>));
  return (after_ratios + 3) / 4 * 4;
}

}  // namespace

struct PatternDatabase::Storage {
  std::vector<Pattern> patterns;
  std::vector<std::array<std::uint16_t, 5>> ratios;
  std::vector<std::uint32_t> keys;
  const unsigned char* mapped = nullptr;  // a cache file's pages, read-only
  std::size_t mapped_bytes = 0;
  Storage() = default;
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
  ~Storage() {
    if (mapped) ::munmap(const_cast<unsigned char*>(mapped), mapped_bytes);
  }
};

int patternNeighboursFor(const StarCatalog& catalog) {
  return catalog.completeToMagnitude() > kBundledCatalogDepth ? kDeepCatalogPatternNeighbours : 0;
}

PatternDatabaseOptions patternOptionsFor(const CameraModel& nominal, const StarCatalog& catalog) {
  // The field width on a grid of 2 % steps through 20 deg: cameras whose fields differ by less
  // (one camera described with slightly different focal guesses) share one database and one
  // cache file, and a 20 deg field gets the defaults exactly.
  const double steps = std::round(std::log(fieldOfView(nominal).width_deg / 20.0) / std::log(1.02));
  const double width_deg = 20.0 * std::pow(1.02, steps);
  PatternDatabaseOptions options;
  options.max_edge_deg = std::round(kDatabasePatternEdgeOfField * width_deg * 1000.0) / 1000.0;
  options.nearest_neighbours = patternNeighboursFor(catalog);
  if (options.nearest_neighbours > 0) options.min_edge_deg = std::round(kDeepDatabaseMinEdgeOfField * width_deg * 1000.0) / 1000.0;
  options.density_radius_deg = std::round(0.5 * width_deg * 1000.0) / 1000.0;
  // Patterns of the deep catalog are made of all its stars: the thinning keeps the brightest ten
  // per circle, so the faint ones join only where the sky is sparse, and there they are needed.
  options.max_magnitude = patternNeighboursFor(catalog) > 0 ? catalog.completeToMagnitude() : kBundledCatalogDepth;
  return options;
}

std::array<double, 6> sortedEdges(const std::array<Eigen::Vector3d, 4>& v) {
  std::array<double, 6> edges = {angleBetween(v[0], v[1]), angleBetween(v[0], v[2]), angleBetween(v[0], v[3]),
                                 angleBetween(v[1], v[2]), angleBetween(v[1], v[3]), angleBetween(v[2], v[3])};
  std::sort(edges.begin(), edges.end());
  return edges;
}

PatternDatabase PatternDatabase::build(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  PatternDatabase db;
  db.options_ = options;
  db.bin_width_ = 2.0 * options.ratio_tolerance;
  const std::vector<int> stars = patternStars(catalog, options);
  db.pattern_stars_ = static_cast<int>(stars.size());
  std::vector<std::uint8_t> is_pattern_star(catalog.stars().size(), 0);
  for (int s : stars) is_pattern_star[s] = 1;
  StarCells pattern_cells(catalog, options.max_edge_deg * kDegToRad);
  NearestPatternStars nearest;
  if (options.nearest_neighbours > 0) {
    for (int s : stars) pattern_cells.add(s);
    nearest = nearestPatternStars(stars, catalog, pattern_cells, options.nearest_neighbours);
  }
  // Chunks of stars on both cores; each chunk's patterns are merged in star order, and the final
  // sort is stable, so the database does not depend on the thread count.
  constexpr int kChunk = 64;
  const int chunks = (static_cast<int>(stars.size()) + kChunk - 1) / kChunk;
  std::vector<std::vector<BuiltPattern>> per_chunk(chunks);
  parallelFor(chunks, defaultThreadCount(), [&](int c) {
    // A star makes at most C(n, 3) patterns of its n nearest neighbours (20 of 6).
    const int n = options.nearest_neighbours;
    if (n > 0) per_chunk[c].reserve(static_cast<std::size_t>(kChunk) * n * (n - 1) * (n - 2) / 6);
    for (int s = c * kChunk; s < std::min<int>(stars.size(), (c + 1) * kChunk); ++s) {
      if (options.nearest_neighbours > 0) {
        nearestNeighbourPatternsFrom(s, stars, catalog, nearest, options, db.bin_width_, per_chunk[c]);
      } else {
        patternsFrom(stars[s], catalog, is_pattern_star, options, db.bin_width_, per_chunk[c]);
      }
    }
  });
  std::size_t total = 0;
  for (const auto& chunk : per_chunk) total += chunk.size();
  std::vector<BuiltPattern> all;
  all.reserve(total);  // one allocation: a 2 deg field's database passes through here 80 MB strong
  for (auto& chunk : per_chunk) {
    all.insert(all.end(), chunk.begin(), chunk.end());
    std::vector<BuiltPattern>().swap(chunk);
  }
  if (options.nearest_neighbours == 0) {
    std::stable_sort(all.begin(), all.end(), [](const BuiltPattern& a, const BuiltPattern& b) { return a.key < b.key; });
  } else {
    // By key, then by stars (each set is made once, so the order is total and does not depend
    // on the build's chunks): the two halves sorted on both cores, then merged.
    const auto by_key_then_stars = [](const BuiltPattern& a, const BuiltPattern& b) {
      return a.key != b.key ? a.key < b.key : a.pattern.stars < b.pattern.stars;
    };
    const auto middle = all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2);
    parallelFor(2, defaultThreadCount(), [&](int half) {
      if (half == 0) std::sort(all.begin(), middle, by_key_then_stars);
      if (half == 1) std::sort(middle, all.end(), by_key_then_stars);
    });
    std::inplace_merge(all.begin(), middle, all.end(), by_key_then_stars);
  }
  auto storage = std::make_shared<Storage>();
  storage->patterns.reserve(all.size());
  storage->ratios.reserve(all.size());
  storage->keys.reserve(all.size());
  for (const auto& p : all) {
    storage->patterns.push_back(p.pattern);
    storage->ratios.push_back(p.ratios);
    storage->keys.push_back(p.key);
  }
  db.patterns_ = storage->patterns;
  db.ratios_ = storage->ratios;
  db.keys_ = storage->keys;
  db.storage_ = std::move(storage);
  return db;
}

void PatternDatabase::lookup(const std::array<double, 5>& ratios, std::vector<std::uint32_t>& out) const {
  out.clear();
  const double tolerance = options_.ratio_tolerance;
  std::array<int, 5> low, high;
  for (int r = 0; r < 5; ++r) {
    low[r] = static_cast<int>(std::max(0.0, ratios[r] - tolerance) / bin_width_);
    high[r] = static_cast<int>(std::max(0.0, ratios[r] + tolerance) / bin_width_);
  }
  std::array<int, 5> bins = low;
  while (true) {
    const std::uint32_t key = keyOfBins(bins);
    const auto range = std::equal_range(keys_.begin(), keys_.end(), key);
    for (auto it = range.first; it != range.second; ++it) {
      const auto index = static_cast<std::uint32_t>(it - keys_.begin());
      const auto& candidate = ratios_[index];
      bool close = true;
      for (int r = 0; r < 5 && close; ++r) close = std::abs(candidate[r] / 65535.0 - ratios[r]) <= tolerance;
      if (close) out.push_back(index);
    }
    int r = 0;
    while (r < 5 && bins[r] == high[r]) {
      bins[r] = low[r];
      ++r;
    }
    if (r == 5) break;
    ++bins[r];
  }
}

std::size_t PatternDatabase::memoryBytes() const {
  return patterns_.size_bytes() + ratios_.size_bytes() + keys_.size_bytes();
}

std::string PatternDatabase::cacheFileName(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  char name[64];
  std::snprintf(name, sizeof name, "patterns-v%u-%016llx.bin", kCacheVersion,
                static_cast<unsigned long long>(cacheKey(catalog, options)));
  return name;
}

std::uint64_t PatternDatabase::payloadChecksum() const {
  PayloadChecksum payload;
  payload.add(patterns_.data(), patterns_.size() * sizeof(Pattern));
  payload.add(ratios_.data(), ratios_.size() * sizeof(ratios_[0]));
  payload.add(keys_.data(), keys_.size() * sizeof(keys_[0]));
  return payload.value();
}

void PatternDatabase::save(const std::string& path, const StarCatalog& catalog) const {
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    std::ofstream out(temporary, std::ios::binary);
    const std::uint64_t key = cacheKey(catalog, options_);
    const std::uint64_t count = patterns_.size();
    const std::uint64_t checksum = payloadChecksum();
    const std::int64_t pattern_stars = pattern_stars_;
    out.write(kCacheMagic, sizeof kCacheMagic);
    out.write(reinterpret_cast<const char*>(&kCacheVersion), sizeof kCacheVersion);
    out.write(reinterpret_cast<const char*>(&key), sizeof key);
    out.write(reinterpret_cast<const char*>(&count), sizeof count);
    out.write(reinterpret_cast<const char*>(&pattern_stars), sizeof pattern_stars);
    out.write(reinterpret_cast<const char*>(&checksum), sizeof checksum);
    writeSpan(out, patterns_);
    writeSpan(out, ratios_);
    const char padding[4] = {};
    out.write(padding, static_cast<std::streamsize>(keysOffset(patterns_.size()) - kHeaderBytes - patterns_.size_bytes() - ratios_.size_bytes()));
    writeSpan(out, keys_);
    out.close();
    if (!out) throw std::runtime_error(path + ": cannot write the pattern database cache");
  });
}

namespace {

template <class T>
T readAt(const unsigned char* bytes, std::size_t& offset) {
  T value;
  std::memcpy(&value, bytes + offset, sizeof value);
  offset += sizeof value;
  return value;
}

}  // namespace

std::optional<PatternDatabase> PatternDatabase::load(const std::string& path, const StarCatalog& catalog,
                                                     const PatternDatabaseOptions& options) {
  // Only a regular file can be the cache: anything else at its path (a FIFO, a device) is
  // treated as damaged and rebuilt, never opened in a way that waits. O_NONBLOCK covers a FIFO
  // that takes the file's place between the two checks.
  struct stat status {};
  if (::stat(path.c_str(), &status) != 0 || !S_ISREG(status.st_mode)) return std::nullopt;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return std::nullopt;
  const bool sized = ::fstat(fd, &status) == 0 && S_ISREG(status.st_mode) && status.st_size >= static_cast<off_t>(kHeaderBytes);
  void* mapped = sized ? ::mmap(nullptr, static_cast<std::size_t>(status.st_size), PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0)
                       : MAP_FAILED;
  ::close(fd);
  if (mapped == MAP_FAILED) return std::nullopt;
  auto storage = std::make_shared<Storage>();
  storage->mapped = static_cast<const unsigned char*>(mapped);
  storage->mapped_bytes = static_cast<std::size_t>(status.st_size);
  const unsigned char* bytes = storage->mapped;
  std::size_t offset = sizeof kCacheMagic;
  const auto version = readAt<std::uint32_t>(bytes, offset);
  const auto key = readAt<std::uint64_t>(bytes, offset);
  const auto count = readAt<std::uint64_t>(bytes, offset);
  const auto pattern_stars = readAt<std::int64_t>(bytes, offset);
  const auto checksum = readAt<std::uint64_t>(bytes, offset);
  if (std::memcmp(bytes, kCacheMagic, sizeof kCacheMagic) != 0 || version != kCacheVersion || key != cacheKey(catalog, options)) {
    return std::nullopt;
  }
  // The file must be exactly as long as its count says: nothing is read past its end.
  if (count > storage->mapped_bytes || keysOffset(count) + count * sizeof(std::uint32_t) != storage->mapped_bytes) return std::nullopt;
  PatternDatabase db;
  db.options_ = options;
  db.bin_width_ = 2.0 * options.ratio_tolerance;
  db.pattern_stars_ = static_cast<int>(pattern_stars);
  db.patterns_ = {reinterpret_cast<const Pattern*>(bytes + kHeaderBytes), count};
  db.ratios_ = {reinterpret_cast<const std::array<std::uint16_t, 5>*>(bytes + kHeaderBytes + db.patterns_.size_bytes()), count};
  db.keys_ = {reinterpret_cast<const std::uint32_t*>(bytes + keysOffset(count)), count};
  db.storage_ = std::move(storage);
  if (db.payloadChecksum() != checksum) return std::nullopt;
  const std::size_t star_count = catalog.stars().size();
  for (const auto& p : db.patterns_) {
    for (auto s : p.stars) {
      if (s >= star_count) return std::nullopt;
    }
  }
  if (!std::is_sorted(db.keys_.begin(), db.keys_.end())) return std::nullopt;
  return db;
}

FieldDatabases::FieldDatabases(const StarCatalog& catalog, const CameraModel& nominal, double focal_tolerance,
                               std::string cache_dir)
    : catalog_(catalog), cache_dir_(std::move(cache_dir)) {
  options_.push_back(patternOptionsFor(nominal, catalog));
  for (double factor : {1.0 + focal_tolerance, 1.0 / (1.0 + focal_tolerance)}) {
    CameraModel other = nominal;
    other.focal_mm *= factor;
    const PatternDatabaseOptions candidate = patternOptionsFor(other, catalog);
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
  if (auto db = PatternDatabase::load(path, catalog, options)) {
    if (loaded) *loaded = true;
    return std::move(*db);
  }
  PatternDatabase db = PatternDatabase::build(catalog, options);
  try {
    std::error_code error;
    std::filesystem::create_directories(cache_dir, error);
    db.save(path, catalog);
    evictOldestBeyond(cache_dir, cacheLimitBytes(), path);
  } catch (const std::exception&) {
    // A cache that cannot be written costs time on the next call, nothing else.
  }
  return db;
}

}  // namespace starcal
