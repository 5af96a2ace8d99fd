#pragma once
// The star catalog (Yale Bright Star Catalogue, HR numbers as ids) and a field-of-view query.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/camera.hpp"

namespace starcal {

struct CatalogStar {
  int hr = 0;
  double ra_deg = 0.0;
  double dec_deg = 0.0;
  double vmag = 0.0;
  std::string name;
  Eigen::Vector3d unit = Eigen::Vector3d::Zero();  // eq. 2
};

// A catalog star as it falls on a detector.
struct VisibleStar {
  int catalog_index = 0;  // index into StarCatalog::stars()
  Eigen::Vector2d pixel;        // distorted position
  Eigen::Vector2d ideal_pixel;  // undistorted position
  Eigen::Vector3d bearing;      // camera frame
};

class StarCatalog {
 public:
  // Reads the bundled CSV format (hr,ra_deg,dec_deg,vmag,name); throws InputError naming the
  // file and line on anything malformed, duplicated or out of range.
  static StarCatalog load(const std::string& path);
  explicit StarCatalog(std::vector<CatalogStar> stars);

  const std::vector<CatalogStar>& stars() const { return stars_; }
  // Index of the star with this HR number, or -1.
  int indexOfHr(int hr) const;

  // Indices of stars within `radius_rad` of `direction` and no fainter than `mag_limit`.
  std::vector<int> queryCone(const Eigen::Vector3d& direction, double radius_rad,
                             double mag_limit) const;
  // Every star whose distorted image lands on the detector (within margin_px of it).
  std::vector<VisibleStar> starsOnDetector(const CameraModel& camera, const Attitude& attitude,
                                           double mag_limit, double margin_px = 0.0) const;

 private:
  void buildZones();

  std::vector<CatalogStar> stars_;
  std::vector<int> hr_to_index_;
  // Declination zones of kZoneDeg each, holding star indices sorted by RA.
  static constexpr double kZoneDeg = 2.0;
  std::vector<std::vector<int>> zones_;
};

// Path of the bundled catalog (assets/catalog/bsc5.csv in the source tree).
std::string defaultCatalogPath();
std::string assetPath(const std::string& relative);

}  // namespace starcal
