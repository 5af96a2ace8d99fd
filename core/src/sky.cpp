#include "starcal/sky.hpp"

#include <erfa.h>

#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "starcal/error.hpp"

namespace starcal {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

struct UtcFields {
  int year = 0, month = 0, day = 0, hour = 0, minute = 0;
  double second = 0.0;
};

// "YYYY-MM-DDThh:mm:ss[.sss][Z]" (a space for the T is taken too); nothing else, so that a time
// zone or a local time is never taken silently for UTC.
UtcFields parseIso(const std::string& iso, const std::string& option) {
  UtcFields t;
  char separator = 0;
  int consumed = 0;
  const int read = std::sscanf(iso.c_str(), "%4d-%2d-%2d%c%2d:%2d:%lf%n", &t.year, &t.month, &t.day, &separator,
                               &t.hour, &t.minute, &t.second, &consumed);
  const std::string rest = read == 7 ? iso.substr(static_cast<std::size_t>(consumed)) : "";
  if (read != 7 || (separator != 'T' && separator != ' ') || !(rest.empty() || rest == "Z")) {
    throw UsageError(option + ": \"" + iso + "\" is not a UTC time YYYY-MM-DDThh:mm:ss[Z]");
  }
  if (t.year < 1900 || t.year > 2200) throw UsageError(option + ": " + iso + " is outside the years 1900 to 2200");
  double jd1 = 0.0, jd2 = 0.0;
  if (eraDtf2d("UTC", t.year, t.month, t.day, t.hour, t.minute, t.second, &jd1, &jd2) < 0) {
    throw UsageError(option + ": " + iso + " is not a date and time of the calendar");
  }
  return t;
}

struct JulianDate {
  double whole = 0.0, part = 0.0;
};
JulianDate utcDate(const std::string& iso) {
  const UtcFields t = parseIso(iso, "time");
  JulianDate utc;
  eraDtf2d("UTC", t.year, t.month, t.day, t.hour, t.minute, t.second, &utc.whole, &utc.part);
  return utc;
}

double requireWithin(double value, double low, double high, const std::string& option) {
  if (!std::isfinite(value) || value < low || value > high) {
    std::ostringstream message;
    message << option << ": " << value << " is outside " << low << " to " << high;
    throw UsageError(message.str());
  }
  return value;
}

Eigen::Vector3d unitOf(double longitude_rad, double latitude_rad) {
  double c[3];
  eraS2c(longitude_rad, latitude_rad, c);
  return {c[0], c[1], c[2]};
}

// East-north-up axes of an azimuth (from north through east) and a zenith distance.
Eigen::Vector3d eastNorthUp(double azimuth_rad, double zenith_distance_rad) {
  const double s = std::sin(zenith_distance_rad);
  return {s * std::sin(azimuth_rad), s * std::cos(azimuth_rad), std::cos(zenith_distance_rad)};
}

}  // namespace

Site siteFromString(const std::string& text, const std::string& option) {
  Site site;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &site.latitude_deg, &site.longitude_deg, &site.height_m, &extra) != 3) {
    throw UsageError(option + ": \"" + text + "\" is not LAT,LON,HEIGHT_M (degrees north, degrees east, metres)");
  }
  requireWithin(site.latitude_deg, -90.0, 90.0, option + " latitude");
  requireWithin(site.longitude_deg, -180.0, 180.0, option + " longitude");
  requireWithin(site.height_m, -500.0, 10000.0, option + " height");
  return site;
}

// ISO 2533's troposphere: 15 C at sea level falling 6.5 K per km, 1013.25 hPa.
double standardTemperatureC(double height_m) { return 15.0 - 0.0065 * height_m; }
double standardPressureHpa(double height_m) { return 1013.25 * std::pow(1.0 - 2.25577e-5 * height_m, 5.25588); }

double SkyConditions::pressureHpa() const {
  return pressure_hpa.value_or(site ? standardPressureHpa(site->height_m) : 0.0);
}
double SkyConditions::temperatureC() const {
  return temperature_c.value_or(site ? standardTemperatureC(site->height_m) : 0.0);
}

void SkyConditions::validate() const {
  if (site && velocity_kms) {
    throw UsageError("--site and --velocity-kms: a camera is on the ground or in space, not both");
  }
  if (pressure_hpa) requireWithin(*pressure_hpa, 0.0, 1100.0, "--pressure-hpa");
  if (temperature_c) requireWithin(*temperature_c, -80.0, 60.0, "--temperature-c");
  requireWithin(relative_humidity, 0.0, 1.0, "--humidity");
  requireWithin(wavelength_um, 0.3, 2.5, "--wavelength-um");
  requireWithin(ut1_minus_utc_s, -0.9, 0.9, "--dut1-s");
  requireWithin(polar_x_arcsec, -1.0, 1.0, "polar motion x");
  requireWithin(polar_y_arcsec, -1.0, 1.0, "polar motion y");
  if (velocity_kms && !(velocity_kms->norm() < 1000.0)) {
    throw UsageError("--velocity-kms: a speed of " + std::to_string(velocity_kms->norm()) + " km/s is no spacecraft's");
  }
}

std::string toString(SkyModel model) { return model == SkyModel::kCatalog ? "catalog" : "observed"; }

SkyModel skyModelFromString(const std::string& name) {
  if (name == "observed") return SkyModel::kObserved;
  if (name == "catalog") return SkyModel::kCatalog;
  throw UsageError("--sky-model: \"" + name + "\" is not a sky model (observed, catalog)");
}

double julianYearOfUtc(const std::string& iso, const std::string& option) {
  const UtcFields t = parseIso(iso, option);
  double jd1 = 0.0, jd2 = 0.0;
  eraDtf2d("UTC", t.year, t.month, t.day, t.hour, t.minute, t.second, &jd1, &jd2);
  return 2000.0 + ((jd1 - 2451545.0) + jd2) / 365.25;
}

std::string skyCorrectionsText(const std::optional<Observation>& observation) {
  if (!observation) return kUncorrectedSkyNote;
  const SkyConditions& where = observation->where;
  std::ostringstream text;
  text.precision(6);
  if (where.site) {
    text << "observed places at " << where.site->latitude_deg << "," << where.site->longitude_deg << ","
         << where.site->height_m << " m, " << observation->time_utc << " UTC: annual and diurnal aberration, light "
         << "deflection, precession-nutation, refraction (" << where.pressureHpa() << " hPa, " << where.temperatureC()
         << " C, humidity " << where.relative_humidity << ", " << where.wavelength_um << " um"
         << (where.pressure_hpa || where.temperature_c ? "" : ": the standard atmosphere at the site's height") << ")";
  } else {
    text << "apparent places from a camera moving at " << where.velocity_kms->norm() << " km/s (GCRS), "
         << observation->time_utc << " UTC: aberration, light deflection";
  }
  return text.str();
}

nlohmann::json toJson(const Observation& observation) {
  const SkyConditions& where = observation.where;
  nlohmann::json json = {{"time_utc", observation.time_utc}, {"time_source", observation.time_source}};
  if (where.site) {
    json["site"] = {{"latitude_deg", where.site->latitude_deg},
                    {"longitude_deg", where.site->longitude_deg},
                    {"height_m", where.site->height_m}};
    json["air"] = {{"pressure_hpa", where.pressureHpa()},
                   {"temperature_c", where.temperatureC()},
                   {"relative_humidity", where.relative_humidity},
                   {"wavelength_um", where.wavelength_um}};
  }
  if (where.velocity_kms) json["velocity_kms"] = {(*where.velocity_kms)[0], (*where.velocity_kms)[1], (*where.velocity_kms)[2]};
  json["ut1_minus_utc_s"] = where.ut1_minus_utc_s;
  json["polar_motion_arcsec"] = {where.polar_x_arcsec, where.polar_y_arcsec};
  json["corrections"] = skyCorrectionsText(observation);
  return json;
}

Observation observationFromJson(const FieldReader& fields) {
  Observation observation;
  observation.time_utc = fields.text("time_utc");
  observation.time_source = fields.text("time_source", "");
  SkyConditions& where = observation.where;
  if (fields.has("site")) {
    const FieldReader site = fields.object("site");
    where.site = Site{site.number("latitude_deg"), site.number("longitude_deg"), site.number("height_m")};
    const FieldReader air = fields.object("air");
    where.pressure_hpa = air.number("pressure_hpa");
    where.temperature_c = air.number("temperature_c");
    where.relative_humidity = air.number("relative_humidity");
    where.wavelength_um = air.number("wavelength_um");
  }
  if (fields.has("velocity_kms")) {
    const auto& v = fields.array("velocity_kms");
    if (v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
      fields.fail("velocity_kms", "must be three numbers (km/s, GCRS)");
    }
    where.velocity_kms = Eigen::Vector3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
  }
  where.ut1_minus_utc_s = fields.number("ut1_minus_utc_s", 0.0);
  if (fields.has("polar_motion_arcsec")) {
    const auto& p = fields.array("polar_motion_arcsec");
    if (p.size() != 2 || !p[0].is_number() || !p[1].is_number()) fields.fail("polar_motion_arcsec", "must be two numbers");
    where.polar_x_arcsec = p[0].get<double>();
    where.polar_y_arcsec = p[1].get<double>();
  }
  if (!where.located()) fields.fail("site", "an observation needs a site or a velocity_kms");
  try {
    where.validate();
    utcDate(observation.time_utc);
  } catch (const UsageError& error) {
    fields.fail("time_utc", error.what());
  }
  return observation;
}

struct ObservedSky::Setup {
  Observation observation;
  eraASTROM astrom{};
  Eigen::Matrix3d horizon_from_icrs = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d icrs_from_horizon = Eigen::Matrix3d::Identity();
};

namespace {

// ERFA's star-independent quantities for a camera on the ground (eraApco13: the Earth's
// position and velocity, the celestial intermediate pole, the Earth's rotation, the site, and the
// refraction constants of its air).
void setUpGround(ObservedSky::Setup& setup, const JulianDate& utc) {
  const SkyConditions& where = setup.observation.where;
  constexpr double kRadPerArcsec = M_PI / (180.0 * 3600.0);
  double equation_of_origins = 0.0;
  const int status = eraApco13(utc.whole, utc.part, where.ut1_minus_utc_s, where.site->longitude_deg / kDegPerRad,
                               where.site->latitude_deg / kDegPerRad, where.site->height_m, where.polar_x_arcsec * kRadPerArcsec,
                               where.polar_y_arcsec * kRadPerArcsec, where.pressureHpa(), where.temperatureC(),
                               where.relative_humidity, where.wavelength_um, &setup.astrom, &equation_of_origins);
  if (status < 0) throw UsageError("time " + setup.observation.time_utc + ": ERFA cannot place it (status " + std::to_string(status) + ")");
  // The same chain without aberration or refraction: a rotation (to 1e-12, polar motion being
  // applied to first order), taken from ICRS's axes and made exactly orthonormal.
  eraASTROM geometric = setup.astrom;
  geometric.refa = geometric.refb = 0.0;
  geometric.diurab = 0.0;
  Eigen::Matrix3d columns;
  for (int axis = 0; axis < 3; ++axis) {
    double icrs[3] = {0.0, 0.0, 0.0}, cirs[3];
    icrs[axis] = 1.0;
    eraRxp(setup.astrom.bpn, icrs, cirs);
    double ri = 0.0, di = 0.0, azimuth = 0.0, zenith_distance = 0.0, ha = 0.0, dec = 0.0, ra = 0.0;
    eraC2s(cirs, &ri, &di);
    eraAtioq(ri, di, &geometric, &azimuth, &zenith_distance, &ha, &dec, &ra);
    columns.col(axis) = eastNorthUp(azimuth, zenith_distance);
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(columns, Eigen::ComputeFullU | Eigen::ComputeFullV);
  setup.horizon_from_icrs = svd.matrixU() * svd.matrixV().transpose();
  setup.icrs_from_horizon = setup.horizon_from_icrs.transpose();
}

// A camera in space at the geocentre's position moving at `velocity_kms` relative to it
// (eraApcs13 adds the Earth's own barycentric motion).
void setUpSpace(ObservedSky::Setup& setup, const JulianDate& utc) {
  double tai1 = 0.0, tai2 = 0.0, tt1 = 0.0, tt2 = 0.0;
  eraUtctai(utc.whole, utc.part, &tai1, &tai2);
  eraTaitt(tai1, tai2, &tt1, &tt2);
  const Eigen::Vector3d& v = *setup.observation.where.velocity_kms;
  double pv[2][3] = {{0.0, 0.0, 0.0}, {v[0] * 1000.0, v[1] * 1000.0, v[2] * 1000.0}};
  eraApcs13(tt1, tt2, pv, &setup.astrom);  // TT for TDB: they differ by 2 ms at most
}

}  // namespace

ObservedSky::ObservedSky(const Observation& observation) {
  if (!observation.where.located()) throw UsageError("the sky of a frame needs a site (--site) or a velocity (--velocity-kms)");
  observation.where.validate();
  auto setup = std::make_shared<Setup>();
  setup->observation = observation;
  const JulianDate utc = utcDate(observation.time_utc);
  if (observation.where.site) {
    setUpGround(*setup, utc);
  } else {
    setUpSpace(*setup, utc);
  }
  setup_ = std::move(setup);
}

bool ObservedSky::onGround() const { return setup_->observation.where.site.has_value(); }
const Observation& ObservedSky::observation() const { return setup_->observation; }

Eigen::Matrix3d ObservedSky::horizonFromIcrs() const {
  if (!onGround()) throw std::logic_error("ObservedSky::horizonFromIcrs: a camera in space has no horizon");
  return setup_->horizon_from_icrs;
}
Eigen::Vector3d ObservedSky::zenith() const { return horizonFromIcrs().row(2).transpose(); }

HorizonPlace ObservedSky::horizonPlace(const Eigen::Vector3d& catalog_unit) const {
  if (!onGround()) throw std::logic_error("ObservedSky::horizonPlace: a camera in space has no horizon");
  double ra = 0.0, dec = 0.0, ri = 0.0, di = 0.0;
  double p[3] = {catalog_unit[0], catalog_unit[1], catalog_unit[2]};
  eraC2s(p, &ra, &dec);
  eraAtciqz(eraAnp(ra), dec, const_cast<eraASTROM*>(&setup_->astrom), &ri, &di);
  double azimuth = 0.0, zenith_distance = 0.0, ha = 0.0, obs_dec = 0.0, obs_ra = 0.0;
  eraAtioq(ri, di, const_cast<eraASTROM*>(&setup_->astrom), &azimuth, &zenith_distance, &ha, &obs_dec, &obs_ra);
  return {eraAnp(azimuth) * kDegPerRad, 90.0 - zenith_distance * kDegPerRad};
}

Eigen::Vector3d ObservedSky::observedDirection(const Eigen::Vector3d& catalog_unit) const {
  double ra = 0.0, dec = 0.0, ri = 0.0, di = 0.0;
  double p[3] = {catalog_unit[0], catalog_unit[1], catalog_unit[2]};
  eraC2s(p, &ra, &dec);
  // ERFA reads the set-up and writes nothing into it; its C interface is not const-correct.
  auto* astrom = const_cast<eraASTROM*>(&setup_->astrom);
  eraAtciqz(eraAnp(ra), dec, astrom, &ri, &di);
  if (!onGround()) return unitOf(ri, di);  // GCRS, whose axes are ICRS's
  double azimuth = 0.0, zenith_distance = 0.0, ha = 0.0, obs_dec = 0.0, obs_ra = 0.0;
  eraAtioq(ri, di, astrom, &azimuth, &zenith_distance, &ha, &obs_dec, &obs_ra);
  return setup_->icrs_from_horizon * eastNorthUp(azimuth, zenith_distance);
}

StarCatalog observedCatalog(const StarCatalog& at_epoch, const ObservedSky& sky) {
  return at_epoch.withUnitsMoved([&sky](const Eigen::Vector3d& unit) { return sky.observedDirection(unit); });
}

}  // namespace starcal
