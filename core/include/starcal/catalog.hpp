#pragma once
// The star catalog (the bundled Yale Bright Star Catalogue with HR numbers, or the deep catalog
// with HIP numbers) and a field-of-view query.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/camera.hpp"
#include "starcal/star_id.hpp"

namespace starcal {

struct CatalogStar {
  StarId id;
  double ra_deg = 0.0;   // J2000 position at the epoch J2000.0
  double dec_deg = 0.0;
  double vmag = 0.0;
  std::string name;
  double pm_ra_mas_per_year = 0.0;   // proper motion in RA, times cos(dec)
  double pm_dec_mas_per_year = 0.0;
  Eigen::Vector3d unit = Eigen::Vector3d::Zero();  // eq. 2, at the catalog's epoch (epochYear())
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
  // Reads the bundled CSV format (hr,ra_deg,dec_deg,vmag,name[,pm_ra_mas_per_year,
  // pm_dec_mas_per_year]); throws InputError naming the file and line on anything malformed,
  // duplicated or out of range.
  static StarCatalog load(const std::string& path);
  // `complete_to`: the magnitude down to which the catalog holds every star (the bundled BSC:
  // about V 6.5); identification uses it no deeper than that.
  explicit StarCatalog(std::vector<CatalogStar> stars, std::string description = "BSC", double complete_to = 6.5,
                       std::string proper_motion_source = "none: the catalog has no proper motions");

  const std::vector<CatalogStar>& stars() const { return stars_; }
  // Index of the star with this id, or -1.
  int indexOf(const StarId& id) const;
  // "BSC" or "deep (HIP + Tycho-2 to V 10.5)": what the catalog is, for messages and reports.
  const std::string& description() const { return description_; }
  // The faintest star's magnitude.
  double faintestMagnitude() const { return faintest_; }
  double completeToMagnitude() const { return complete_to_; }
  // How many stars are no fainter than `magnitude`.
  std::size_t countToMagnitude(double magnitude) const;

  // The same catalog with every star moved by its proper motion to the epoch `year` (Julian
  // years, 2000.0 = J2000.0): the unit vectors move, ra_deg/dec_deg stay the J2000.0 values (so
  // that pattern databases built from them are shared by every epoch).
  StarCatalog atEpoch(double year) const;
  double epochYear() const { return epoch_year_; }
  // The same catalog with every star's unit vector taken through `move` (observedCatalog in
  // sky.hpp): positions, magnitudes and the checksum stay, so pattern databases are shared.
  StarCatalog withUnitsMoved(const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& move) const;
  // One star's unit vector at the epoch `year` (its J2000.0 one when it has no proper motion).
  Eigen::Vector3d unitAtEpoch(int index, double year) const;
  bool hasProperMotions() const { return has_proper_motions_; }
  // Every star's unit vector (as stars()[i].unit) in one compact array, shared with the pattern
  // databases made or loaded from this catalog: a lookup reads a candidate's four directions from
  // it, and no database keeps a copy of its own.
  const std::shared_ptr<const std::vector<Eigen::Vector3d>>& units() const { return units_; }
  // Where the stars' proper motions come from, or why there are none, for the identification's
  // epoch ("Hipparcos, through stellarium-data's cross-id.dat and hip_pm.dat (9 0xx stars)").
  const std::string& properMotionSource() const { return proper_motion_source_; }
  // A checksum of every star's id, J2000.0 position and magnitude, in order: what a pattern
  // database made from the catalog depends on (the same at every epoch). Computed once here,
  // so that finding a cached database does not go over the stars again.
  std::uint64_t contentsChecksum() const { return contents_checksum_; }

  // Indices of stars within `radius_rad` of `direction` and no fainter than `mag_limit`.
  std::vector<int> queryCone(const Eigen::Vector3d& direction, double radius_rad,
                             double mag_limit) const;
  // Every star whose distorted image lands on the detector (within margin_px of it).
  std::vector<VisibleStar> starsOnDetector(const CameraModel& camera, const Attitude& attitude,
                                           double mag_limit, double margin_px = 0.0) const;

 private:
  void buildZones();
  void shareUnits();

  std::vector<CatalogStar> stars_;
  std::shared_ptr<const std::vector<Eigen::Vector3d>> units_;
  std::string description_;
  std::string proper_motion_source_;
  double faintest_ = 0.0;
  double complete_to_ = 6.5;
  bool has_proper_motions_ = false;
  std::uint64_t contents_checksum_ = 0;
  std::vector<double> sorted_magnitudes_;
  double epoch_year_ = 2000.0;
  // (packed id, index) sorted by id, equal ids in index order: the first star of an id is found.
  // A sorted vector, not a hash map: one allocation for the deep catalog's 593 247 stars.
  std::vector<std::pair<std::uint64_t, int>> index_of_id_;
  // Declination zones of kZoneDeg each, holding star indices sorted by RA.
  static constexpr double kZoneDeg = 2.0;
  std::vector<std::vector<int>> zones_;
};

// Path of the bundled catalog (assets/catalog/bsc5.csv in the source tree).
std::string defaultCatalogPath();
std::string assetPath(const std::string& relative);

}  // namespace starcal
