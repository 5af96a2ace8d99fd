#pragma once
// The sky a camera sees at a time and place. A catalog star's direction (its astrometric place,
// moved by its proper motion) becomes its apparent place (annual aberration, light deflection by
// the Sun, precession-nutation) and, for a camera on the ground, its observed place (diurnal
// aberration and refraction): star by star through ERFA, the IAU SOFA routines astropy uses.
//
// The observed direction is given in ICRS axes: the observed place turned back by the rotation
// that takes ICRS directions to the local horizon without aberration and refraction. A camera's
// attitude fitted to such directions is its attitude in ICRS, and the angles between them are
// the angles the lens saw, so a focal length fitted to them is the lens's and not the air's.
#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "starcal/catalog.hpp"
#include "starcal/json_io.hpp"

namespace starcal {

// A place on the Earth (WGS84): latitude north, longitude east, height above the ellipsoid.
struct Site {
  double latitude_deg = 0.0;
  double longitude_deg = 0.0;
  double height_m = 0.0;
};
// "LAT,LON,HEIGHT_M" (degrees, metres); throws UsageError naming `option` when malformed or out
// of range (latitude within +-90, longitude within +-180, height -500 m to 10 km).
Site siteFromString(const std::string& text, const std::string& option = "--site");

// The standard atmosphere (ISO 2533, dry air) at a height: the air a ground test is assumed to
// look through when it gives no pressure or temperature.
double standardPressureHpa(double height_m);
double standardTemperatureC(double height_m);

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
// The Julian year of an ISO 8601 UTC time (for the catalog's epoch); throws UsageError naming
// `option` for a malformed time or one outside 1900..2200.
double julianYearOfUtc(const std::string& iso, const std::string& option = "--time");

// The corrections a frame's directions carry, in words; for a frame without a time or a place,
// why its angles include the atmosphere's.
std::string skyCorrectionsText(const std::optional<Observation>& observation);
inline constexpr const char* kUncorrectedSkyNote =
    "angles include refraction and aberration: the focal length includes the atmosphere's scale";

nlohmann::json toJson(const Observation& observation);
// Throws InputError naming the file and the field.
Observation observationFromJson(const FieldReader& fields);

// A star's observed place in the horizon system: azimuth from north through east, altitude
// above the horizon (refraction included).
struct HorizonPlace {
  double azimuth_deg = 0.0;
  double altitude_deg = 0.0;
};

// The sky of one Observation, set up once (ERFA's star-independent quantities) and applied to
// any number of stars. Copies share the set-up.
class ObservedSky {
 public:
  // Throws UsageError for a malformed time or an observation that is not located().
  explicit ObservedSky(const Observation& observation);

  // The direction in which the camera sees a star whose catalog direction is `catalog_unit`
  // (ICRS, at the frame's epoch), in ICRS axes (see the top of this file).
  Eigen::Vector3d observedDirection(const Eigen::Vector3d& catalog_unit) const;
  // Ground only (throws std::logic_error in space): the star's observed azimuth and altitude.
  HorizonPlace horizonPlace(const Eigen::Vector3d& catalog_unit) const;
  bool onGround() const;
  // Ground only: the rotation taking ICRS directions to the local east-north-up axes without
  // aberration or refraction, and the zenith in ICRS axes.
  Eigen::Matrix3d horizonFromIcrs() const;
  Eigen::Vector3d zenith() const;
  const Observation& observation() const;

  struct Setup;  // ERFA's set-up, defined where ERFA is included (sky.cpp)

 private:
  std::shared_ptr<const Setup> setup_;
};

// The catalog (at the frame's epoch) with every star's unit vector replaced by its observed
// direction; its positions and magnitudes, and so its pattern databases, are the catalog's own.
StarCatalog observedCatalog(const StarCatalog& at_epoch, const ObservedSky& sky);

}  // namespace starcal
