#include "starcal/sensor.hpp"

#include <cmath>

#include "starcal/attitude.hpp"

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
