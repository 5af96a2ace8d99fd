#pragma once
// Centroid estimators on a window of a frame (internal to the detect stage).
#include <vector>

#include "starcal/detect.hpp"

namespace starcal::detail {

// The largest centroid window, per side: larger spots are measured by their moments instead.
inline constexpr int kMaxWindowPx = 32;

struct Window {
  int x0 = 0, y0 = 0, width = 0, height = 0;  // pixel bounds, clipped to the image
};

struct CentroidInput {
  const float* pixels = nullptr;  // the window's raw values, row-major, window.width per row
  int image_width = 0, image_height = 0;
  Window window;
  double background = 0.0;  // ADU under the star
  double noise = 0.0;       // background noise sigma, ADU
  double saturation_adu = 0.0;
  double gain_e_per_adu = 0.0;
  double psf_sigma_px = 1.0;
  std::vector<int> excluded;  // linear indices of pixels to ignore (hot pixels, spikes)
  // Stars next to this one (from an earlier pass of the fit); their modelled light is taken out
  // of the window before this star is measured, which is how blended pairs are separated.
  struct Neighbour {
    double x, y, flux, sigma;
  };
  std::vector<Neighbour> neighbours;
  double start_x = -1.0, start_y = -1.0;  // optional starting position (< 0: from the data)
};

struct CentroidResult {
  double x = 0.0, y = 0.0;
  double flux = 0.0;
  double sigma = 0.0;  // fitted PSF width (Gaussian fit), else the input's
  bool ok = false;
};

CentroidResult centreOfGravity(const CentroidInput& input);
CentroidResult weightedCentreOfGravity(const CentroidInput& input);
CentroidResult gaussianFit(const CentroidInput& input);

// Several stars in one window fitted as one model: a position and flux each, one shared PSF
// width and background offset. Empty when the data do not hold them all apart (a flux that
// is not positive, two stars merging, a star leaving the window).
struct StarGuess {
  double x, y, flux;
};
std::vector<CentroidResult> gaussianFitTogether(const CentroidInput& input, const std::vector<StarGuess>& guesses);

}  // namespace starcal::detail
