#include "starcal/catalog.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>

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

StarCatalog StarCatalog::load(const std::string& path) {
  std::error_code error;
  if (!std::filesystem::exists(path, error)) throw InputError(path + ": cannot open star catalog");
  // Read whole by readTextFile, which refuses a folder, a FIFO or a device without blocking.
  std::istringstream file(readTextFile(path));
  std::string line;
  if (!std::getline(file, line) || line.rfind("hr,ra_deg,dec_deg,vmag", 0) != 0) {
    throw InputError(path + ": not a starcal catalog (expected header 'hr,ra_deg,dec_deg,vmag,name')");
  }
  std::vector<CatalogStar> stars;
  int line_number = 1;
  while (std::getline(file, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_number);
    const auto fields = splitCsv(line, 5);
    if (fields.size() < 4) throw InputError(where + ": expected 5 comma-separated fields");
    CatalogStar star;
    const double hr = parseNumber(fields[0], where, "hr");
    if (hr < 1 || hr >= kMaxHr || hr != std::floor(hr)) {
      throw InputError(where + ": field 'hr' must be an integer in [1, " +
                       std::to_string(kMaxHr) + ")");
    }
    star.hr = static_cast<int>(hr);
    star.ra_deg = parseNumber(fields[1], where, "ra_deg");
    star.dec_deg = parseNumber(fields[2], where, "dec_deg");
    star.vmag = parseNumber(fields[3], where, "vmag");
    if (star.ra_deg < 0.0 || star.ra_deg >= 360.0) throw InputError(where + ": ra_deg outside [0, 360)");
    if (std::abs(star.dec_deg) > 90.0) throw InputError(where + ": dec_deg outside [-90, 90]");
    if (star.vmag < -30.0 || star.vmag > 30.0) throw InputError(where + ": vmag outside [-30, 30]");
    star.name = fields.size() > 4 ? fields[4] : "";
    stars.push_back(std::move(star));
  }
  if (file.bad()) throw InputError(path + ": read error");
  if (stars.empty()) throw InputError(path + ": star catalog holds no stars");
  std::vector<int> seen(kMaxHr, 0);
  for (const auto& star : stars) {
    if (seen[star.hr]++) {
      throw InputError(path + ": HR " + std::to_string(star.hr) + " appears more than once");
    }
  }
  return StarCatalog(std::move(stars));
}

StarCatalog::StarCatalog(std::vector<CatalogStar> stars) : stars_(std::move(stars)) {
  int max_hr = 0;
  for (auto& star : stars_) {
    star.unit = unitVectorFromRaDec(star.ra_deg, star.dec_deg);
    max_hr = std::max(max_hr, star.hr);
  }
  hr_to_index_.assign(max_hr + 1, -1);
  for (int i = 0; i < static_cast<int>(stars_.size()); ++i) hr_to_index_[stars_[i].hr] = i;
  buildZones();
}

int StarCatalog::indexOfHr(int hr) const {
  if (hr < 0 || hr >= static_cast<int>(hr_to_index_.size())) return -1;
  return hr_to_index_[hr];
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
