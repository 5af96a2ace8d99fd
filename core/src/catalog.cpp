#include "starcal/catalog.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "starcal/checksum.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"

namespace starcal {
namespace {

constexpr int kMaxHr = 100000;

std::vector<std::string> splitCsv(const std::string& line, int max_fields) {
  // The name is the last field and may itself not contain commas in the bundled file, but a
  // user's catalog might: everything after the fourth comma is the name.
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (static_cast<int>(fields.size()) < max_fields - 1) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string::npos) break;
    fields.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
  fields.push_back(line.substr(start));
  return fields;
}

double parseNumber(const std::string& text, const std::string& where, const char* field) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end == text.c_str() || *end != '\0' || !std::isfinite(value)) {
    throw InputError(where + ": field '" + field + "' is not a number: '" + text + "'");
  }
  return value;
}

}  // namespace

namespace {

// The CSV's columns: the bundled file has no proper motions; a file with them names them
// before the name, which is last because it may hold commas.
struct CsvLayout {
  bool has_proper_motion = false;
  int fields = 5;
};

CsvLayout csvLayout(const std::string& header, const std::string& path) {
  if (header.rfind("hr,ra_deg,dec_deg,vmag,pm_ra_mas_per_year,pm_dec_mas_per_year,name", 0) == 0) return {true, 7};
  if (header.rfind("hr,ra_deg,dec_deg,vmag", 0) == 0) return {false, 5};
  throw InputError(path + ": not a starcal catalog (expected header 'hr,ra_deg,dec_deg,vmag,name' or "
                   "'hr,ra_deg,dec_deg,vmag,pm_ra_mas_per_year,pm_dec_mas_per_year,name')");
}

CatalogStar starFromCsv(const std::vector<std::string>& fields, const CsvLayout& layout, const std::string& where) {
  if (static_cast<int>(fields.size()) < layout.fields - 1) {
    throw InputError(where + ": expected " + std::to_string(layout.fields) + " comma-separated fields");
  }
  CatalogStar star;
  const double hr = parseNumber(fields[0], where, "hr");
  if (hr < 1 || hr >= kMaxHr || hr != std::floor(hr)) {
    throw InputError(where + ": field 'hr' must be an integer in [1, " + std::to_string(kMaxHr) + ")");
  }
  star.id = hrStar(static_cast<std::int64_t>(hr));
  star.ra_deg = parseNumber(fields[1], where, "ra_deg");
  star.dec_deg = parseNumber(fields[2], where, "dec_deg");
  star.vmag = parseNumber(fields[3], where, "vmag");
  if (star.ra_deg < 0.0 || star.ra_deg >= 360.0) throw InputError(where + ": ra_deg outside [0, 360)");
  if (std::abs(star.dec_deg) > 90.0) throw InputError(where + ": dec_deg outside [-90, 90]");
  if (star.vmag < -30.0 || star.vmag > 30.0) throw InputError(where + ": vmag outside [-30, 30]");
  int next = 4;
  if (layout.has_proper_motion) {
    star.pm_ra_mas_per_year = parseNumber(fields[4], where, "pm_ra_mas_per_year");
    star.pm_dec_mas_per_year = parseNumber(fields[5], where, "pm_dec_mas_per_year");
    // Barnard's star, the fastest, moves 10.4 arcsec a year.
    if (std::hypot(star.pm_ra_mas_per_year, star.pm_dec_mas_per_year) > 20000.0) {
      throw InputError(where + ": proper motion above 20 arcsec per year");
    }
    next = 6;
  }
  star.name = static_cast<int>(fields.size()) > next ? fields[next] : "";
  return star;
}

std::uint64_t idKey(const StarId& id) {
  return (static_cast<std::uint64_t>(id.catalogue) << 56) ^ static_cast<std::uint64_t>(id.number);
}

}  // namespace

namespace {

// A star's J2000.0 direction moved by its proper motion for `years`, along the tangent plane (east
// and north at the star): a century of the fastest motion is 0.3 deg, where the plane and the
// sphere differ by 0.05".
Eigen::Vector3d movedUnit(const CatalogStar& star, double years) {
  const double ra = star.ra_deg * kDegToRad, dec = star.dec_deg * kDegToRad;
  const Eigen::Vector3d east(-std::sin(ra), std::cos(ra), 0.0);
  const Eigen::Vector3d north(-std::sin(dec) * std::cos(ra), -std::sin(dec) * std::sin(ra), std::cos(dec));
  const double mas_to_rad = kDegToRad / 3.6e6;
  const Eigen::Vector3d at_j2000 = unitVectorFromRaDec(star.ra_deg, star.dec_deg);
  return (at_j2000 + years * mas_to_rad * (star.pm_ra_mas_per_year * east + star.pm_dec_mas_per_year * north)).normalized();
}

bool moves(const CatalogStar& star) { return star.pm_ra_mas_per_year != 0.0 || star.pm_dec_mas_per_year != 0.0; }

}  // namespace

StarCatalog StarCatalog::load(const std::string& path) {
  if (const auto why = whyUnreachable(path)) throw InputError(path + ": cannot open star catalog (" + *why + ")");
  // Read whole by readTextFile, which refuses a folder, a FIFO or a device without blocking.
  std::istringstream file(readTextFile(path));
  std::string line;
  if (!std::getline(file, line)) csvLayout("", path);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const CsvLayout layout = csvLayout(line, path);
  std::vector<CatalogStar> stars;
  int line_number = 1;
  while (std::getline(file, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_number);
    stars.push_back(starFromCsv(splitCsv(line, layout.fields), layout, where));
  }
  if (file.bad()) throw InputError(path + ": read error");
  if (stars.empty()) throw InputError(path + ": star catalog holds no stars");
  std::vector<int> seen(kMaxHr, 0);
  for (const auto& star : stars) {
    if (seen[star.id.number]++) {
      throw InputError(path + ": HR " + std::to_string(star.id.number) + " appears more than once");
    }
  }
  const bool moving = std::any_of(stars.begin(), stars.end(), moves);
  return StarCatalog(std::move(stars), "BSC", 6.5,
                     moving ? "the catalog file's own" : "none: the catalog file has no proper-motion columns");
}

StarCatalog::StarCatalog(std::vector<CatalogStar> stars, std::string description, double complete_to,
                         std::string proper_motion_source)
    : stars_(std::move(stars)), description_(std::move(description)), proper_motion_source_(std::move(proper_motion_source)),
      complete_to_(complete_to) {
  faintest_ = -1e9;
  index_of_id_.reserve(stars_.size());
  PayloadChecksum contents;
  for (int i = 0; i < static_cast<int>(stars_.size()); ++i) {
    auto& star = stars_[i];
    const double record[4] = {static_cast<double>(star.id.number) + 1e12 * static_cast<double>(star.id.catalogue), star.ra_deg,
                              star.dec_deg, star.vmag};
    contents.add(record, sizeof record);
    star.unit = unitVectorFromRaDec(star.ra_deg, star.dec_deg);
    faintest_ = std::max(faintest_, star.vmag);
    has_proper_motions_ = has_proper_motions_ || moves(star);
    index_of_id_.push_back({idKey(star.id), i});
  }
  contents_checksum_ = contents.value();
  std::sort(index_of_id_.begin(), index_of_id_.end());
  sorted_magnitudes_.reserve(stars_.size());
  for (const auto& star : stars_) sorted_magnitudes_.push_back(star.vmag);
  std::sort(sorted_magnitudes_.begin(), sorted_magnitudes_.end());
  buildZones();
  shareUnits();
}

void StarCatalog::shareUnits() {
  auto units = std::make_shared<std::vector<Eigen::Vector3d>>();
  units->reserve(stars_.size());
  for (const CatalogStar& star : stars_) units->push_back(star.unit);
  units_ = std::move(units);
}

std::size_t StarCatalog::countToMagnitude(double magnitude) const {
  return static_cast<std::size_t>(std::upper_bound(sorted_magnitudes_.begin(), sorted_magnitudes_.end(), magnitude) -
                                  sorted_magnitudes_.begin());
}

int StarCatalog::indexOf(const StarId& id) const {
  const std::uint64_t key = idKey(id);
  const auto it = std::lower_bound(index_of_id_.begin(), index_of_id_.end(), std::pair<std::uint64_t, int>{key, -1});
  return it == index_of_id_.end() || it->first != key ? -1 : it->second;
}

StarCatalog StarCatalog::atEpoch(double year) const {
  StarCatalog moved = *this;
  moved.epoch_year_ = year;
  for (auto& star : moved.stars_) {
    if (moves(star)) star.unit = movedUnit(star, year - 2000.0);
  }
  moved.shareUnits();
  return moved;
}

StarCatalog StarCatalog::withUnitsMoved(const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& move) const {
  StarCatalog moved = *this;
  for (auto& star : moved.stars_) star.unit = move(star.unit);
  moved.shareUnits();
  return moved;
}

Eigen::Vector3d StarCatalog::unitAtEpoch(int index, double year) const {
  const CatalogStar& star = stars_.at(static_cast<std::size_t>(index));
  if (year == epoch_year_ || !moves(star)) return star.unit;
  return movedUnit(star, year - 2000.0);
}

void StarCatalog::buildZones() {
  const int zone_count = static_cast<int>(std::ceil(180.0 / kZoneDeg));
  zones_.assign(zone_count, {});
  for (int i = 0; i < static_cast<int>(stars_.size()); ++i) {
    const int zone = std::clamp(static_cast<int>((stars_[i].dec_deg + 90.0) / kZoneDeg), 0,
                                zone_count - 1);
    zones_[zone].push_back(i);
  }
  for (auto& zone : zones_) {
    std::sort(zone.begin(), zone.end(),
              [this](int a, int b) { return stars_[a].ra_deg < stars_[b].ra_deg; });
  }
}

std::vector<int> StarCatalog::queryCone(const Eigen::Vector3d& direction, double radius_rad,
                                        double mag_limit) const {
  std::vector<int> found;
  const Eigen::Vector3d centre = direction.normalized();
  const double min_dot = std::cos(std::min(radius_rad, kPi));
  double ra0 = 0.0, dec0 = 0.0;
  raDecFromUnitVector(centre, ra0, dec0);
  const double radius_deg = radius_rad * kRadToDeg;
  const double dec_low = std::max(-90.0, dec0 - radius_deg);
  const double dec_high = std::min(90.0, dec0 + radius_deg);
  const int zone_count = static_cast<int>(zones_.size());
  const int first = std::clamp(static_cast<int>((dec_low + 90.0) / kZoneDeg), 0, zone_count - 1);
  const int last = std::clamp(static_cast<int>((dec_high + 90.0) / kZoneDeg), 0, zone_count - 1);

  auto consider = [&](int index) {
    const auto& star = stars_[index];
    if (star.vmag <= mag_limit && star.unit.dot(centre) >= min_dot) found.push_back(index);
  };
  for (int z = first; z <= last; ++z) {
    const auto& zone = zones_[z];
    // Largest |dec| inside this zone and the cone: the cone is widest in RA there.
    const double zone_low = -90.0 + z * kZoneDeg;
    const double zone_high = zone_low + kZoneDeg;
    const double widest_dec =
        std::max(std::abs(std::max(zone_low, dec_low)), std::abs(std::min(zone_high, dec_high)));
    const double ratio = std::sin(std::min(radius_rad, kPi / 2)) / std::cos(widest_dec * kDegToRad);
    if (radius_rad >= kPi / 2 || ratio >= 1.0 || widest_dec >= 90.0) {
      for (int index : zone) consider(index);
      continue;
    }
    const double half_width = std::asin(ratio) * kRadToDeg;
    auto scan = [&](double ra_from, double ra_to) {
      auto begin = std::lower_bound(zone.begin(), zone.end(), ra_from,
                                    [this](int i, double ra) { return stars_[i].ra_deg < ra; });
      for (auto it = begin; it != zone.end() && stars_[*it].ra_deg <= ra_to; ++it) consider(*it);
    };
    const double from = ra0 - half_width;
    const double to = ra0 + half_width;
    scan(std::max(0.0, from), std::min(360.0, to));
    if (from < 0.0) scan(from + 360.0, 360.0);
    if (to > 360.0) scan(0.0, to - 360.0);
  }
  return found;
}

std::vector<VisibleStar> StarCatalog::starsOnDetector(const CameraModel& camera,
                                                      const Attitude& attitude, double mag_limit,
                                                      double margin_px) const {
  const Eigen::Matrix3d rotation = cameraFromInertial(attitude);
  const double search_radius = maxFieldAngleRad(camera) + margin_px * camera.pitch_mm / camera.focal_mm + 1e-3;
  std::vector<VisibleStar> visible;
  for (int index : queryCone(rotation.row(2).transpose(), search_radius, mag_limit)) {
    const Eigen::Vector3d bearing = rotation * stars_[index].unit;
    const auto ideal = idealFromBearing(camera, bearing);
    if (!ideal) continue;
    const Eigen::Vector2d pixel = pixelFromPrincipalMm(camera, distortedFromIdeal(camera, *ideal));
    const bool inside = pixel.x() >= -0.5 - margin_px && pixel.y() >= -0.5 - margin_px &&
                        pixel.x() <= camera.width_px - 0.5 + margin_px &&
                        pixel.y() <= camera.height_px - 0.5 + margin_px;
    if (!inside) continue;
    visible.push_back({index, pixel, pixelFromPrincipalMm(camera, *ideal), bearing});
  }
  return visible;
}

std::string assetPath(const std::string& relative) {
  if (const char* override_dir = std::getenv("STARCAL_ASSETS")) {
    return std::string(override_dir) + "/" + relative;
  }
  return std::string(STARCAL_ASSET_DIR) + "/" + relative;
}

std::string defaultCatalogPath() { return assetPath("catalog/bsc5.csv"); }

}  // namespace starcal
