#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <span>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "starcal/cache_folder.hpp"
#include "starcal/checksum.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/parallel.hpp"

namespace starcal {
namespace {

// Bump when the file layout or the way patterns are formed changes: older files are rebuilt.
// 3: a faster payload checksum, and the key array aligned to 4 bytes for reading it in place.
// 4: 32-bit star indices (the deep catalog holds more than 65 535 stars).
// 5: packed patterns in buckets of ratio bins, without their ratios: a third of the size.
constexpr std::uint32_t kCacheVersion = 5;
constexpr char kCacheMagic[8] = {'S', 'C', 'P', 'A', 'T', 'D', 'B', '\n'};
constexpr int kRatioBins = 64;  // per ratio; 5 ratios x 6 bits fit a 32-bit key
constexpr int kQuartersPerBin = 4;  // each pattern keeps which quarter of its bin each ratio lies in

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
  std::uint32_t anchor;  // nearest-neighbour patterns: its making star's position and which three neighbours
  std::uint16_t quarters;  // bits 2r, 2r+1: the quarter of its bin ratio r lies in
};

std::uint32_t keyOfBins(const std::array<int, 5>& bins) {
  std::uint32_t key = 0;
  for (int b : bins) key = key * kRatioBins + static_cast<std::uint32_t>(std::clamp(b, 0, kRatioBins - 1));
  return key;
}

std::array<int, 5> binsOfKey(std::uint32_t key) {
  std::array<int, 5> bins;
  for (int r = 4; r >= 0; --r, key /= kRatioBins) bins[r] = static_cast<int>(key % kRatioBins);
  return bins;
}

// The pattern of four catalog stars, unless two of them nearly coincide (unstable ratios).
void addPattern(const std::array<int, 4>& set, std::uint32_t anchor, const StarCatalog& catalog,
                const PatternDatabaseOptions& options, double bin_width, std::vector<BuiltPattern>& out) {
  const auto& all = catalog.stars();
  const std::array<Eigen::Vector3d, 4> v = {all[set[0]].unit, all[set[1]].unit, all[set[2]].unit, all[set[3]].unit};
  const auto edges = sortedEdges(v);
  if (edges[0] < options.min_edge_deg * kDegToRad) return;
  BuiltPattern built;
  built.quarters = 0;
  std::array<int, 5> bins;
  for (int r = 0; r < 5; ++r) {
    const double in_bins = edges[r] / edges[5] / bin_width;
    bins[r] = static_cast<int>(in_bins);
    const int quarter = std::min(3, static_cast<int>((in_bins - bins[r]) * kQuartersPerBin));
    built.quarters |= static_cast<std::uint16_t>(quarter << (2 * r));
  }
  built.key = keyOfBins(bins);
  built.anchor = anchor;
  for (int s = 0; s < 4; ++s) built.pattern.stars[s] = static_cast<std::uint32_t>(set[s]);
  out.push_back(built);
}

// The three-of-n choices of a star's nearest neighbours, numbered in the order they are made.
struct NeighbourTriples {
  explicit NeighbourTriples(int n) : per_star(n) {
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        for (int k = j + 1; k < n; ++k) triples.push_back({i, j, k});
      }
    }
  }
  int indexOf(int i, int j, int k) const {
    return static_cast<int>(std::find(triples.begin(), triples.end(), std::array<int, 3>{i, j, k}) - triples.begin());
  }
  int per_star;
  std::vector<std::array<int, 3>> triples;
};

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
                                  const NearestPatternStars& nearest, const NeighbourTriples& triples,
                                  const PatternDatabaseOptions& options, double bin_width, std::vector<BuiltPattern>& out) {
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
        const auto anchor = static_cast<std::uint64_t>(position) * triples.triples.size() + triples.indexOf(i, j, k);
        addPattern(set, static_cast<std::uint32_t>(anchor), catalog, options, bin_width, out);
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
        addPattern({a, near[i], near[j], near[k]}, 0, catalog, options, bin_width, out);
      }
    }
  }
}

// ---- The packed layout (docs/formats.md) -------------------------------------------------------

// Unsigned values of `bits` bits (1..57) back to back, least significant bit first, followed by 8
// zero bytes, so that any value is read with one unaligned 8-byte load.
constexpr int kMostPackedBits = 57;
std::size_t packedBytes(std::uint64_t count, int bits) { return static_cast<std::size_t>((count * static_cast<std::uint64_t>(bits) + 7) / 8 + 8); }

int bitsToHold(std::uint64_t largest) {
  int bits = 1;
  while (bits < 64 && (largest >> bits) != 0) ++bits;
  return bits;
}

struct PackedValues {
  const unsigned char* bytes = nullptr;
  int bits = 1;
  std::uint64_t count = 0;
  std::uint64_t operator[](std::uint64_t index) const {
    const std::uint64_t bit = index * static_cast<std::uint64_t>(bits);
    std::uint64_t word;
    std::memcpy(&word, bytes + bit / 8, sizeof word);
    return (word >> (bit % 8)) & ((std::uint64_t{1} << bits) - 1);
  }
};

template <class ValueAt>
void appendPacked(std::vector<unsigned char>& out, int bits, std::uint64_t count, ValueAt value_at) {
  const std::size_t start = out.size();
  out.resize(start + packedBytes(count, bits), 0);
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::uint64_t bit = i * static_cast<std::uint64_t>(bits);
    unsigned char* at = out.data() + start + bit / 8;
    std::uint64_t word;
    std::memcpy(&word, at, sizeof word);
    word |= static_cast<std::uint64_t>(value_at(i)) << (bit % 8);
    std::memcpy(at, &word, sizeof word);
  }
}

template <class T>
T readScalar(const unsigned char* bytes, std::size_t& offset) {
  T value;
  std::memcpy(&value, bytes + offset, sizeof value);
  offset += sizeof value;
  return value;
}

template <class T>
void appendScalar(std::vector<unsigned char>& out, T value) {
  const std::size_t at = out.size();
  out.resize(at + sizeof value);
  std::memcpy(out.data() + at, &value, sizeof value);
}

// Sorted edge ratios give bins that never decrease (b0 <= ... <= b4, each at most 1 / bin width):
// a pattern's bucket is its tuple of bins, numbered in the order of the patterns' keys (b0 the
// most significant). There are about 170 000 such tuples (of 2^30 keys), so a table of where each
// bucket begins replaces a key per pattern.
class BinTuples {
 public:
  explicit BinTuples(double bin_width) : values_(std::min(kRatioBins, static_cast<int>(1.0 / bin_width) + 2)) {
    // completions_[m][v]: non-decreasing m-tuples of bins in [v, values_).
    completions_[0].assign(static_cast<std::size_t>(values_) + 1, 1);
    for (int m = 1; m <= 5; ++m) {
      completions_[m].assign(static_cast<std::size_t>(values_) + 1, 0);
      for (int v = values_ - 1; v >= 0; --v) completions_[m][v] = completions_[m][v + 1] + completions_[m - 1][v];
    }
  }
  std::uint64_t count() const { return completions_[5][0]; }
  // The bucket of `bins`, or -1 for a tuple no pattern has (decreasing, or beyond the last bin).
  std::int64_t bucketOf(const std::array<int, 5>& bins) const {
    std::uint64_t rank = 0;
    int previous = 0;
    for (int i = 0; i < 5; ++i) {
      if (bins[i] < previous || bins[i] >= values_) return -1;
      rank += completions_[5 - i][previous] - completions_[5 - i][bins[i]];
      previous = bins[i];
    }
    return static_cast<std::int64_t>(rank);
  }

 private:
  int values_;
  std::array<std::vector<std::uint64_t>, 6> completions_;
};

constexpr int kBucketsPerBase = 16;  // a full-width start every 16 buckets, a short offset for each
constexpr std::size_t kLayoutHeaderBytes = 6 * 4 + 2 * 8;

// The payload's arrays, in the order the file holds them.
struct Layout {
  std::uint32_t nearest_neighbours = 0;  // 0: patterns of any four stars (their four stored)
  PackedValues bucket_bases;    // where every kBucketsPerBase-th bucket begins
  PackedValues bucket_offsets;  // each bucket's beginning, past its base's (one more: the end)
  PackedValues pattern_stars;   // the stars patterns are made of: catalog indices
  // Nearest-neighbour patterns: each pattern star's nearest pattern stars (positions in
  // pattern_stars; their count where there is none) ...
  PackedValues neighbours;
  PackedValues anchors;         // ... and each pattern's making star and three neighbours
  PackedValues stars;           // other patterns: four positions in pattern_stars each
  PackedValues quarters;        // 10 bits a pattern: the quarter of its bin each ratio lies in
  std::uint64_t bucketBegin(std::uint64_t bucket) const { return bucket_bases[bucket / kBucketsPerBase] + bucket_offsets[bucket]; }
};

// The layout of a payload of `size` bytes holding `count` patterns, if it is consistent (every
// array inside the payload, and the payload exactly as long as they are).
std::optional<Layout> parseLayout(const unsigned char* payload, std::size_t size, std::uint64_t count,
                                  std::uint64_t bucket_count) {
  if (size < kLayoutHeaderBytes || count > 8 * static_cast<std::uint64_t>(size)) return std::nullopt;
  std::size_t offset = 0;
  std::array<std::uint32_t, 6> fields;
  for (auto& field : fields) field = readScalar<std::uint32_t>(payload, offset);
  const auto file_buckets = readScalar<std::uint64_t>(payload, offset);
  const auto pattern_star_count = readScalar<std::uint64_t>(payload, offset);
  const auto [nearest_neighbours, star_bits, anchor_bits, base_bits, offset_bits, position_bits] = fields;
  const auto bitsOk = [](std::uint32_t bits) { return bits >= 1 && bits <= kMostPackedBits; };
  if (file_buckets != bucket_count || nearest_neighbours > 64 || !bitsOk(position_bits) || !bitsOk(star_bits) || !bitsOk(anchor_bits) ||
      !bitsOk(base_bits) || !bitsOk(offset_bits) || pattern_star_count > 8 * static_cast<std::uint64_t>(size)) {
    return std::nullopt;
  }
  Layout layout;
  layout.nearest_neighbours = nearest_neighbours;
  const auto take = [&](PackedValues& values, std::uint32_t bits, std::uint64_t n) {
    values = {payload + offset, static_cast<int>(bits), n};
    offset += packedBytes(n, static_cast<int>(bits));
    return offset <= size;
  };
  bool inside = take(layout.bucket_bases, base_bits, (bucket_count + kBucketsPerBase) / kBucketsPerBase) &&
                take(layout.bucket_offsets, offset_bits, bucket_count + 1);
  inside = inside && take(layout.pattern_stars, star_bits, pattern_star_count);
  if (nearest_neighbours > 0) {
    inside = inside && take(layout.neighbours, position_bits, pattern_star_count * nearest_neighbours) &&
             take(layout.anchors, anchor_bits, count);
  } else {
    inside = inside && take(layout.stars, position_bits, 4 * count);
  }
  inside = inside && take(layout.quarters, 10, count);

  if (!inside || offset != size) return std::nullopt;
  return layout;
}

}  // namespace

struct PatternDatabase::Storage {
  std::vector<unsigned char> built;  // the payload of a database just built, or a cache file's bytes
  std::span<const unsigned char> payload;
  Layout layout;
  BinTuples buckets;
  NeighbourTriples triples;
  // The pattern stars' directions, copied from the catalog so that a lookup measures candidates'
  // ratios without reaching into the catalog's much larger records: by position for patterns of
  // any four stars; for nearest-neighbour patterns a block for each pattern star of its own
  // direction and its neighbours' (a candidate's four directions in one place, not four).
  std::vector<Eigen::Vector3d> units;
  Storage(double bin_width, int nearest_neighbours) : buckets(bin_width), triples(nearest_neighbours) {}
  std::uint64_t blockSize() const { return 1 + layout.nearest_neighbours; }
  void copyUnits(const StarCatalog& catalog) {
    const auto& stars = catalog.stars();
    const std::uint64_t pattern_stars = layout.pattern_stars.count;
    std::vector<Eigen::Vector3d> own;  // in catalog order: one sweep through the catalog
    own.reserve(pattern_stars);
    for (std::uint64_t p = 0; p < pattern_stars; ++p) own.push_back(stars[layout.pattern_stars[p]].unit);
    if (layout.nearest_neighbours == 0) {
      units = std::move(own);
      return;
    }
    units.assign(pattern_stars * blockSize(), Eigen::Vector3d::Zero());
    for (std::uint64_t p = 0; p < pattern_stars; ++p) {
      units[p * blockSize()] = own[p];
      for (std::uint64_t k = 0; k < layout.nearest_neighbours; ++k) {
        const std::uint64_t neighbour = layout.neighbours[p * layout.nearest_neighbours + k];
        if (neighbour < pattern_stars) units[p * blockSize() + 1 + k] = own[neighbour];
      }
    }
  }
  // Pattern `index`'s four directions, in no particular order.
  std::array<Eigen::Vector3d, 4> directionsOf(std::uint64_t index) const {
    if (layout.nearest_neighbours == 0) {
      return {units[layout.stars[4 * index]], units[layout.stars[4 * index + 1]], units[layout.stars[4 * index + 2]],
              units[layout.stars[4 * index + 3]]};
    }
    const std::uint64_t anchor = layout.anchors[index], choices = triples.triples.size();
    const std::uint64_t block = anchor / choices * blockSize();
    const std::array<int, 3>& triple = triples.triples[anchor % choices];
    return {units[block], units[block + 1 + triple[0]], units[block + 1 + triple[1]], units[block + 1 + triple[2]]};
  }
  // ... and in the order of its stars' catalog indices, the order its ratios were measured in.
  std::array<Eigen::Vector3d, 4> directionsInCatalogOrder(std::uint64_t index) const {
    const Stars stars = starsOf(index);
    const std::uint64_t step = layout.nearest_neighbours == 0 ? 1 : blockSize();
    return {units[stars.position[0] * step], units[stars.position[1] * step], units[stars.position[2] * step], units[stars.position[3] * step]};
  }
  // Whether pattern `index`'s ratios lie within `tolerance` of `wanted` (defined below).
  bool ratiosMatch(std::uint64_t index, const std::array<double, 5>& wanted, double tolerance) const;
  // Pattern `index`'s stars, ascending by catalog index, and their positions among the pattern stars.
  struct Stars {
    std::array<std::uint32_t, 4> catalog;
    std::array<std::uint32_t, 4> position;
  };
  Stars starsOf(std::uint64_t index) const {
    Stars s;
    if (layout.nearest_neighbours == 0) {  // stored ascending by catalog index
      for (int k = 0; k < 4; ++k) {
        s.position[k] = static_cast<std::uint32_t>(layout.stars[4 * index + k]);
        s.catalog[k] = static_cast<std::uint32_t>(layout.pattern_stars[s.position[k]]);
      }
      return s;
    }
    const std::uint64_t anchor = layout.anchors[index], choices = triples.triples.size();
    const std::uint64_t position = anchor / choices, list = position * layout.nearest_neighbours;
    const std::array<int, 3>& triple = triples.triples[anchor % choices];
    s.position = {static_cast<std::uint32_t>(position), static_cast<std::uint32_t>(layout.neighbours[list + triple[0]]),
              static_cast<std::uint32_t>(layout.neighbours[list + triple[1]]), static_cast<std::uint32_t>(layout.neighbours[list + triple[2]])};
    for (int k = 0; k < 4; ++k) s.catalog[k] = static_cast<std::uint32_t>(layout.pattern_stars[s.position[k]]);
    // Ascending by catalog index, as the pattern was made (its ratios measured in that order).
    for (int i = 1; i < 4; ++i) {
      for (int j = i; j > 0 && s.catalog[j - 1] > s.catalog[j]; --j) {
        std::swap(s.catalog[j - 1], s.catalog[j]);
        std::swap(s.position[j - 1], s.position[j]);
      }
    }
    return s;
  }
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
};

namespace {

// The payload of built patterns (sorted by key): the layout's header, then its arrays.
std::vector<unsigned char> packedPayload(const std::vector<BuiltPattern>& all, const BinTuples& buckets,
                                         const std::vector<int>& stars, const NearestPatternStars& nearest,
                                         const NeighbourTriples& triples, std::size_t catalog_size) {
  std::vector<std::uint64_t> begins(buckets.count() + 1, 0);
  for (const BuiltPattern& p : all) {
    const std::int64_t bucket = buckets.bucketOf(binsOfKey(p.key));
    if (bucket < 0) throw std::logic_error("a pattern's ratio bins decrease");
    ++begins[static_cast<std::size_t>(bucket) + 1];
  }
  std::partial_sum(begins.begin(), begins.end(), begins.begin());
  std::uint64_t largest_offset = 0;
  for (std::size_t b = 0; b < begins.size(); ++b) largest_offset = std::max(largest_offset, begins[b] - begins[b / kBucketsPerBase * kBucketsPerBase]);
  const bool nearest_mode = nearest.per_star > 0;
  const int star_bits = bitsToHold(catalog_size);
  const int anchor_bits = bitsToHold(std::max<std::uint64_t>(1, stars.size() * triples.triples.size()));
  const int base_bits = bitsToHold(all.size()), offset_bits = bitsToHold(largest_offset);
  std::vector<unsigned char> out;
  const int position_bits = bitsToHold(stars.size());  // the pattern stars' count itself: none
  for (int field : {nearest.per_star, star_bits, anchor_bits, base_bits, offset_bits, position_bits}) {
    appendScalar(out, static_cast<std::uint32_t>(field));
  }
  appendScalar(out, static_cast<std::uint64_t>(buckets.count()));
  appendScalar(out, static_cast<std::uint64_t>(stars.size()));
  appendPacked(out, base_bits, (buckets.count() + kBucketsPerBase) / kBucketsPerBase,
               [&](std::uint64_t i) { return begins[i * kBucketsPerBase]; });
  appendPacked(out, offset_bits, begins.size(), [&](std::uint64_t b) { return begins[b] - begins[b / kBucketsPerBase * kBucketsPerBase]; });
  // The pattern stars in catalog order: a catalog's neighbouring records are mostly neighbours in
  // the sky too, so a database's directions are gathered from the catalog in one sweep.
  std::vector<int> in_catalog_order = stars;
  std::sort(in_catalog_order.begin(), in_catalog_order.end());
  std::vector<int> position(catalog_size, -1);
  for (std::size_t p = 0; p < in_catalog_order.size(); ++p) position[in_catalog_order[p]] = static_cast<int>(p);
  appendPacked(out, star_bits, stars.size(), [&](std::uint64_t i) { return static_cast<std::uint64_t>(in_catalog_order[i]); });
  if (nearest_mode) {
    // Star `p` of the catalog order is star nearest.position[in_catalog_order[p]] of `stars`.
    const int per_star = nearest.per_star;
    appendPacked(out, position_bits, nearest.neighbours.size(), [&](std::uint64_t i) {
      const int of = nearest.position[in_catalog_order[i / per_star]];
      const int neighbour = nearest.neighbours[static_cast<std::size_t>(of) * per_star + i % per_star];
      return neighbour < 0 ? stars.size() : static_cast<std::uint64_t>(position[neighbour]);
    });
    // An anchor names its making star by position in `stars`; renumbered to the catalog order.
    const std::uint64_t choices = triples.triples.size();
    appendPacked(out, anchor_bits, all.size(), [&](std::uint64_t i) {
      const std::uint64_t made_by = all[i].anchor / choices;
      return static_cast<std::uint64_t>(position[stars[made_by]]) * choices + all[i].anchor % choices;
    });
  } else {
    appendPacked(out, position_bits, 4 * all.size(),
                 [&](std::uint64_t i) { return static_cast<std::uint64_t>(position[all[i / 4].pattern.stars[i % 4]]); });
  }
  appendPacked(out, 10, all.size(), [&](std::uint64_t i) { return all[i].quarters; });
  return out;
}

// Every pattern of a parsed layout names catalog stars, and every bucket lies inside the patterns:
// nothing a lookup reads from a file that passed its checksum can point outside it.
bool patternsInside(const Layout& layout, const NeighbourTriples& triples, std::uint64_t count, std::uint64_t bucket_count,
                    std::size_t catalog_size) {
  std::uint64_t previous = 0;
  for (std::uint64_t b = 0; b <= bucket_count; ++b) {
    const std::uint64_t begin = layout.bucketBegin(b);
    if (begin < previous || begin > count) return false;
    previous = begin;
  }
  if (previous != count) return false;
  const std::uint64_t pattern_stars = layout.pattern_stars.count;
  for (std::uint64_t p = 0; p < pattern_stars; ++p) {
    if (layout.pattern_stars[p] >= catalog_size) return false;
  }
  if (layout.nearest_neighbours == 0) {
    for (std::uint64_t i = 0; i < 4 * count; ++i) {
      if (layout.stars[i] >= pattern_stars) return false;
    }
    return true;
  }
  // Each pattern star's neighbour list: other pattern stars, then only "none" (their count).
  const std::uint64_t per_star = layout.nearest_neighbours;
  std::vector<std::uint8_t> listed(pattern_stars, 0);
  for (std::uint64_t p = 0; p < pattern_stars; ++p) {
    std::uint64_t n = 0;
    while (n < per_star && layout.neighbours[p * per_star + n] < pattern_stars) ++n;
    for (std::uint64_t k = n; k < per_star; ++k) {
      if (layout.neighbours[p * per_star + k] != pattern_stars) return false;
    }
    listed[p] = static_cast<std::uint8_t>(n);
  }
  const std::uint64_t choices = triples.triples.size();
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::uint64_t anchor = layout.anchors[i];
    if (choices == 0 || anchor / choices >= layout.pattern_stars.count) return false;
    if (triples.triples[anchor % choices][2] >= listed[anchor / choices]) return false;
  }
  return true;
}

// May ratio `r` of a pattern in bin `bin`, in the quarter `quarter` of it, lie within `tolerance` of
// `wanted` (as the stored 16-bit ratio of version 4 files was compared)? Generous by two units of
// that rounding, so that it never turns away a pattern the exact comparison keeps.
bool quarterMayMatch(int bin, int quarter, double bin_width, double wanted, double tolerance) {
  const double low = (bin + quarter / static_cast<double>(kQuartersPerBin)) * bin_width, high = low + bin_width / kQuartersPerBin;
  const double slack = 2.0 / 65535.0;
  return high + slack >= wanted - tolerance && low - slack <= wanted + tolerance;
}

}  // namespace

// Does each of pattern `index`'s ratios lie within `tolerance` of `wanted`, measured as version 4
// files stored them (atan2 angles, ratios rounded to 16 bits)? The angles are first taken from the
// chords by the arcsine's series, with no trigonometry: that decides every pattern clearly inside
// or outside the tolerance, and only one within the series' error of its edge is measured exactly.
bool PatternDatabase::Storage::ratiosMatch(std::uint64_t index, const std::array<double, 5>& wanted, double tolerance) const {
  const std::array<Eigen::Vector3d, 4> v = directionsOf(index);
  std::array<double, 6> chords = {(v[0] - v[1]).norm(), (v[0] - v[2]).norm(), (v[0] - v[3]).norm(),
                                  (v[1] - v[2]).norm(), (v[1] - v[3]).norm(), (v[2] - v[3]).norm()};
  std::sort(chords.begin(), chords.end());  // the angles' order: the angle grows with the chord
  std::array<double, 6> angles;
  for (int e = 0; e < 6; ++e) {
    const double c2 = chords[e] * chords[e];
    angles[e] = chords[e] * (1.0 + c2 * (1.0 / 24.0 + c2 * (3.0 / 640.0)));  // 2 asin(c / 2) to c^5
  }
  // The series' remainder (each term at most (c/2)^2 of the one before) bounds every angle's
  // error, and so each ratio's to 2 error / longest; the 16-bit rounding adds half a unit.
  const double half_chord = 0.5 * chords[5], h2 = half_chord * half_chord;
  const double remainder = (5.0 / 56.0) * half_chord * h2 * h2 * h2 / (1.0 - h2);
  const double margin = 2.0 * (2.0 * remainder + 1e-12) / angles[5] + 1.0 / 65535.0;
  bool borderline = false;
  for (int r = 0; r < 5; ++r) {
    const double off = std::abs(angles[r] / angles[5] - wanted[r]);
    if (off > tolerance + margin) return false;
    borderline = borderline || off >= tolerance - margin;
  }
  if (!borderline) return true;
  const auto edges = sortedEdges(directionsInCatalogOrder(index));
  for (int r = 0; r < 5; ++r) {
    const auto stored = static_cast<std::uint16_t>(std::lround(edges[r] / edges[5] * 65535.0));
    if (std::abs(stored / 65535.0 - wanted[r]) > tolerance) return false;
  }
  return true;
}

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
  auto storage = std::make_shared<Storage>(db.bin_width_, options.nearest_neighbours);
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
        nearestNeighbourPatternsFrom(s, stars, catalog, nearest, storage->triples, options, db.bin_width_, per_chunk[c]);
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
  storage->built = packedPayload(all, storage->buckets, stars, nearest, storage->triples, catalog.stars().size());
  storage->payload = storage->built;
  storage->layout = *parseLayout(storage->built.data(), storage->built.size(), all.size(), storage->buckets.count());
  storage->copyUnits(catalog);
  db.count_ = all.size();
  db.storage_ = std::move(storage);
  return db;
}

PatternDatabase::Pattern PatternDatabase::pattern(std::uint32_t index) const { return {storage_->starsOf(index).catalog}; }

void PatternDatabase::lookup(const std::array<double, 5>& ratios, std::vector<std::uint32_t>& out) const {
  out.clear();
  const Storage& storage = *storage_;
  const double tolerance = options_.ratio_tolerance;
  std::array<int, 5> low, high;
  for (int r = 0; r < 5; ++r) {
    low[r] = static_cast<int>(std::max(0.0, ratios[r] - tolerance) / bin_width_);
    high[r] = static_cast<int>(std::max(0.0, ratios[r] + tolerance) / bin_width_);
  }
  std::array<int, 5> bins = low;
  while (true) {
    if (const std::int64_t bucket = storage.buckets.bucketOf(bins); bucket >= 0) {
      const auto end = storage.layout.bucketBegin(static_cast<std::uint64_t>(bucket) + 1);
      for (auto index = storage.layout.bucketBegin(static_cast<std::uint64_t>(bucket)); index < end; ++index) {
        const std::uint64_t quarters = storage.layout.quarters[index];
        bool may = true;
        for (int r = 0; r < 5 && may; ++r) {
          may = quarterMayMatch(bins[r], static_cast<int>((quarters >> (2 * r)) & 3u), bin_width_, ratios[r], tolerance);
        }
        if (may && storage.ratiosMatch(index, ratios, tolerance)) {
          out.push_back(static_cast<std::uint32_t>(index));
        }
      }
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
  return storage_->payload.size() + storage_->units.size() * sizeof(Eigen::Vector3d);
}

std::string PatternDatabase::cacheFileName(const StarCatalog& catalog, const PatternDatabaseOptions& options) {
  char name[64];
  std::snprintf(name, sizeof name, "patterns-v%u-%016llx.bin", kCacheVersion,
                static_cast<unsigned long long>(cacheKey(catalog, options)));
  return name;
}

namespace {

// The cache file: this header, then the payload (the layout's header and arrays).
constexpr std::size_t kHeaderBytes = sizeof kCacheMagic + 4 + 8 + 8 + 8 + 8;

std::uint64_t checksumOf(std::span<const unsigned char> payload) {
  PayloadChecksum checksum;
  checksum.add(payload.data(), payload.size());
  return checksum.value();
}

// The whole of an open regular file, read with the size it has now (a file shortened or grown
// while it is read gives a short read or a size that no header agrees with: refused below).
bool readWholeFile(int fd, std::vector<unsigned char>& bytes) {
  struct stat status {};
  if (::fstat(fd, &status) != 0 || !S_ISREG(status.st_mode) || status.st_size < 0) return false;
  bytes.resize(static_cast<std::size_t>(status.st_size));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t got = ::read(fd, bytes.data() + done, bytes.size() - done);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    done += static_cast<std::size_t>(got);
  }
  return true;
}

}  // namespace

std::size_t PatternDatabase::fileBytes() const { return kHeaderBytes + storage_->payload.size(); }

void PatternDatabase::save(const std::string& path, const StarCatalog& catalog) const {
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    std::vector<unsigned char> header(kCacheMagic, kCacheMagic + sizeof kCacheMagic);
    appendScalar(header, kCacheVersion);
    appendScalar(header, cacheKey(catalog, options_));
    appendScalar(header, static_cast<std::uint64_t>(count_));
    appendScalar(header, static_cast<std::int64_t>(pattern_stars_));
    appendScalar(header, checksumOf(storage_->payload));
    FileWriter file(temporary, path);
    file.write(header.data(), header.size());
    file.write(storage_->payload.data(), storage_->payload.size());
    file.finish(Durability::kLater);
  });
}

std::optional<PatternDatabase> PatternDatabase::load(const std::string& path, const StarCatalog& catalog,
                                                     const PatternDatabaseOptions& options) {
  // Only a regular file can be the cache: anything else at its path (a FIFO, a device) is
  // treated as damaged and rebuilt, never opened in a way that waits. O_NONBLOCK covers a FIFO
  // that takes the file's place between the two checks.
  struct stat status {};
  if (::stat(path.c_str(), &status) != 0 || !S_ISREG(status.st_mode)) return std::nullopt;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return std::nullopt;
  const double bin_width = 2.0 * options.ratio_tolerance;
  auto storage = std::make_shared<Storage>(bin_width, options.nearest_neighbours);
  // Read, not mapped: a file truncated or rewritten in place while a run uses it would kill a
  // mapping's reader with SIGBUS at its next page. A copy in memory is checked once, below, and
  // stays whole whatever happens to the file; reading 5-15 MB from the page cache costs
  // milliseconds.
  const bool whole = readWholeFile(fd, storage->built) && storage->built.size() >= kHeaderBytes;
  ::close(fd);
  if (!whole) return std::nullopt;
  const unsigned char* bytes = storage->built.data();
  std::size_t offset = sizeof kCacheMagic;
  const auto version = readScalar<std::uint32_t>(bytes, offset);
  const auto key = readScalar<std::uint64_t>(bytes, offset);
  const auto count = readScalar<std::uint64_t>(bytes, offset);
  const auto pattern_stars = readScalar<std::int64_t>(bytes, offset);
  const auto checksum = readScalar<std::uint64_t>(bytes, offset);
  if (std::memcmp(bytes, kCacheMagic, sizeof kCacheMagic) != 0 || version != kCacheVersion || key != cacheKey(catalog, options) ||
      count > std::numeric_limits<std::uint32_t>::max()) {
    return std::nullopt;
  }
  storage->payload = {bytes + kHeaderBytes, storage->built.size() - kHeaderBytes};
  if (checksumOf(storage->payload) != checksum) return std::nullopt;
  const auto layout = parseLayout(storage->payload.data(), storage->payload.size(), count, storage->buckets.count());
  if (!layout || layout->nearest_neighbours != static_cast<std::uint32_t>(std::max(0, options.nearest_neighbours)) ||
      !patternsInside(*layout, storage->triples, count, storage->buckets.count(), catalog.stars().size())) {
    return std::nullopt;
  }
  storage->layout = *layout;
  storage->copyUnits(catalog);
  PatternDatabase db;
  db.options_ = options;
  db.bin_width_ = bin_width;
  db.pattern_stars_ = static_cast<int>(pattern_stars);
  db.count_ = count;
  db.storage_ = std::move(storage);
  return db;
}

}  // namespace starcal
