#pragma once
// A star sensor as described by a sensor JSON file (assets/sensors/*.json).
//
// The nominal camera is what the design says and all the later stages know; the true camera is
// what the renderer images through and only the truth sidecars reveal.
#include <Eigen/Core>
#include <string>

#include "starcal/camera.hpp"

namespace starcal {

struct Photometry {
  // V-band photon flux of a magnitude-0 star above the atmosphere. 3640 Jy at 550 nm over an
  // 86 nm V bandwidth gives 8.6e5 photons s^-1 cm^-2 (Bessell 1979 zero point).
  double zero_point_photons_per_s_cm2 = 8.6e5;
  double aperture_diameter_mm = 0.0;
  double optical_throughput = 0.0;  // fraction of photons reaching the detector
  double quantum_efficiency = 0.0;
  double exposure_s = 0.0;
  double sky_background_e_per_px_s = 0.0;  // diffuse sky + stray light
};

struct Detector {
  double psf_sigma_px = 1.0;  // Gaussian PSF, sigma in pixels (star sensors defocus slightly)
  double dark_current_e_per_px_s = 0.0;
  double read_noise_e = 0.0;
  double gain_e_per_adu = 1.0;
  double bias_adu = 0.0;
  double full_well_e = 0.0;
  int adc_bits = 12;
  double hot_pixel_fraction = 0.0;          // fixed-pattern hot pixels, fraction of all pixels
  double hot_pixel_dark_e_per_s = 0.0;      // their dark current
  unsigned long long hot_pixel_seed = 1;    // fixes their places: same sensor, same hot pixels
};

struct Sensor {
  std::string name;
  CameraModel nominal;
  CameraModel truth;
  double magnitude_limit = 6.0;  // design limit: stars at least this bright must be detectable
  Photometry photometry;
  Detector detector;
  // False when the file had no "detector" section (a real camera described by its geometry
  // alone): saturation and gain then come from each image's data, never from these defaults.
  bool has_detector = false;
  Eigen::Vector3d angular_rate_deg_per_s = Eigen::Vector3d::Zero();  // camera frame, for smear
};

// The widest field of view across the width a camera may have (pinhole), in degrees: the one
// limit of --fov-deg W, of a searched range's MAX and of every camera made from a field.
inline constexpr double kWidestFieldOfViewDeg = 170.0;

// A real camera known by its size and field of view across the width (pinhole), or by its
// focal length and pixel pitch. With only the field known the pitch is taken as 5 um: angles
// depend on focal/pitch alone (the camera says its pitch is not known). Throws InputError
// (naming `what`) for impossible values.
Sensor sensorFromFieldOfView(int width_px, int height_px, double fov_width_deg, const std::string& what);
Sensor sensorFromFocalLength(int width_px, int height_px, double focal_mm, double pitch_mm, const std::string& what);

// Electrons collected from a star of V magnitude `vmag` in one exposure.
double electronsFromMagnitude(const Photometry& photometry, double vmag);
// Mean background electrons per pixel per exposure (sky + dark).
double backgroundElectronsPerPixel(const Sensor& sensor);
// Expected SNR of a star of `vmag` through an ideal aperture of 4 pi sigma^2 pixels.
double expectedSnr(const Sensor& sensor, double vmag);

}  // namespace starcal
