#include "starcal/sensor.hpp"

#include <cmath>
#include <cstdio>

#include "starcal/attitude.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

namespace starcal {

double electronsFromMagnitude(const Photometry& p, double vmag) {
  const double radius_cm = 0.05 * p.aperture_diameter_mm;
  const double area_cm2 = kPi * radius_cm * radius_cm;
  return p.zero_point_photons_per_s_cm2 * std::pow(10.0, -0.4 * vmag) * area_cm2 * p.exposure_s *
         p.optical_throughput * p.quantum_efficiency;
}

double backgroundElectronsPerPixel(const Sensor& sensor) {
  return (sensor.photometry.sky_background_e_per_px_s + sensor.detector.dark_current_e_per_px_s) *
         sensor.photometry.exposure_s;
}

double expectedSnr(const Sensor& sensor, double vmag) {
  const double signal = electronsFromMagnitude(sensor.photometry, vmag);
  const double sigma = sensor.detector.psf_sigma_px;
  const double aperture_px = 4.0 * kPi * sigma * sigma;
  const double quantisation_e2 = sensor.detector.gain_e_per_adu * sensor.detector.gain_e_per_adu / 12.0;
  const double per_pixel_variance = backgroundElectronsPerPixel(sensor) +
                                    sensor.detector.read_noise_e * sensor.detector.read_noise_e +
                                    quantisation_e2;
  return signal / std::sqrt(signal + aperture_px * per_pixel_variance);
}

}  // namespace starcal

namespace starcal {

Sensor sensorFromFocalLength(int width_px, int height_px, double focal_mm, double pitch_mm, const std::string& what) {
  Sensor sensor;
  sensor.name = "camera " + std::to_string(width_px) + "x" + std::to_string(height_px);
  sensor.nominal.focal_mm = focal_mm;
  sensor.nominal.pitch_mm = pitch_mm;
  sensor.nominal.width_px = width_px;
  sensor.nominal.height_px = height_px;
  sensor.truth = sensor.nominal;
  // Placeholders that only rendering would read; validation needs them in range.
  sensor.photometry = {8.6e5, 30.0, 0.7, 0.6, 0.1, 0.0};
  sensor.detector.full_well_e = 1e5;
  validateSensor(sensor, what);
  return sensor;
}

Sensor sensorFromFieldOfView(int width_px, int height_px, double fov_width_deg, const std::string& what) {
  if (!(fov_width_deg > 0.0 && fov_width_deg <= kWidestFieldOfViewDeg)) {
    char text[64];
    std::snprintf(text, sizeof text, "%g", kWidestFieldOfViewDeg);
    throw InputError(what + ": field of view " + std::to_string(fov_width_deg) + " deg must lie in (0, " + text + "]");
  }
  const double focal_mm = 0.5 * width_px * kAssumedPitchMm / std::tan(0.5 * fov_width_deg * kDegToRad);
  Sensor sensor = sensorFromFocalLength(width_px, height_px, focal_mm, kAssumedPitchMm, what);
  sensor.nominal.pitch_known = sensor.truth.pitch_known = false;
  return sensor;
}

}  // namespace starcal
