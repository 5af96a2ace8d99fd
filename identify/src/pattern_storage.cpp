// The stored side of pattern databases: their packed layout (written, parsed, checked) and their
// cache files (saved, read and verified). pattern_db.cpp makes the patterns.
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <span>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "starcal/checksum.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"

#include "pattern_storage.hpp"

namespace starcal {
namespace patterns {

// The layout of a payload of `size` bytes holding `count` patterns, if it is consistent (every
// array inside the payload, and the payload exactly as long as they are).
std::optional<Layout> parseLayout(const unsigned char* payload, std::size_t size, std::uint64_t count,
                                  std::uint64_t bucket_count) {
  if (size < kLayoutHeaderBytes || count > 8 * static_cast<std::uint64_t>(size)) return std::nullopt;
  std::size_t offset = 0;
  std::array<std::uint32_t, 8> fields;
  for (auto& field : fields) field = readScalar<std::uint32_t>(payload, offset);
  const auto file_buckets = readScalar<std::uint64_t>(payload, offset);
  const auto pattern_star_count = readScalar<std::uint64_t>(payload, offset);
  const auto forward_count = readScalar<std::uint64_t>(payload, offset);
  const auto [nearest_neighbours, star_bits, anchor_bits, base_bits, offset_bits, position_bits, forward_bits, forward_begin_bits] =
      fields;
  const auto bitsOk = [](std::uint32_t bits) { return bits >= 1 && bits <= kMostPackedBits; };
  const bool counts_ok = pattern_star_count <= 8 * static_cast<std::uint64_t>(size) && forward_count <= 8 * static_cast<std::uint64_t>(size);
  if (file_buckets != bucket_count || nearest_neighbours > 64 || !bitsOk(position_bits) || !bitsOk(star_bits) || !bitsOk(anchor_bits) ||
      !bitsOk(base_bits) || !bitsOk(offset_bits) || !bitsOk(forward_begin_bits) || forward_bits < 1 ||
      !bitsOk(position_bits + 3 * forward_bits) || !counts_ok) {
    return std::nullopt;
  }
  Layout layout;
  layout.nearest_neighbours = nearest_neighbours;
  layout.forward_bits = static_cast<int>(forward_bits);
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
    inside = inside && take(layout.forward_begins, forward_begin_bits, pattern_star_count + 1) &&
             take(layout.forward, position_bits, forward_count) && take(layout.stars, position_bits + 3 * forward_bits, count);
  }
  inside = inside && take(layout.quarters, 10, count);

  if (!inside || offset != size) return std::nullopt;
  return layout;
}

// The payload of built patterns (sorted by key): the layout's header, then its arrays.
namespace {

// A pattern of any four stars as stored: its lowest star's position (in catalog order) above the
// indices of the other three in that star's forward list.
struct ForwardPacking {
  int forward_bits = 1;
  std::uint64_t longest_list = 0, listed = 0;
  ForwardPacking(const ForwardPatternStars& forward) {
    for (const auto& list : forward) {
      longest_list = std::max<std::uint64_t>(longest_list, list.size());
      listed += list.size();
    }
    forward_bits = bitsToHold(std::max<std::uint64_t>(1, longest_list) - 1);
  }
};

std::uint64_t forwardPatternValue(const BuiltPattern& p, const ForwardPatternStars& forward, const std::vector<int>& in_stars,
                                  const std::vector<int>& position, int forward_bits) {
  const std::vector<int>& list = forward[static_cast<std::size_t>(in_stars[p.pattern.stars[0]])];
  std::uint64_t value = static_cast<std::uint64_t>(position[p.pattern.stars[0]]);
  for (int k = 1; k < 4; ++k) {
    const auto at = std::lower_bound(list.begin(), list.end(), static_cast<int>(p.pattern.stars[k]));
    if (at == list.end() || *at != static_cast<int>(p.pattern.stars[k])) throw std::logic_error("a pattern's star is not in its lowest star's list");
    value = (value << forward_bits) | static_cast<std::uint64_t>(at - list.begin());
  }
  return value;
}

}  // namespace

// The payload of built patterns (sorted by key): the layout's header, then its arrays.
std::vector<unsigned char> packedPayload(const std::vector<BuiltPattern>& all, const BinTuples& buckets,
                                         const std::vector<int>& stars, const NearestPatternStars& nearest,
                                         const ForwardPatternStars& forward, const NeighbourTriples& triples,
                                         std::size_t catalog_size) {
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
  const ForwardPacking packing(nearest_mode ? ForwardPatternStars{} : forward);
  const int star_bits = bitsToHold(catalog_size);
  const int anchor_bits = bitsToHold(std::max<std::uint64_t>(1, stars.size() * triples.triples.size()));
  const int base_bits = bitsToHold(all.size()), offset_bits = bitsToHold(largest_offset);
  const int forward_begin_bits = bitsToHold(packing.listed);
  std::vector<unsigned char> out;
  const int position_bits = bitsToHold(stars.size());  // the pattern stars' count itself: none
  if (position_bits + 3 * packing.forward_bits > kMostPackedBits) throw std::length_error("pattern stars too many to pack");
  for (int field : {nearest.per_star, star_bits, anchor_bits, base_bits, offset_bits, position_bits, packing.forward_bits, forward_begin_bits}) {
    appendScalar(out, static_cast<std::uint32_t>(field));
  }
  appendScalar(out, static_cast<std::uint64_t>(buckets.count()));
  appendScalar(out, static_cast<std::uint64_t>(stars.size()));
  appendScalar(out, packing.listed);
  appendPacked(out, base_bits, (buckets.count() + kBucketsPerBase) / kBucketsPerBase,
               [&](std::uint64_t i) { return begins[i * kBucketsPerBase]; });
  appendPacked(out, offset_bits, begins.size(), [&](std::uint64_t b) { return begins[b] - begins[b / kBucketsPerBase * kBucketsPerBase]; });
  // The pattern stars in catalog order: a catalog's neighbouring records are mostly neighbours in
  // the sky too, so a database's directions are gathered from the catalog in one sweep.
  std::vector<int> in_catalog_order = stars;
  std::sort(in_catalog_order.begin(), in_catalog_order.end());
  std::vector<int> position(catalog_size, -1), in_stars(catalog_size, -1);
  for (std::size_t p = 0; p < in_catalog_order.size(); ++p) position[in_catalog_order[p]] = static_cast<int>(p);
  for (std::size_t p = 0; p < stars.size(); ++p) in_stars[stars[p]] = static_cast<int>(p);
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
    // The forward lists in catalog order, each naming its stars by position in that order.
    std::vector<int> listed_in_order;
    listed_in_order.reserve(packing.listed);
    std::vector<std::uint64_t> list_begins{0};
    for (int owner : in_catalog_order) {
      for (int star : forward[static_cast<std::size_t>(in_stars[owner])]) listed_in_order.push_back(position[star]);
      list_begins.push_back(listed_in_order.size());
    }
    appendPacked(out, forward_begin_bits, list_begins.size(), [&](std::uint64_t i) { return list_begins[i]; });
    appendPacked(out, position_bits, listed_in_order.size(), [&](std::uint64_t i) { return static_cast<std::uint64_t>(listed_in_order[i]); });
    appendPacked(out, position_bits + 3 * packing.forward_bits, all.size(),
                 [&](std::uint64_t i) { return forwardPatternValue(all[i], forward, in_stars, position, packing.forward_bits); });
  }
  appendPacked(out, 10, all.size(), [&](std::uint64_t i) { return all[i].quarters; });
  return out;
}

namespace {

// Each forward list lies inside the lists, names later pattern stars, ascending; each pattern
// names its lowest star and three of that star's list, in order.
bool forwardPatternsInside(const Layout& layout, std::uint64_t count) {
  const std::uint64_t pattern_stars = layout.pattern_stars.count;
  if (layout.forward_begins[0] != 0 || layout.forward_begins[pattern_stars] != layout.forward.count) return false;
  for (std::uint64_t p = 0; p < pattern_stars; ++p) {
    const std::uint64_t begin = layout.forward_begins[p], end = layout.forward_begins[p + 1];
    if (end < begin || end > layout.forward.count) return false;
    std::uint64_t previous = p;
    for (std::uint64_t e = begin; e < end; ++e) {
      if (layout.forward[e] <= previous || layout.forward[e] >= pattern_stars) return false;
      previous = layout.forward[e];
    }
  }
  for (std::uint64_t i = 0; i < count; ++i) {
    const auto [lowest, entries] = layout.forwardPattern(i);
    if (lowest >= pattern_stars) return false;
    const std::uint64_t length = layout.forward_begins[lowest + 1] - layout.forward_begins[lowest];
    if (!(entries[0] < entries[1] && entries[1] < entries[2] && entries[2] < length)) return false;
  }
  return true;
}

}  // namespace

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
  if (layout.nearest_neighbours == 0) return forwardPatternsInside(layout, count);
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

}  // namespace patterns

using namespace patterns;

namespace {

// Bump when the file layout or the way patterns are formed changes: older files are rebuilt.
// 3: a faster payload checksum, and the key array aligned to 4 bytes for reading it in place.
// 4: 32-bit star indices (the deep catalog holds more than 65 535 stars).
// 5: packed patterns in buckets of ratio bins, without their ratios: a third of the size.
// 6: a pattern of any four stars as its lowest star and three of that star's later neighbours.
constexpr std::uint32_t kCacheVersion = 6;
constexpr char kCacheMagic[8] = {'S', 'C', 'P', 'A', 'T', 'D', 'B', '\n'};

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
  storage->prepareLookups(catalog);
  PatternDatabase db;
  db.options_ = options;
  db.bin_width_ = bin_width;
  db.pattern_stars_ = static_cast<int>(pattern_stars);
  db.count_ = count;
  db.storage_ = std::move(storage);
  return db;
}

}  // namespace starcal
