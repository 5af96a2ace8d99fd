#pragma once
// A frame's time and place, as the sidecars and the request structs hold them; sky.hpp computes
// the sky they see.
#include <Eigen/Core>
#include <optional>
#include <string>

namespace starcal {

// A place on the Earth (WGS84): latitude north, longitude east, height above the ellipsoid.
struct Site {
  double latitude_deg = 0.0;
  double longitude_deg = 0.0;
  double height_m = 0.0;
};
// Where the camera is and the air it looks through, without the time: what a run is told once
// for all its frames (each frame's time comes from its image or --time).
struct SkyConditions {
  std::optional<Site> site;                     // a camera on the ground
  std::optional<Eigen::Vector3d> velocity_kms;  // a camera in space: its velocity in GCRS, km/s
  std::optional<double> pressure_hpa;           // unset: the standard atmosphere at the site's height
  std::optional<double> temperature_c;          // unset: likewise
  double relative_humidity = 0.0;               // 0..1 (the standard atmosphere is dry)
  double wavelength_um = 0.55;                  // the effective wavelength refraction is computed for (V)
  double ut1_minus_utc_s = 0.0;                 // IERS Bulletin A's DUT1; 0 turns the sky by up to 13"
  double polar_x_arcsec = 0.0, polar_y_arcsec = 0.0;  // IERS polar motion
  // A site or a velocity: the frames' places can be computed (given their times).
  bool located() const { return site.has_value() || velocity_kms.has_value(); }
  double pressureHpa() const;     // given, or the standard atmosphere's
  double temperatureC() const;
  // Throws UsageError naming the option: both a site and a velocity, or a value out of range.
  void validate() const;
};

// One frame's time and place.
struct Observation {
  std::string time_utc;     // ISO 8601, "YYYY-MM-DDThh:mm:ss[.sss][Z]", UTC
  std::string time_source;  // "given (--time)", "EXIF DateTimeOriginal 2023:01:01 21:03:44", ...
  SkyConditions where;
};

// Which places a calibration takes its stars at: the observed sky of each frame that has a time
// and a place (the default), or the catalog places as if there were no atmosphere (to compare).
enum class SkyModel { kObserved, kCatalog };
std::string toString(SkyModel model);                      // "observed", "catalog"
SkyModel skyModelFromString(const std::string& name);      // UsageError naming --sky-model

}  // namespace starcal
