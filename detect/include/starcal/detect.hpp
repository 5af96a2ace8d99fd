#pragma once
// The detect stage: background, segmentation into spots, sub-pixel centroids.
#include <string>

#include "starcal/image_io.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

enum class CentroidMethod {
  kCentreOfGravity,   // "cog": background-subtracted centre of gravity over the window
  kWeightedCog,       // "iwcog": iteratively Gaussian-weighted centre of gravity
  kGaussianFit,       // "gauss": pixel-integrated 2-D Gaussian least squares (default)
};
std::string toString(CentroidMethod method);
// The methods' names, as the CLI's --method and Python's method= take them.
inline constexpr const char* kCentroidMethodNames[] = {"cog", "iwcog", "gauss"};
// Throws InputError for an unknown name.
CentroidMethod centroidMethodFromString(const std::string& name);

// The detection thresholds a user may ask for (noise sigmas): below 2 noise is detected as stars,
// above 100 only the brightest stars of a frame remain.
inline constexpr double kLowestDetectionThresholdSigma = 2.0, kHighestDetectionThresholdSigma = 100.0;

struct DetectOptions {
  CentroidMethod method = CentroidMethod::kGaussianFit;
  double threshold_sigma = 5.0;  // a spot needs a pixel this many noise sigmas above background
  double grow_sigma = 3.0;       // its region grows over pixels above this
  int min_area_px = 3;           // pixels above grow_sigma; fewer is noise or a hot pixel
  int max_area_px = 5000;        // larger regions are not stars (glints, the Moon, a bright edge)
  int tile_px = 64;              // background tiles (for gradients and vignetting)
  double min_neighbour_ratio = 0.25;  // mean 4-neighbour / peak; below: a hot pixel or spike
  double saturation_adu = 0.0;   // pixels at or above are saturated (<= 0: never)
  double gain_e_per_adu = 0.0;   // for the star's own shot noise in the SNR (<= 0: unknown)
  double psf_sigma_px = 1.0;     // starting width for the Gaussian fit and IWCoG weights
  int max_spots = 2000;          // brightest kept when more are found
  // The camera turns during the exposure (the sensor's angular rate): when the frame's bright
  // spots are streaks, they are measured as streaks. Off, elongated stars (coma, a mount shaken
  // by wind) are measured as round spots: nothing is assumed of a camera nobody said moves.
  bool camera_turns = false;
  // Smallest background noise believed (ADU). A sky clipped to black or a flat synthetic
  // background measures 0; integer files get one count (below it is quantisation).
  double min_noise_adu = 0.0;
};

// Robust per-tile background level and noise (sigma-clipped mean and standard deviation).
struct BackgroundModel {
  int tiles_x = 0, tiles_y = 0, tile_px = 64;
  std::vector<float> level;  // ADU, per tile
  std::vector<float> noise;  // ADU, per tile
  double levelAt(double x, double y) const;  // bilinear between tile centres
  double noiseAt(double x, double y) const;
};
BackgroundModel estimateBackground(const Image& image, int tile_px);
BackgroundModel estimateBackground(const Image16& image, int tile_px);

// The same detection on either pixel type; the 16-bit path reads half the bytes and gives the
// same spots as the float path for the same counts.
SpotList detectSpots(const Image& image, const DetectOptions& options = {});
SpotList detectSpots(const Image16& image, const DetectOptions& options = {});
// A loaded file: its counts when it has them (8/16-bit grey), else its float pixels.
SpotList detectSpots(const LoadedImage& image, const DetectOptions& options = {});

// Detection settings a sensor implies: its gain, saturation level (ADC top or full well,
// whichever comes first) and PSF width.
DetectOptions detectOptionsFor(const Sensor& sensor, CentroidMethod method = CentroidMethod::kGaussianFit);

}  // namespace starcal
