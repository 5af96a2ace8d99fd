// The making of pattern databases: the catalog thinned to its pattern stars, their 4-star patterns
// binned by edge ratios, and lookups among them. pattern_storage.cpp packs, stores and reads them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <span>
#include <stdexcept>

#include "starcal/error.hpp"
#include "starcal/identify.hpp"
#include "starcal/parallel.hpp"

#include "pattern_storage.hpp"

namespace starcal {

using namespace patterns;

namespace {

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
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

// The pattern stars of a higher catalog index than `a` within max_edge of it, ascending: the
// stars a pattern of any four stars whose lowest star is `a` is made of.
std::vector<int> laterPatternStarsNear(int a, const StarCatalog& catalog, const std::vector<std::uint8_t>& is_pattern_star,
                                       const PatternDatabaseOptions& options) {
  std::vector<int> near;
  for (int b : catalog.queryCone(catalog.stars()[a].unit, options.max_edge_deg * kDegToRad, options.max_magnitude)) {
    if (b > a && is_pattern_star[b]) near.push_back(b);
  }
  std::sort(near.begin(), near.end());
  return near;
}

// Every 4-set of pattern stars within max_edge of each other whose lowest catalog index is `a`
// (`near`: its later pattern stars within max_edge).
void patternsFrom(int a, const std::vector<int>& near, const StarCatalog& catalog, const PatternDatabaseOptions& options,
                  double bin_width, std::vector<BuiltPattern>& out) {
  const auto& all = catalog.stars();
  const double min_dot = std::cos(options.max_edge_deg * kDegToRad);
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

// May ratio `r` of a pattern in bin `bin`, in the quarter `quarter` of it, lie within `tolerance` of
// `wanted` (as the stored 16-bit ratio of version 4 files was compared)? Generous by two units of
// that rounding, so that it never turns away a pattern the exact comparison keeps.
bool quarterMayMatch(int bin, int quarter, double bin_width, double wanted, double tolerance) {
  const double low = (bin + quarter / static_cast<double>(kQuartersPerBin)) * bin_width, high = low + bin_width / kQuartersPerBin;
  const double slack = 2.0 / 65535.0;
  return high + slack >= wanted - tolerance && low - slack <= wanted + tolerance;
}

}  // namespace

int patternNeighboursFor(const StarCatalog& catalog) {
  return catalog.completeToMagnitude() > kBundledCatalogDepth ? kDeepCatalogPatternNeighbours : 0;
}

double patternFieldDeg(const CameraModel& nominal) {
  const double width_deg = fieldOfView(nominal).width_deg;
  return isPinhole(nominal.distortion_model) ? width_deg : std::min(width_deg, kFisheyePatternFieldDeg);
}

PatternDatabaseOptions patternOptionsFor(const CameraModel& nominal, const StarCatalog& catalog) {
  // The field width on a grid of 2 % steps through 20 deg: cameras whose fields differ by less
  // (one camera described with slightly different focal guesses) share one database and one
  // cache file, and a 20 deg field gets the defaults exactly.
  const double steps = std::round(std::log(patternFieldDeg(nominal) / 20.0) / std::log(1.02));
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
  ForwardPatternStars forward;
  if (options.nearest_neighbours == 0) forward.resize(stars.size());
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
        forward[s] = laterPatternStarsNear(stars[s], catalog, is_pattern_star, options);
        patternsFrom(stars[s], forward[s], catalog, options, db.bin_width_, per_chunk[c]);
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
  storage->built = packedPayload(all, storage->buckets, stars, nearest, forward, storage->triples, catalog.stars().size());
  storage->payload = storage->built;
  storage->layout = *parseLayout(storage->built.data(), storage->built.size(), all.size(), storage->buckets.count());
  storage->prepareLookups(catalog);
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
  return storage_->payload.size() + sizeof(std::uint32_t) * (storage_->blocks.size() + storage_->lowest_catalog.size() +
                                                       storage_->forward_catalog.size());  // the directions are the catalog's
}

}  // namespace starcal
