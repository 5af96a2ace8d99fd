// The sensor file: its checks, its fields section by section, and its writer and reader.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/names.hpp"

namespace starcal {


void validateCamera(const CameraModel& c, const std::string& file, const std::string& section) {
  auto bad = [&](const std::string& field, const std::string& problem) {
    throw InputError(file + ": field '" + section + "." + field + "' " + problem);
  };
  if (!(c.focal_mm > 0.0)) bad("focal_mm", "must be positive (mm)");
  if (c.focal_mm > 1e5) bad("focal_mm", "must be at most 100000 (mm)");
  if (!(c.pitch_mm > 0.0) || c.pitch_mm > 1.0) bad("pitch_mm", "must be in (0, 1] mm");
  if (c.width_px < 1 || c.width_px > 50000) bad("width_px", "must be in [1, 50000]");
  if (c.height_px < 1 || c.height_px > 50000) bad("height_px", "must be in [1, 50000]");
  const double half_diagonal = 0.5 * std::hypot(c.width_px, c.height_px) * c.pitch_mm;
  if (std::abs(c.cx_mm) > half_diagonal) bad("cx_mm", "puts the principal point off the detector");
  if (std::abs(c.cy_mm) > half_diagonal) bad("cy_mm", "puts the principal point off the detector");
  const bool radial = c.distortion_model == DistortionModel::kRadial;
  if (!isDistortionInvertibleOnDetector(c)) {
    if (radial) bad("q1", "(with q2, q3) makes the distortion non-invertible on the detector");
    bad("distortion", "folds the image on the detector (two directions would share a pixel)");
  }
  if (!radial) {
    const double corner_mm = std::hypot(0.5 * c.width_px * c.pitch_mm + std::abs(c.cx_mm), 0.5 * c.height_px * c.pitch_mm + std::abs(c.cy_mm));
    if (!(distortionFractionAt(c, corner_mm) < 0.5)) bad("distortion", "moves the detector's corner by 50 % of its distance from the centre or more");
  }
  // The distortion at the detector's corner, q1 r^2 + q2 r^4 + q3 r^6, must stay below 100 %:
  // beyond it a term moves a star by more than its own distance from the centre. The term named
  // is the first at which the sum so far reaches 100 %.
  const double corner_r = std::hypot(0.5 * c.width_px * c.pitch_mm + std::abs(c.cx_mm),
                                     0.5 * c.height_px * c.pitch_mm + std::abs(c.cy_mm));
  const double corner_r2 = corner_r * corner_r;
  const double terms[3] = {c.q1 * corner_r2, c.q2 * corner_r2 * corner_r2, c.q3 * corner_r2 * corner_r2 * corner_r2};
  if (!(std::abs(terms[0] + terms[1] + terms[2]) < 1.0)) {
    const char* names[3] = {"q1", "q2", "q3"};
    double so_far = 0.0;
    int k = 0;
    for (; k < 2; ++k) {
      so_far += terms[k];
      if (!(std::abs(so_far) < 1.0)) break;
    }
    char radius[32];
    std::snprintf(radius, sizeof radius, "%.4g", corner_r);
    bad(names[k], std::string("distorts the detector's corner by 100 % or more: |q1 r^2 + q2 r^4 + q3 r^6| at its r = ") +
                      radius + " mm must be below 1");
  }
  // A pinhole's field must stay below 180 degrees, i.e. the corner half-angle below 90; a
  // fisheye's corners below kFisheyeWidestAngleRad.
  if (c.distortion_model == DistortionModel::kFisheye) {
    if (!(maxFieldAngleRad(c) <= kFisheyeWidestAngleRad)) {
      bad("focal_mm", "gives the fisheye's corners 178.2 degrees from the boresight or more (a field of 356 degrees across the diagonal)");
    }
  } else if (!(maxFieldAngleRad(c) < 0.5 * kPi * 0.999)) {
    bad("focal_mm", "gives a field of view of 180 degrees or more (a wider lens is a fisheye: distortion.model \"fisheye\")");
  }
}

void validateSensor(const Sensor& s, const std::string& file) {
  validateCamera(s.nominal, file, "nominal_camera");
  validateCamera(s.truth, file, "true_camera");
  if (s.nominal.width_px != s.truth.width_px || s.nominal.height_px != s.truth.height_px ||
      s.nominal.pitch_mm != s.truth.pitch_mm) {
    throw InputError(file + ": nominal_camera and true_camera must share width_px, height_px and pitch_mm");
  }
  auto check = [&](double value, const char* field, double low, double high) {
    if (!(value >= low && value <= high)) {
      throw InputError(file + ": field '" + field + "' must lie in [" + Json(low).dump() + ", " +
                       Json(high).dump() + "]");
    }
  };
  const auto& p = s.photometry;
  const auto& d = s.detector;
  check(p.zero_point_photons_per_s_cm2, "photometry.zero_point_photons_per_s_cm2", 1.0, 1e12);
  check(p.aperture_diameter_mm, "photometry.aperture_diameter_mm", 1e-3, 1e4);
  check(p.optical_throughput, "photometry.optical_throughput", 1e-6, 1.0);
  check(p.quantum_efficiency, "photometry.quantum_efficiency", 1e-6, 1.0);
  check(p.exposure_s, "photometry.exposure_s", 1e-6, 3600.0);
  check(p.sky_background_e_per_px_s, "photometry.sky_background_e_per_px_s", 0.0, 1e7);
  check(d.psf_sigma_px, "detector.psf_sigma_px", 0.2, 20.0);
  check(d.dark_current_e_per_px_s, "detector.dark_current_e_per_px_s", 0.0, 1e7);
  check(d.read_noise_e, "detector.read_noise_e", 0.0, 1e5);
  check(d.gain_e_per_adu, "detector.gain_e_per_adu", 1e-3, 1e5);
  check(d.adc_bits, "detector.adc_bits", 1, 16);
  check(d.bias_adu, "detector.bias_adu", 0.0, std::ldexp(1.0, d.adc_bits) - 1.0);
  check(d.full_well_e, "detector.full_well_e", 1.0, 1e9);
  check(d.hot_pixel_fraction, "detector.hot_pixel_fraction", 0.0, 0.01);
  check(d.hot_pixel_dark_e_per_s, "detector.hot_pixel_dark_e_per_s", 0.0, 1e9);
  check(s.magnitude_limit, "magnitude_limit", -2.0, 20.0);
  for (int axis = 0; axis < 3; ++axis) {
    check(s.angular_rate_deg_per_s[axis], "angular_rate_deg_per_s", -90.0, 90.0);
  }
}

Json toJson(const Sensor& s) {
  const auto& p = s.photometry;
  const auto& d = s.detector;
  Json out = {{"name", s.name},
          {"magnitude_limit", s.magnitude_limit},
          {"nominal_camera", toJson(s.nominal)},
          {"true_camera", toJson(s.truth)},
          {"photometry",
           {{"zero_point_photons_per_s_cm2", p.zero_point_photons_per_s_cm2},
            {"aperture_diameter_mm", p.aperture_diameter_mm},
            {"optical_throughput", p.optical_throughput},
            {"quantum_efficiency", p.quantum_efficiency},
            {"exposure_s", p.exposure_s},
            {"sky_background_e_per_px_s", p.sky_background_e_per_px_s}}},
          {"detector",
           {{"psf_sigma_px", d.psf_sigma_px},
            {"dark_current_e_per_px_s", d.dark_current_e_per_px_s},
            {"read_noise_e", d.read_noise_e},
            {"gain_e_per_adu", d.gain_e_per_adu},
            {"bias_adu", d.bias_adu},
            {"full_well_e", d.full_well_e},
            {"adc_bits", d.adc_bits},
            {"hot_pixel_fraction", d.hot_pixel_fraction},
            {"hot_pixel_dark_e_per_s", d.hot_pixel_dark_e_per_s},
            {"hot_pixel_seed", d.hot_pixel_seed}}},
          {"angular_rate_deg_per_s",
           {s.angular_rate_deg_per_s.x(), s.angular_rate_deg_per_s.y(), s.angular_rate_deg_per_s.z()}}};
  // A camera described by its geometry alone stays so: no invented detector in its file.
  if (!s.has_detector) out.erase("detector");
  return out;
}

namespace {

std::vector<std::string> splitOn(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = std::min(text.find(separator, start), text.size());
    parts.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return parts;
}

// The fields of a sensor file, section by section ("" is the top level).
const std::vector<std::pair<std::string, std::vector<std::string>>>& sensorFileFields() {
  static const std::vector<std::string> camera = {"focal_mm",  "cx_mm", "cy_mm", "pitch_mm", "pitch_known", "width_px",
                                                  "height_px", "q1",    "q2",    "q3",       "distortion",  "parity"};
  static const std::vector<std::string> distortion = [] {
    std::vector<std::string> names = {"model"};
    for (const CameraParameterInfo& info : kCameraParameters) {
      if (info.group == ParameterGroup::kDistortion) names.emplace_back(info.name);
    }
    return names;
  }();
  static const std::vector<std::pair<std::string, std::vector<std::string>>> fields = {
      {"",
       {"name", "description", "magnitude_limit", "nominal_camera", "true_camera", "photometry", "detector",
        "angular_rate_deg_per_s"}},
      {"nominal_camera", camera},
      {"true_camera", camera},
      {"nominal_camera.distortion", distortion},
      {"true_camera.distortion", distortion},
      {"photometry",
       {"zero_point_photons_per_s_cm2", "aperture_diameter_mm", "optical_throughput", "quantum_efficiency", "exposure_s",
        "sky_background_e_per_px_s"}},
      {"detector",
       {"psf_sigma_px", "dark_current_e_per_px_s", "read_noise_e", "gain_e_per_adu", "bias_adu", "full_well_e", "adc_bits",
        "hot_pixel_fraction", "hot_pixel_dark_e_per_s", "hot_pixel_seed"}},
  };
  return fields;
}

// An InputError for the first field of a user's sensor file that no section holds.
void refuseUnknownSensorFields(const Json& top, const std::string& file) {
  for (const auto& [section, known] : sensorFileFields()) {
    const Json* object = &top;
    for (const std::string& step : splitOn(section, '.')) {  // "nominal_camera.distortion": two steps down
      const auto it = object->is_object() ? object->find(step) : object->end();
      object = it == object->end() ? nullptr : &*it;
      if (!object) break;
    }
    if (!object || !object->is_object()) continue;  // absent, or refused by its reader as the wrong type
    for (const auto& item : object->items()) {
      const std::string& key = item.key();
      if (std::find(known.begin(), known.end(), key) != known.end()) continue;
      const std::string name = section.empty() ? key : section + "." + key;
      const std::string nearest = nearestName(key, known);
      std::string hint = "did you mean " + nearest + "?";
      if (nearest.empty()) {
        hint = "the known ones here are";
        for (const std::string& candidate : known) hint += (&candidate == &known.front() ? " " : ", ") + candidate;
      }
      throw InputError(file + ": field '" + name + "' is not a sensor file field (" + hint + ")");
    }
  }
}

}  // namespace

Sensor sensorFromJson(const Json& json, const std::string& file) {
  if (json.is_object()) refuseUnknownSensorFields(json, file);  // anything else: the reader's error
  return sensorFromOwnJson(json, file);
}

Sensor sensorFromOwnJson(const Json& json, const std::string& file) {
  const FieldReader top(json, file);
  Sensor s;
  s.name = top.text("name", "unnamed");
  s.magnitude_limit = top.number("magnitude_limit", 6.0);
  s.nominal = cameraFromJson(top.object("nominal_camera"));
  // A sensor without a separate truth (e.g. a real camera) is imaged through its nominal model.
  s.truth = top.has("true_camera") ? cameraFromJson(top.object("true_camera")) : s.nominal;
  if (top.has("photometry")) {
    const FieldReader f = top.object("photometry");
    auto& p = s.photometry;
    p.zero_point_photons_per_s_cm2 = f.number("zero_point_photons_per_s_cm2", p.zero_point_photons_per_s_cm2);
    p.aperture_diameter_mm = f.number("aperture_diameter_mm");
    p.optical_throughput = f.number("optical_throughput");
    p.quantum_efficiency = f.number("quantum_efficiency");
    p.exposure_s = f.number("exposure_s");
    p.sky_background_e_per_px_s = f.number("sky_background_e_per_px_s", 0.0);
  } else {
    // Identification-only sensors need no photometry; give harmless values for validation.
    s.photometry = {8.6e5, 30.0, 0.7, 0.6, 0.1, 0.0};
  }
  s.has_detector = top.has("detector");
  if (s.has_detector) {
    const FieldReader f = top.object("detector");
    auto& d = s.detector;
    d.psf_sigma_px = f.number("psf_sigma_px", d.psf_sigma_px);
    d.dark_current_e_per_px_s = f.number("dark_current_e_per_px_s", 0.0);
    d.read_noise_e = f.number("read_noise_e", 0.0);
    d.gain_e_per_adu = f.number("gain_e_per_adu", 1.0);
    d.bias_adu = f.number("bias_adu", 0.0);
    d.full_well_e = f.number("full_well_e", 1e5);
    d.adc_bits = f.integer("adc_bits", 12);
    d.hot_pixel_fraction = f.number("hot_pixel_fraction", 0.0);
    d.hot_pixel_dark_e_per_s = f.number("hot_pixel_dark_e_per_s", 0.0);
    d.hot_pixel_seed = f.wholeNumber("hot_pixel_seed", 1);
  } else {
    s.detector.full_well_e = 1e5;
  }
  if (top.has("angular_rate_deg_per_s")) {
    const Json& rate = top.array("angular_rate_deg_per_s");
    if (rate.size() != 3 || !rate[0].is_number() || !rate[1].is_number() || !rate[2].is_number()) {
      top.fail("angular_rate_deg_per_s", "must be an array of 3 numbers");
    }
    s.angular_rate_deg_per_s = {rate[0].get<double>(), rate[1].get<double>(), rate[2].get<double>()};
  }
  validateSensor(s, file);
  return s;
}

Sensor loadSensor(const std::string& path) { return sensorFromJson(readJsonFile(path), path); }

}  // namespace starcal
