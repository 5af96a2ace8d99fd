#include "starcal/stellarium_stars.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <numbers>
#include <numeric>
#include <regex>
#include <sstream>

#include "starcal/error.hpp"

// The format, as Stellarium 0.22 reads it (src/core/modules/ZoneArray.cpp, Star.hpp and
// src/core/StelGeodesicGrid.cpp of its source):
//   header, 8 little-endian 32-bit words: magic, data type, major, minor, geodesic level,
//     mag_min (milli-mag), mag_range (milli-mag), mag_steps;
//   20*4^level star counts (uint32), one per zone in zone-number order;
//   the records, zone after zone.
// A record holds integer tangent-plane coordinates x0, x1 of its star in its zone's frame
// (centre, axis0 = east of the centre, axis1 = north of it), in units of
// star_position_scale / MaxPosVal, and their rates dx0, dx1 in 0.1 mas/yr from J2000.0.

namespace starcal {
namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

// The first four bytes read as a little-endian word (ZoneArray.hpp's FILE_MAGIC*).
constexpr std::uint32_t kMagicLittleEndian = 0x835f040a;
constexpr std::uint32_t kMagicBigEndian = 0x0a045f83;
constexpr std::uint32_t kMagicNative = 0x835f040b;

constexpr std::size_t kHeaderBytes = 8 * 4;
constexpr std::int32_t kMaxHip = 120416;  // Stellarium's NR_OF_HIP
// Stellarium's deepest file is level 8 (1.3 million zones); more is a corrupt header.
constexpr std::uint32_t kMaxLevel = 8;
constexpr double kMasToRad = std::numbers::pi / (180.0 * 3600.0 * 1000.0);
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// The record layouts of Stellarium 0.22. max_minor: the newest file version of the legacy
// layout (0.22 ships 0v0_8, 1v0_4 and offers 2v0_1); later minors are refused rather than
// guessed at (Stellarium 24+ writes a different, Gaia-era format under the same magic and
// major 0). Star3 files (levels 5-8, V 12 to 18, downloaded on request) are recognised so that a
// folder holding them still reads to a brighter limit, but their records are not decoded.
struct Layout {
  std::uint32_t type;
  const char* name;
  std::size_t record_bytes;
  double max_pos;  // Star::MaxPosVal: the integer that spans star_position_scale
  std::uint32_t max_minor;
  bool decoded;
};
constexpr std::array<Layout, 3> kLayouts{{
    {0, "Star1 (Hipparcos)", 28, 2147483647.0, 8, true},
    {1, "Star2 (Tycho-2)", 10, (1 << 19) - 1, 4, true},
    {2, "Star3 (faint stars)", 6, (1 << 17) - 1, 1, false},
}};

struct Header {
  std::uint32_t magic = 0, type = 0, major = 0, minor = 0, level = 0;
  std::int32_t mag_min = 0, mag_range = 0, mag_steps = 0;
};

// One record, unpacked.
struct Packed {
  std::int32_t hip = 0;
  std::int32_t x0 = 0, x1 = 0;
  std::int32_t dx0 = 0, dx1 = 0;
  std::uint32_t mag = 0;
};

struct Zone {
  Vec3 center, axis0, axis1;
};

struct Triangle {
  Vec3 c0, c1, c2;
};

// Every field is assembled from bytes, so the host's byte order and bitfield layout never matter.
std::uint32_t uint32At(const unsigned char* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

std::int32_t int32At(const unsigned char* p) { return static_cast<std::int32_t>(uint32At(p)); }

// `count` bits (<= 32) starting at bit `first`, bit 0 being the lowest bit of byte 0: the order
// in which GCC packs the little-endian bitfields the Tycho records were written from.
std::uint32_t bitField(const unsigned char* p, int first, int count) {
  std::uint64_t window = 0;
  for (int byte = (first + count - 1) / 8; byte >= first / 8; --byte)
    window = window << 8 | p[byte];
  return static_cast<std::uint32_t>((window >> (first % 8)) & ((std::uint64_t{1} << count) - 1));
}

std::int32_t signedBitField(const unsigned char* p, int first, int count) {
  const std::int64_t value = bitField(p, first, count);
  const std::int64_t sign = std::int64_t{1} << (count - 1);
  return static_cast<std::int32_t>((value ^ sign) - sign);
}

// Star1, 28 bytes: hip (24-bit signed), component ids (8), x0, x1 (int32), B-V index (8),
// mag (8), spectral index (16), dx0, dx1, parallax (int32).
Packed unpackStar1(const unsigned char* p) {
  Packed s;
  s.hip = signedBitField(p, 0, 24);
  s.x0 = int32At(p + 4);
  s.x1 = int32At(p + 8);
  s.mag = p[13];
  s.dx0 = int32At(p + 16);
  s.dx1 = int32At(p + 20);
  return s;
}

// Star2, 10 bytes of bitfields: x0:20, x1:20, dx0:14, dx1:14 (signed), B-V:7, mag:5.
Packed unpackStar2(const unsigned char* p) {
  Packed s;
  s.x0 = signedBitField(p, 0, 20);
  s.x1 = signedBitField(p, 20, 20);
  s.dx0 = signedBitField(p, 40, 14);
  s.dx1 = signedBitField(p, 54, 14);
  s.mag = bitField(p, 75, 5);
  return s;
}

// The icosahedron of StelGeodesicGrid.cpp: its corners and its 20 faces, in zone-number order.
std::array<Vec3, 12> icosahedronCorners() {
  const double g = 0.5 * (1.0 + std::sqrt(5.0));
  const double b = 1.0 / std::sqrt(1.0 + g * g);
  const double a = b * g;
  return {Vec3(a, -b, 0), Vec3(a, b, 0), Vec3(-a, b, 0), Vec3(-a, -b, 0),
          Vec3(0, a, -b), Vec3(0, a, b), Vec3(0, -a, b), Vec3(0, -a, -b),
          Vec3(-b, 0, a), Vec3(b, 0, a), Vec3(b, 0, -a), Vec3(-b, 0, -a)};
}

constexpr int kFaces[20][3] = {{1, 0, 10}, {0, 1, 9},  {0, 9, 6},   {9, 8, 6},   {0, 7, 10},
                               {6, 7, 0},  {7, 6, 3},  {6, 8, 3},   {11, 10, 7}, {7, 3, 11},
                               {3, 2, 11}, {2, 3, 8},  {10, 11, 4}, {2, 4, 11},  {5, 4, 2},
                               {2, 8, 5},  {4, 1, 10}, {4, 5, 1},   {5, 9, 1},   {8, 9, 5}};

// Splits `t` (zone `index`) `depth` more times. As in StelGeodesicGrid::initTriangle, zone i's
// children are 4i+0..3: the three corner triangles (at c0, c1, c2) and then the middle one, with
// e0, e1, e2 the edge midpoints opposite c0, c1, c2; corner order decides the numbering.
void subdivide(const Triangle& t, int depth, std::size_t index, std::vector<Triangle>& out) {
  if (depth == 0) {
    out[index] = t;
    return;
  }
  const Vec3 e0 = (t.c1 + t.c2).normalized();
  const Vec3 e1 = (t.c2 + t.c0).normalized();
  const Vec3 e2 = (t.c0 + t.c1).normalized();
  subdivide({t.c0, e2, e1}, depth - 1, 4 * index + 0, out);
  subdivide({e2, t.c1, e0}, depth - 1, 4 * index + 1, out);
  subdivide({e1, e0, t.c2}, depth - 1, 4 * index + 2, out);
  subdivide({e0, e1, e2}, depth - 1, 4 * index + 3, out);
}

std::vector<Triangle> trianglesOfLevel(int level) {
  const std::array<Vec3, 12> corners = icosahedronCorners();
  std::vector<Triangle> out(std::size_t{20} << (2 * level));
  for (std::size_t face = 0; face < 20; ++face) {
    const Triangle t{corners[kFaces[face][0]], corners[kFaces[face][1]], corners[kFaces[face][2]]};
    subdivide(t, level, face, out);
  }
  return out;
}

// ZoneArray::initTriangle: the centre is the normalised corner sum, axis0 points east from it.
Zone zoneFrame(const Triangle& t) {
  Zone z;
  z.center = (t.c0 + t.c1 + t.c2).normalized();
  z.axis0 = Vec3::UnitZ().cross(z.center).normalized();
  z.axis1 = z.center.cross(z.axis0);
  return z;
}

// The largest gnomonic coordinate of the triangle's corners in its zone's frame: the positions
// are scaled by the maximum of this over the level, so that MaxPosVal reaches every corner.
double cornerExtent(const Triangle& t, const Zone& z) {
  double extent = 0.0;
  for (const Vec3* c : {&t.c0, &t.c1, &t.c2}) {
    const double along = c->dot(z.center);
    extent =
        std::max({extent, std::abs(c->dot(z.axis0)) / along, std::abs(c->dot(z.axis1)) / along});
  }
  return extent;
}

struct Grid {
  std::vector<Zone> zones;
  double position_scale = 0.0;  // star_position_scale before the division by MaxPosVal
};

Grid makeGrid(int level) {
  Grid grid;
  const std::vector<Triangle> triangles = trianglesOfLevel(level);
  grid.zones.reserve(triangles.size());
  for (const Triangle& t : triangles) {
    grid.zones.push_back(zoneFrame(t));
    grid.position_scale = std::max(grid.position_scale, cornerExtent(t, grid.zones.back()));
  }
  return grid;
}

std::string hex(std::uint32_t value) {
  std::ostringstream out;
  out << "0x" << std::hex << value;
  return out.str();
}

std::string magnitudeText(double vmag) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(2) << vmag;
  return out.str();
}

Header parseHeader(const std::string& path, const unsigned char* p) {
  Header h;
  h.magic = uint32At(p);
  if (h.magic == kMagicBigEndian)
    throw InputError(path +
                     ": big-endian (byte-swapped) Stellarium catalogue; only the "
                     "little-endian files Stellarium installs are supported");
  if (h.magic == kMagicNative)
    throw InputError(path +
                     ": Stellarium catalogue in a compiler-native record layout "
                     "(magic 0x835f040b); only the portable little-endian files are "
                     "supported");
  if (h.magic != kMagicLittleEndian)
    throw InputError(path + ": bad magic " + hex(h.magic) + " (not a Stellarium star catalogue)");
  h.type = uint32At(p + 4);
  h.major = uint32At(p + 8);
  h.minor = uint32At(p + 12);
  h.level = uint32At(p + 16);
  h.mag_min = int32At(p + 20);
  h.mag_range = int32At(p + 24);
  h.mag_steps = int32At(p + 28);
  return h;
}

const Layout& checkedLayout(const std::string& path, const Header& h) {
  const auto layout = std::find_if(kLayouts.begin(), kLayouts.end(),
                                   [&](const Layout& l) { return l.type == h.type; });
  if (layout == kLayouts.end())
    throw InputError(path + ": unknown data type " + std::to_string(h.type));
  const std::string version = std::to_string(h.major) + "." + std::to_string(h.minor);
  if (h.major != 0 || h.minor > layout->max_minor)
    throw InputError(path + ": unsupported " + layout->name + " file version " + version +
                     " (known: 0.0 to 0." + std::to_string(layout->max_minor) +
                     "; Stellarium 24+ catalogues are a different format)");
  if (h.level > kMaxLevel)
    throw InputError(path + ": implausible geodesic level " + std::to_string(h.level));
  if (h.mag_range <= 0 || h.mag_steps <= 0)
    throw InputError(path + ": bad magnitude scale (range " + std::to_string(h.mag_range) +
                     ", steps " + std::to_string(h.mag_steps) + ")");
  return *layout;
}

// The first `limit` bytes (fewer when the file is shorter).
std::vector<unsigned char> readBytes(const std::string& path, std::size_t limit) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::vector<unsigned char> bytes(limit);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(limit));
  if (in.bad()) throw InputError(path + ": read error");
  bytes.resize(static_cast<std::size_t>(in.gcount()));
  return bytes;
}

std::vector<unsigned char> readWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path + ": cannot open file");
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(path + ": cannot determine the file's size");
  std::vector<unsigned char> bytes(static_cast<std::size_t>(size));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())))
    throw InputError(path + ": read error");
  return bytes;
}

// The zone star counts, after checking that they and the records fill the file exactly.
std::vector<std::uint32_t> zoneCounts(const std::string& path,
                                      const std::vector<unsigned char>& bytes, std::size_t zones,
                                      const Layout& layout) {
  const std::size_t counts_end = kHeaderBytes + 4 * zones;
  if (bytes.size() < counts_end)
    throw InputError(path + ": truncated: " + std::to_string(bytes.size()) + " bytes, the " +
                     std::to_string(zones) + " zone counts end at " + std::to_string(counts_end));
  std::vector<std::uint32_t> counts(zones);
  std::uint64_t stars = 0;
  for (std::size_t z = 0; z < zones; ++z)
    stars += counts[z] = uint32At(&bytes[kHeaderBytes + 4 * z]);
  const std::uint64_t expected = counts_end + stars * layout.record_bytes;
  if (bytes.size() < expected)
    throw InputError(path + ": truncated: " + std::to_string(bytes.size()) + " bytes, the zone " +
                     "counts promise " + std::to_string(stars) + " records ending at " +
                     std::to_string(expected));
  if (bytes.size() > expected)
    throw InputError(path + ": " + std::to_string(bytes.size() - expected) + " bytes after the " +
                     "last of " + std::to_string(stars) + " " + layout.name + " records (not " +
                     "the layout its header names?)");
  return counts;
}

double degrees360(double radians) {
  const double deg = radians * kRadToDeg;
  return deg < 0.0 ? deg + 360.0 : deg;
}

// Position and proper motion of a record in zone `z`; `unit` is star_position_scale/MaxPosVal.
void placeStar(const Packed& s, const Zone& z, double unit, StellariumStar& out) {
  const Vec3 p = z.center + (s.x0 * unit) * z.axis0 + (s.x1 * unit) * z.axis1;
  const double length = p.norm();
  const Vec3 u = p / length;
  out.ra_deg = degrees360(std::atan2(u.y(), u.x()));
  out.dec_deg = std::atan2(u.z(), std::hypot(u.x(), u.y())) * kRadToDeg;
  // Stellarium moves p by (dx0*axis0 + dx1*axis1) * 0.1 mas/yr. Its catalogue builder stored
  // pmRA*, pmDE as the rates of u's components along axis0, axis1 (the zone's east and north
  // standing in for the star's own), so those rates give the catalogue's values back (checked
  // against hip_pm.dat: 0.03 mas/yr median); the star's own east/north instead would turn them
  // by up to 30 degrees in level 1-2 zones near the poles, up to 90 in level 0's.
  const Vec3 p_rate = (s.dx0 * z.axis0 + s.dx1 * z.axis1) * (0.1 * kMasToRad);
  const Vec3 u_rate = (p_rate - u * u.dot(p_rate)) / length;
  out.pm_ra_mas_per_year = u_rate.dot(z.axis0) / kMasToRad;
  out.pm_dec_mas_per_year = u_rate.dot(z.axis1) / kMasToRad;
}

double magnitudeOf(const Header& h, std::uint32_t step) {
  return 0.001 * (h.mag_min + static_cast<double>(step) * h.mag_range / h.mag_steps);
}

void readCatalogue(const std::string& path, double max_vmag, std::vector<StellariumStar>& out) {
  const std::vector<unsigned char> bytes = readWholeFile(path);
  if (bytes.size() < kHeaderBytes)
    throw InputError(path + ": truncated: " + std::to_string(bytes.size()) + "-byte file, the " +
                     "header alone is 32 bytes");
  const Header h = parseHeader(path, bytes.data());
  const Layout& layout = checkedLayout(path, h);
  if (!layout.decoded)
    throw InputError(path + ": " + layout.name + " records (data type " + std::to_string(h.type) +
                     ") are not supported; a magnitude limit brighter than V " +
                     magnitudeText(0.001 * h.mag_min) + " skips this file");
  // The counts are checked against the file's size before the grid is built, so that a corrupt
  // level fails on its own, not after allocating millions of zones.
  const std::vector<std::uint32_t> counts =
      zoneCounts(path, bytes, std::size_t{20} << (2 * h.level), layout);
  const Grid grid = makeGrid(static_cast<int>(h.level));
  const double unit = grid.position_scale / layout.max_pos;
  // Growing the output star by star costs more than decoding it.
  out.reserve(out.size() + std::accumulate(counts.begin(), counts.end(), std::size_t{0}));
  const unsigned char* const first = bytes.data() + kHeaderBytes + 4 * grid.zones.size();
  const unsigned char* record = first;
  for (std::size_t z = 0; z < grid.zones.size(); ++z) {
    for (std::uint32_t i = 0; i < counts[z]; ++i, record += layout.record_bytes) {
      const Packed s = layout.type == 0 ? unpackStar1(record) : unpackStar2(record);
      if (s.hip < 0 || s.hip > kMaxHip)
        throw InputError(path + ": record at byte " + std::to_string(record - bytes.data()) +
                         ": HIP number " + std::to_string(s.hip) + " out of range");
      StellariumStar star;
      star.vmag = magnitudeOf(h, s.mag);
      if (star.vmag > max_vmag) continue;
      star.hip = s.hip;
      star.level = static_cast<int>(h.level);
      star.record = (record - first) / static_cast<std::ptrdiff_t>(layout.record_bytes);
      placeStar(s, grid.zones[z], unit, star);
      out.push_back(star);
    }
  }
}

struct CatalogueFile {
  std::string path;
  int level = 0;
  std::uint32_t type = 0;
};

// stars_<level>_<type>v<major>_<minor>.cat, the names Stellarium gives its zone files (the
// stars_hip_*.cat files beside them are tables of names, not stars).
std::vector<CatalogueFile> catalogueFiles(const std::string& dir) {
  static const std::regex kName(R"(stars_(\d{1,2})_(\d{1,2})v\d+_\d+\.cat)");
  std::map<int, CatalogueFile> by_level;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (!entry.is_regular_file() || !std::regex_match(name, m, kName)) continue;
    const CatalogueFile file{entry.path().string(), std::stoi(m[1].str()),
                             static_cast<std::uint32_t>(std::stoul(m[2].str()))};
    const auto [it, added] = by_level.emplace(file.level, file);
    if (!added)
      throw InputError(dir + ": two star catalogues for level " + std::to_string(file.level) +
                       ": " + fs::path(it->second.path).filename().string() + " and " + name);
  }
  std::vector<CatalogueFile> files;
  for (const auto& [level, file] : by_level) files.push_back(file);
  return files;
}

// The header alone: enough to skip a file whose brightest possible star is fainter than wanted,
// and to catch a file whose name disagrees with what it holds.
Header peekHeader(const CatalogueFile& file) {
  const std::vector<unsigned char> bytes = readBytes(file.path, kHeaderBytes);
  if (bytes.size() < kHeaderBytes)
    throw InputError(file.path + ": truncated: " + std::to_string(bytes.size()) + "-byte file, " +
                     "the header alone is 32 bytes");
  const Header h = parseHeader(file.path, bytes.data());
  checkedLayout(file.path, h);
  if (h.level != static_cast<std::uint32_t>(file.level) || h.type != file.type)
    throw InputError(file.path + ": the name says level " + std::to_string(file.level) + ", type " +
                     std::to_string(file.type) + " but the header says level " +
                     std::to_string(h.level) + ", type " + std::to_string(h.type));
  return h;
}

}  // namespace

std::vector<StellariumStar> readStellariumStars(const std::string& dir, double max_vmag) {
  if (std::isnan(max_vmag)) throw InputError(dir + ": the magnitude limit is not a number");
  std::error_code error;
  if (!fs::is_directory(dir, error))
    throw InputError(dir + ": no such folder (Stellarium star catalogues expected)");
  std::vector<CatalogueFile> files;
  try {
    files = catalogueFiles(dir);
  } catch (const fs::filesystem_error& e) {
    throw InputError(dir + ": cannot list the folder (" + e.code().message() + ")");
  }
  if (files.empty())
    throw InputError(dir +
                     ": no Stellarium star catalogue (stars_<level>_<type>v<major>_<minor>"
                     ".cat) in this folder");
  std::vector<StellariumStar> stars;
  for (const CatalogueFile& file : files) {
    if (0.001 * peekHeader(file).mag_min > max_vmag) continue;
    readCatalogue(file.path, max_vmag, stars);
  }
  return stars;
}

}  // namespace starcal
