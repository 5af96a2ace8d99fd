#pragma once
// Detection accuracy against render truth: completeness, false detections, centroid error and
// its ratio to the Cramer-Rao lower bound.
#include <nlohmann/json.hpp>
#include <vector>

#include "starcal/types.hpp"

namespace starcal {

// Per-axis centroid variance bound for a pixel-integrated Gaussian PSF of sigma s (px), N signal
// electrons and b background electrons per pixel (read noise squared included), pixel size 1:
// Mortensen et al. 2010, var = (s_a^2/N)(16/9 + 8 pi s_a^2 b / N), s_a^2 = s^2 + 1/12.
double centroidCrlbVariance(double sigma_px, double electrons, double background_e_per_px);

// One detected truth star: its centroid error and conditions, for plots.
struct CentroidRecord {
  double x_px = 0, y_px = 0, dx = 0, dy = 0, snr = 0, mag = 0, crlb_px = 0;
  bool saturated = false, blended = false, crowded = false;
};

struct DetectionEvaluation {
  int frames = 0;
  int truth_stars = 0;
  int detected = 0;
  int false_detections = 0;
  int unresolved_companions = 0;  // catalogue doubles closer than 2 sigma, left out of completeness
  double match_radius_px = 2.0;
  nlohmann::json report;  // all the tables below, for JSON output
  std::string text;       // the same, as a printable table
  std::vector<CentroidRecord> records;
};

struct FrameDetection {
  FrameTruth truth;
  SpotList spots;
};

DetectionEvaluation evaluateDetection(const std::vector<FrameDetection>& frames, double match_radius_px = 2.0);

}  // namespace starcal
