#pragma once
// The packed layout of a pattern database (docs/formats.md) and the storage a database reads
// its patterns from, shared by the making of databases (pattern_db.cpp) and their files
// (pattern_storage.cpp). Internal to the identify library.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "starcal/identify.hpp"

namespace starcal {
namespace patterns {

constexpr int kRatioBins = 64;  // per ratio; 5 ratios x 6 bits fit a 32-bit key
constexpr int kQuartersPerBin = 4;  // each pattern keeps which quarter of its bin each ratio lies in

struct BuiltPattern {
  std::uint32_t key;
  PatternDatabase::Pattern pattern;
  std::uint32_t anchor;  // nearest-neighbour patterns: its making star's position and which three neighbours
  std::uint16_t quarters;  // bits 2r, 2r+1: the quarter of its bin ratio r lies in
};

inline std::uint32_t keyOfBins(const std::array<int, 5>& bins) {
  std::uint32_t key = 0;
  for (int b : bins) key = key * kRatioBins + static_cast<std::uint32_t>(std::clamp(b, 0, kRatioBins - 1));
  return key;
}

inline std::array<int, 5> binsOfKey(std::uint32_t key) {
  std::array<int, 5> bins;
  for (int r = 4; r >= 0; --r, key /= kRatioBins) bins[r] = static_cast<int>(key % kRatioBins);
  return bins;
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

// Patterns of any four stars: each pattern star's pattern stars of a higher catalog index within
// max_edge, ascending (a pattern's lowest star and three of these make it), by position in `stars`.
using ForwardPatternStars = std::vector<std::vector<int>>;

// ---- The packed layout (docs/formats.md) -------------------------------------------------------

// Unsigned values of `bits` bits (1..57) back to back, least significant bit first, followed by 8
// zero bytes, so that any value is read with one unaligned 8-byte load.
constexpr int kMostPackedBits = 57;
inline std::size_t packedBytes(std::uint64_t count, int bits) { return static_cast<std::size_t>((count * static_cast<std::uint64_t>(bits) + 7) / 8 + 8); }

inline int bitsToHold(std::uint64_t largest) {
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
constexpr std::size_t kLayoutHeaderBytes = 8 * 4 + 3 * 8;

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
  // Patterns of any four stars: each pattern star's later pattern stars within max_edge
  // (positions; a star's list from forward_begins[p] to forward_begins[p + 1]) ...
  PackedValues forward_begins;
  PackedValues forward;
  // ... and each pattern's lowest star (its position) above three indices into that star's list,
  // of forward_bits each.
  PackedValues stars;
  int forward_bits = 1;
  PackedValues quarters;        // 10 bits a pattern: the quarter of its bin each ratio lies in
  std::uint64_t bucketBegin(std::uint64_t bucket) const { return bucket_bases[bucket / kBucketsPerBase] + bucket_offsets[bucket]; }
  // A pattern of any four stars as stored: its lowest star's position, and which three entries of
  // that star's forward list (ascending, as written) the others are.
  struct ForwardPattern {
    std::uint64_t lowest;
    std::array<std::uint64_t, 3> entries;
  };
  ForwardPattern forwardPattern(std::uint64_t index) const {
    const std::uint64_t packed = stars[index], bits = static_cast<std::uint64_t>(forward_bits);
    const std::uint64_t mask = (std::uint64_t{1} << bits) - 1;
    return {packed >> (3 * bits), {(packed >> (2 * bits)) & mask, (packed >> bits) & mask, packed & mask}};
  }
};

// The layout of a payload of `size` bytes holding `count` patterns, if it is consistent (every
// array inside the payload, and the payload exactly as long as they are).
std::optional<Layout> parseLayout(const unsigned char* payload, std::size_t size, std::uint64_t count,
                                  std::uint64_t bucket_count);

// The payload of built patterns (sorted by key): the layout's header, then its arrays.
std::vector<unsigned char> packedPayload(const std::vector<BuiltPattern>& all, const BinTuples& buckets,
                                         const std::vector<int>& stars, const NearestPatternStars& nearest,
                                         const ForwardPatternStars& forward, const NeighbourTriples& triples,
                                         std::size_t catalog_size);

// Every pattern of a parsed layout names catalog stars, and every bucket lies inside the patterns:
// nothing a lookup reads from a file that passed its checksum can point outside it.
bool patternsInside(const Layout& layout, const NeighbourTriples& triples, std::uint64_t count, std::uint64_t bucket_count,
                    std::size_t catalog_size);

}  // namespace patterns

struct PatternDatabase::Storage {
  std::vector<unsigned char> built;  // the payload of a database just built, or a cache file's bytes
  std::span<const unsigned char> payload;
  patterns::Layout layout;
  patterns::BinTuples buckets;
  patterns::NeighbourTriples triples;
  // The catalog's directions (StarCatalog::units), shared: a lookup measures candidates' ratios
  // from this compact array without reaching into the catalog's much larger records ...
  std::shared_ptr<const std::vector<Eigen::Vector3d>> units;
  // ... through the catalog indices of a candidate's stars, unpacked where a lookup reads them:
  // for nearest-neighbour patterns a block for each pattern star of its own index and its
  // neighbours' (a candidate's four in one place, not four); for patterns of any four stars each
  // pattern star's and each forward list entry's.
  std::vector<std::uint32_t> blocks, lowest_catalog, forward_catalog;
  Storage(double bin_width, int nearest_neighbours) : buckets(bin_width), triples(nearest_neighbours) {}
  std::uint64_t blockSize() const { return 1 + layout.nearest_neighbours; }
  void prepareLookups(const StarCatalog& catalog) {
    units = catalog.units();
    const std::uint64_t pattern_stars = layout.pattern_stars.count;
    if (layout.nearest_neighbours == 0) {
      lowest_catalog.resize(pattern_stars);
      for (std::uint64_t p = 0; p < pattern_stars; ++p) lowest_catalog[p] = static_cast<std::uint32_t>(layout.pattern_stars[p]);
      forward_catalog.resize(layout.forward.count);
      for (std::uint64_t e = 0; e < layout.forward.count; ++e) forward_catalog[e] = lowest_catalog[layout.forward[e]];
      return;
    }
    blocks.assign(pattern_stars * blockSize(), 0);  // a missing neighbour stays 0: no pattern names it
    for (std::uint64_t p = 0; p < pattern_stars; ++p) {
      blocks[p * blockSize()] = static_cast<std::uint32_t>(layout.pattern_stars[p]);
      for (std::uint64_t k = 0; k < layout.nearest_neighbours; ++k) {
        const std::uint64_t neighbour = layout.neighbours[p * layout.nearest_neighbours + k];
        if (neighbour < pattern_stars) blocks[p * blockSize() + 1 + k] = static_cast<std::uint32_t>(layout.pattern_stars[neighbour]);
      }
    }
  }
  // A pattern of any four stars: its stars' positions among the pattern stars, ascending (the
  // order of their catalog indices).
  std::array<std::uint64_t, 4> forwardPositionsOf(std::uint64_t index) const {
    const auto [lowest, entries] = layout.forwardPattern(index);
    const std::uint64_t begin = layout.forward_begins[lowest];
    return {lowest, layout.forward[begin + entries[0]], layout.forward[begin + entries[1]], layout.forward[begin + entries[2]]};
  }
  // A nearest-neighbour pattern: its making star's position and its three neighbours'.
  std::array<std::uint64_t, 4> anchoredPositionsOf(std::uint64_t index) const {
    const std::uint64_t anchor = layout.anchors[index], choices = triples.triples.size();
    const std::uint64_t position = anchor / choices, list = position * layout.nearest_neighbours;
    const std::array<int, 3>& triple = triples.triples[anchor % choices];
    return {position, layout.neighbours[list + triple[0]], layout.neighbours[list + triple[1]], layout.neighbours[list + triple[2]]};
  }
  // Pattern `index`'s four directions, in no particular order.
  std::array<Eigen::Vector3d, 4> directionsOf(std::uint64_t index) const {
    const std::vector<Eigen::Vector3d>& u = *units;
    if (layout.nearest_neighbours == 0) {
      const auto [lowest, entries] = layout.forwardPattern(index);
      const std::uint32_t* list = forward_catalog.data() + layout.forward_begins[lowest];
      return {u[lowest_catalog[lowest]], u[list[entries[0]]], u[list[entries[1]]], u[list[entries[2]]]};
    }
    const std::uint64_t anchor = layout.anchors[index], choices = triples.triples.size();
    const std::uint32_t* block = blocks.data() + anchor / choices * blockSize();
    const std::array<int, 3>& triple = triples.triples[anchor % choices];
    return {u[block[0]], u[block[1 + triple[0]]], u[block[1 + triple[1]]], u[block[1 + triple[2]]]};
  }
  // ... and in the order of its stars' catalog indices, the order its ratios were measured in.
  std::array<Eigen::Vector3d, 4> directionsInCatalogOrder(std::uint64_t index) const {
    const Stars stars = starsOf(index);
    const std::vector<Eigen::Vector3d>& u = *units;
    return {u[stars.catalog[0]], u[stars.catalog[1]], u[stars.catalog[2]], u[stars.catalog[3]]};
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
    const bool any_four = layout.nearest_neighbours == 0;
    const std::array<std::uint64_t, 4> p = any_four ? forwardPositionsOf(index) : anchoredPositionsOf(index);
    for (int k = 0; k < 4; ++k) {
      s.position[k] = static_cast<std::uint32_t>(p[k]);
      s.catalog[k] = static_cast<std::uint32_t>(layout.pattern_stars[p[k]]);
    }
    if (any_four) return s;  // ascending by catalog index as stored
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

}  // namespace starcal
