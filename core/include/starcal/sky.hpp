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
#include "starcal/observation.hpp"

namespace starcal {

// "LAT,LON,HEIGHT_M" (degrees, metres); throws UsageError naming `option` when malformed or out
// of range (latitude within +-90, longitude within +-180, height -500 m to 10 km).
Site siteFromString(const std::string& text, const std::string& option = "--site");

// The standard atmosphere (ISO 2533, dry air) at a height: the air a ground test is assumed to
// look through when it gives no pressure or temperature.
double standardPressureHpa(double height_m);
double standardTemperatureC(double height_m);

// The Julian year of an ISO 8601 UTC time (for the catalog's epoch); throws UsageError naming
// `option` for a malformed time or one outside 1900..2200.
double julianYearOfUtc(const std::string& iso, const std::string& option = "--time");

// The corrections a frame's directions carry, in words; for a frame without a time or a place,
// why its angles include the atmosphere's.
std::string skyCorrectionsText(const std::optional<Observation>& observation);
inline constexpr const char* kUncorrectedSkyNote =
    "catalog places: no frame has a time and a site, so a photographed sky's refraction and aberration are in the "
    "angles: the focal length includes the atmosphere's scale";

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
