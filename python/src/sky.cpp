// starcal.Sky: a frame's time and place (what --time, --site, the air and --velocity-kms give the
// CLI), and the observed places of stars under it.
#include "bindings.hpp"
#include "starcal/error.hpp"
#include "starcal/sky.hpp"

namespace starcal::python {
namespace {

SkyOptions skyOptions(const py::object& site, const py::object& velocity_kms, std::optional<std::string> time,
                      std::optional<double> pressure_hpa, std::optional<double> temperature_c, double humidity,
                      double wavelength_um, double dut1_s, std::pair<double, double> polar_motion_arcsec) {
  SkyOptions sky;
  if (!site.is_none()) {
    const auto [lat, lon, height] = site.cast<std::tuple<double, double, double>>();
    char text[96];
    std::snprintf(text, sizeof text, "%.17g,%.17g,%.17g", lat, lon, height);
    sky.where.site = siteFromString(text, "site");  // the CLI's ranges and message
  }
  if (!velocity_kms.is_none()) {
    const auto [vx, vy, vz] = velocity_kms.cast<std::tuple<double, double, double>>();
    sky.where.velocity_kms = Eigen::Vector3d(vx, vy, vz);
  }
  sky.time_utc = std::move(time);
  sky.where.pressure_hpa = pressure_hpa;
  sky.where.temperature_c = temperature_c;
  sky.where.relative_humidity = humidity;
  sky.where.wavelength_um = wavelength_um;
  sky.where.ut1_minus_utc_s = dut1_s;
  sky.where.polar_x_arcsec = polar_motion_arcsec.first;
  sky.where.polar_y_arcsec = polar_motion_arcsec.second;
  sky.validate();
  return sky;
}

// The one observation of a Sky with a time and a place; ValueError naming what is missing.
Observation observationOf(const SkyOptions& sky, const char* what) {
  const std::optional<Observation> observation = sky.everyFrame();
  if (!observation) throw UsageError(std::string(what) + ": the Sky needs a time and a site (or velocity_kms)");
  return *observation;
}

py::tuple observedPlaces(const SkyOptions& sky, const py::array_t<double, py::array::forcecast>& ra_deg,
                         const py::array_t<double, py::array::forcecast>& dec_deg) {
  if (ra_deg.ndim() != 1 || dec_deg.ndim() != 1 || ra_deg.shape(0) != dec_deg.shape(0)) {
    throw UsageError("observed_places: ra_deg and dec_deg must be 1-D arrays of one length");
  }
  const ObservedSky observed(observationOf(sky, "observed_places"));
  if (!observed.onGround()) throw UsageError("observed_places: a camera in space has no horizon: give a site");
  const py::ssize_t n = ra_deg.shape(0);
  py::array_t<double> azimuth(n), altitude(n);
  auto ra = ra_deg.unchecked<1>();
  auto dec = dec_deg.unchecked<1>();
  auto az = azimuth.mutable_unchecked<1>();
  auto alt = altitude.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const HorizonPlace place = observed.horizonPlace(unitVectorFromRaDec(ra(i), dec(i)));
    az(i) = place.azimuth_deg;
    alt(i) = place.altitude_deg;
  }
  return py::make_tuple(azimuth, altitude);
}

}  // namespace

void bindSky(py::module_& module) {
  py::class_<SkyOptions>(module, "Sky", R"doc(
The time and place of frames, as ``--time``, ``--site``, the air and ``--velocity-kms`` give them
to the command line. Passed as ``sky=`` to solve, identify and render, frames are identified
(rendered) against their observed sky: catalog places moved by aberration, light deflection,
precession-nutation and, on the ground, refraction (ERFA), in ICRS axes; calibrate then fits the
lens without the atmosphere. ``site``: (latitude_deg, longitude_deg east, height_m), WGS84;
``velocity_kms``: a camera in space, its GCRS velocity; ``time``: UTC, "YYYY-MM-DDThh:mm:ss"
(None: each image's own date, as the CLI). Pressure and temperature default to the standard
atmosphere at the site's height; humidity is 0 to 1. Raises ValueError as the CLI does.
)doc")
      .def(py::init(&skyOptions), py::kw_only(), py::arg("site") = py::none(), py::arg("velocity_kms") = py::none(),
           py::arg("time") = py::none(), py::arg("pressure_hpa") = py::none(), py::arg("temperature_c") = py::none(),
           py::arg("humidity") = SkyConditions{}.relative_humidity, py::arg("wavelength_um") = SkyConditions{}.wavelength_um,
           py::arg("dut1_s") = 0.0, py::arg("polar_motion_arcsec") = std::pair<double, double>{0.0, 0.0})
      .def("observed_places", &observedPlaces, py::arg("ra_deg"), py::arg("dec_deg"), R"doc(
The observed azimuths (from north through east) and altitudes (refraction included), degrees, of
stars at ICRS ``ra_deg``, ``dec_deg`` (arrays of one length), at the Sky's time and site: what
astropy's AltAz frame gives for the same air.
)doc")
      .def_property_readonly("corrections", [](const SkyOptions& sky) { return skyCorrectionsText(sky.everyFrame()); },
                             "The corrections frames of this Sky get, in words.")
      .def("to_json", [](const SkyOptions& sky) { return jsonFileText(toJson(sky)); }, "The Sky as run.json records it.");
}

}  // namespace starcal::python
