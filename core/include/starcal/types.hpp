#pragma once
// Plain value types that the stages hand to each other (and write as JSON).
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/camera.hpp"
#include "starcal/observation.hpp"
#include "starcal/star_id.hpp"

namespace starcal {

// One star of a rendered frame, as the renderer put it there.
struct TruthStar {
  StarId catalog_id;  // "HR 2491", "HIP 32349", ...
  double mag = 0.0;
  double x_px = 0.0;  // distorted (where the light lands)
  double y_px = 0.0;
  double x_ideal_px = 0.0;  // undistorted pinhole position through the true camera
  double y_ideal_px = 0.0;
  double electrons = 0.0;  // expected total signal
  bool on_detector = true;  // false: just off the edge, but some of its light falls on it
  // A frame of the observed sky (FrameTruth::sky): where the star's catalog place would have
  // fallen (distorted), without the atmosphere and aberration.
  std::optional<double> catalog_x_px = std::nullopt, catalog_y_px = std::nullopt;
};

// A frame of a turning camera: its rate about its own axes, its exposure, and when it was taken
// (mid-exposure, seconds after the first frame of its sequence). The truth's attitude and every
// star's pixel are at mid-exposure.
struct FrameMotion {
  Eigen::Vector3d rate_deg_per_s = Eigen::Vector3d::Zero();
  double exposure_s = 0.0;
  double time_s = 0.0;
};

// What a detector shows besides stars, as rendered: hot pixels (a fixed pattern of the sensor),
// radiation hits (sharp tracks of 1-20 px at any angle, new in every frame) and stray light (a
// smooth gradient from dark to `stray_light_fraction` of full scale across the frame).
struct Clutter {
  std::optional<int> hot_pixels;  // unset: the sensor's hot_pixel_fraction
  int cosmic_rays = 0;
  double stray_light_fraction = 0.0;
  bool given() const { return hot_pixels || cosmic_rays > 0 || stray_light_fraction > 0.0; }
};
// The most a frame may be given of each (render, run, the evaluations).
inline constexpr int kMostHotPixels = 100000, kMostCosmicRays = 10000;
inline constexpr double kMostStrayLightFraction = 0.9;

struct FrameTruth {
  std::string image;   // file name of the frame, relative to the truth file's folder
  std::string sensor;  // the sensor file's name (as run.json and summary.json record it)
  CameraModel true_camera;
  CameraModel nominal_camera;
  Attitude attitude;
  unsigned long long seed = 0;
  double psf_sigma_px = 0.0;
  double background_e_per_px = 0.0;  // sky + dark, mean per exposure
  double read_noise_e = 0.0;
  double gain_e_per_adu = 1.0;
  double bias_adu = 0.0;
  // The time and place whose observed sky was rendered; unset: the catalog places (no atmosphere).
  std::optional<Observation> sky;
  std::optional<FrameMotion> motion;  // unset: a still camera
  std::optional<Clutter> clutter;     // unset: the sensor's hot pixels alone
  std::vector<TruthStar> stars;
};

struct Spot {
  double x_px = 0.0;
  double y_px = 0.0;
  double flux = 0.0;  // background-subtracted integrated signal, ADU
  double peak = 0.0;  // background-subtracted peak pixel, ADU
  double snr = 0.0;
  int npix = 0;  // pixels above the detection threshold
  bool saturated = false;
  bool blended = false;  // one of several maxima in one connected region
  // On a textured background (foreground, lit cloud): its tile's noise is more than twice the
  // frame's median. Such spots are measured but not used to form identification patterns.
  bool cluttered = false;
  // A streak (its frame's stars are drawn out by motion): the segment the PSF was swept along,
  // its angle from +x towards +y, and its elongation (rms width along over rms width across).
  // Its x_px, y_px are the streak's middle: where the star was at mid-exposure. 0: a round spot.
  double length_px = 0.0, angle_deg = 0.0, elongation = 1.0;
};

struct SpotList {
  std::string image;
  int width_px = 0;
  int height_px = 0;
  std::string method;  // centroid method used for every spot
  double background_adu = 0.0;  // median background level
  double noise_adu = 0.0;       // median background noise sigma
  std::string note;  // how detection departed from its usual way, and why (empty: it did not)
  // What detection found above its threshold and rejected as no star: spikes of one or two bright
  // pixels (hot pixels, radiation hits end-on) and tracks sharper than any optical PSF (hits).
  int rejected_spikes = 0, rejected_tracks = 0;
  // When the image was taken (Julian year), from its FITS DATE-OBS or EXIF DateTimeOriginal.
  std::optional<double> epoch_year;
  std::string epoch_source;  // the date it came from ("EXIF DateTimeOriginal 2023:01:01 21:03:44")
  std::string time_utc;      // the same date as ISO 8601 ("2023-01-01T21:03:44"), taken as UTC
  std::vector<Spot> spots;      // brightest first
};

struct StarMatch {
  int spot = 0;        // index into SpotList::spots
  StarId catalog_id;   // the catalogue and its number
  double x_px = 0.0;
  double y_px = 0.0;
};

// Why a frame was not identified, as a kind; Identification::reason gives the details.
// kFocalBeyondTolerance: nothing matched within the focal tolerance, but a pattern fits a focal
// length beyond it (the reason names it): the camera was given wrongly, or the tolerance too tight.
enum class IdentifyFailure { kNone, kTooFewSpots, kFieldTooNarrow, kBudgetSpent, kNoPatternMatched, kFocalBeyondTolerance };
std::string toString(IdentifyFailure failure);  // "too_few_spots", ... ("none" when solved)
IdentifyFailure identifyFailureFromString(const std::string& name);  // unknown names: kNone

struct Identification {
  std::string spots_file;
  std::string image;
  int width_px = 0;
  int height_px = 0;
  bool solved = false;
  std::string reason;  // why it failed, empty when solved
  IdentifyFailure failure = IdentifyFailure::kNone;  // the kind of that reason
  Attitude attitude;            // boresight through the principal point of camera_estimate
  double focal_scale = 1.0;    // estimated focal length / nominal focal length
  CameraModel camera_estimate;  // the identifier's rough camera (f, principal point, q1)
  // The camera the identifier was told (absent in files written before it was recorded): what
  // `calibrate` starts from, and how it tells identifications of different cameras apart.
  std::optional<CameraModel> nominal_camera;
  double residual_rms_px = 0.0;
  // Sky position of the image centre, pixel ((w-1)/2, (h-1)/2), and the pixel scale there:
  // what the frame shows, whatever the principal point.
  double centre_ra_deg = 0.0;
  double centre_dec_deg = 0.0;
  double pixel_scale_arcsec = 0.0;
  bool principal_point_fitted = false;  // false: held at the nominal value
  int predicted_stars = 0;              // catalog stars expected on the frame
  double false_match_probability = 1.0;  // chance of this many matches at a wrong attitude
  double time_ms = 0.0;
  // The catalog the frame was identified with (StarCatalog::description()), and the epoch its
  // stars were moved to by their proper motions (Julian year) with where that epoch came from:
  // "image" (the file's date), "given" (--epoch), "none" (unknown: J2000.0 assumed).
  std::string star_catalog = "BSC";
  double epoch_year = 2000.0;
  std::string epoch_source = "none";
  // The time and place whose observed sky the frame was identified against (sky.hpp); unset: the
  // catalog places, and the frame's angles include the atmosphere's.
  std::optional<Observation> sky;
  // How a frame given an attitude hint was identified: "tracking" (the hint confirmed) or
  // "lost_in_space" (the hint was stale: the search started from nothing), with why in
  // mode_note; empty when no hint was given.
  std::string mode;
  std::string mode_note;
  std::vector<StarMatch> matches;
};

}  // namespace starcal
