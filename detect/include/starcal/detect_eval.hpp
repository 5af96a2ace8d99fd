#pragma once
// Detection accuracy against render truth: completeness, false detections, centroid error and
// its ratio to the Cramer-Rao lower bound.
#include <nlohmann/json.hpp>
#include <string>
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

// Truth stars of one bin (of magnitude or SNR) and how many were found.
struct CompletenessBin {
  std::string bin;  // "4-5", "< 3", ">= 300"
  double low = 0, high = 0;
  int stars = 0, found = 0;
  double completeness() const { return stars ? double(found) / stars : 0.0; }
};

// Centroid error of a set of stars, per axis.
struct CentroidAccuracy {
  int stars = 0;
  double bias_x_px = 0, bias_y_px = 0, rms_per_axis_px = 0, crlb_per_axis_px = 0;
  double rmsOverCrlb() const { return stars ? rms_per_axis_px / crlb_per_axis_px : 0.0; }
};

struct SnrBin {
  CompletenessBin completeness;
  CentroidAccuracy centroid;  // isolated, unsaturated stars of the bin
};

// Mean centroid error against the star's sub-pixel phase (the S-curve of a centroider).
struct PhaseBin {
  double phase_from = 0;
  int stars = 0;
  double mean_error_px = 0, standard_error_px = 0;
};

struct MissedStar {
  int frame = 0;
  StarId catalog_id;
  double mag = 0, x_px = 0, y_px = 0, snr = 0;
};

struct FalseDetection {
  int frame = 0;
  double x_px = 0, y_px = 0, snr = 0;
  int npix = 0;
  bool blended = false;
};

struct DetectionEvaluation {
  int frames = 0;
  double match_radius_px = 2.0;
  int truth_stars = 0;  // on the detector, companions excluded
  int detected = 0;
  int false_detections = 0;
  int rejected_spikes = 0, rejected_tracks = 0;  // what detection rejected as no star (SpotList)
  int unresolved_companions = 0;  // catalogue doubles closer than 2 sigma, left out of completeness
  int stars_snr_ge_10 = 0, found_snr_ge_10 = 0;
  std::vector<CompletenessBin> by_magnitude;
  std::vector<SnrBin> by_snr;
  CentroidAccuracy centroid_snr_ge_20;  // isolated, unsaturated, SNR >= 20
  CentroidAccuracy centroid_saturated;
  CentroidAccuracy centroid_crowded_or_blended;  // and streaks the detector's edge cuts
  std::vector<PhaseBin> s_curve_x, s_curve_y;
  double s_curve_max_abs_px = 0, s_curve_max_abs_standard_error_px = 0;
  std::vector<MissedStar> missed_snr_ge_10;     // the first 100
  std::vector<FalseDetection> false_examples;  // the first 100
  std::vector<CentroidRecord> records;          // every matched star (not in the JSON)

  double falseDetectionsPerFrame() const { return frames ? double(false_detections) / frames : 0.0; }
  double completenessSnrGe10() const { return stars_snr_ge_10 ? double(found_snr_ge_10) / stars_snr_ge_10 : 0.0; }
};

struct FrameDetection {
  FrameTruth truth;
  SpotList spots;
};

DetectionEvaluation evaluateDetection(const std::vector<FrameDetection>& frames, double match_radius_px = 2.0);
nlohmann::json toJson(const DetectionEvaluation& evaluation);
// Reads what toJson writes (without the per-star records, which it does not hold).
DetectionEvaluation detectionEvaluationFromJson(const nlohmann::json& json, const std::string& file);
// Evaluations of consecutive sets of frames (a campaign's shards, in order) as one: counts add,
// centroid statistics pool over their stars, the examples keep the first 100 with the frame
// numbered in the whole. Equal to evaluating all the frames at once but for the rounding of sums.
DetectionEvaluation combineDetections(const std::vector<DetectionEvaluation>& parts);
std::string toText(const DetectionEvaluation& evaluation);  // the same, as printable tables

}  // namespace starcal
