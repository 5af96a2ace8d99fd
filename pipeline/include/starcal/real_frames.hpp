#pragma once
#include <cmath>
// Real night-sky frames against independent solves: `starcal eval-real`.
//
// A folder holds images and, beside each, <stem>.reference.json from another solver
// (astrometry.net: centre, focal length in px, matched stars with pixel and sky positions).
// Each frame goes through detect -> identify -> calibrate knowing only its pixel count and a
// focal-length guess, and the result is checked against the reference.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "starcal/field_search.hpp"
#include "starcal/catalog.hpp"
#include "starcal/identify.hpp"
#include "starcal/image_io.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

struct ReferenceStar {
  double x_px = 0.0, y_px = 0.0;  // starcal's pixel convention
  double ra_deg = 0.0, dec_deg = 0.0;
};

struct ReferenceSolve {
  std::string image;  // file name beside the reference
  int width_px = 0, height_px = 0;
  bool solved = false;
  double centre_ra_deg = 0.0, centre_dec_deg = 0.0;
  double focal_px = 0.0;  // 0 when not solved
  double rms_residual_px = 0.0;
  std::vector<ReferenceStar> stars;
};
// Throws InputError naming the file and field.
ReferenceSolve loadReferenceSolve(const std::string& path);

struct RealEvalOptions {
  double focal_error_percent = 3.0;  // the guess handed to starcal: reference focal * (1 + this)
  double focal_tolerance = kDefaultFocalTolerance;  // what starcal is told about its guess
  // Set: no guess at all; each frame's field is searched in this range (--fov-deg MIN:MAX), and
  // the frame then identified and calibrated with the field found.
  std::optional<FieldRange> field_range;
  std::string cache_dir;             // pattern databases (empty: built every time)
  std::vector<std::vector<std::string>> groups;  // image stems calibrated together (one camera)
  // When set, each frame's <stem>.spots.json and <stem>.id.json are written here, as `run` writes
  // them: what eval-real found can be inspected and calibrated like any other frame's.
  std::string sidecar_dir;
};

struct RealFrameCheck {
  std::string image;
  bool reference_solved = false;
  bool solved = false;
  std::string reason;  // why not solved
  int spots = 0;
  int matches = 0, checked = 0, wrong = 0;  // matches near a reference star, and those > 30" off
  // NaN (null in JSON) when there is nothing to compare with: the reference did not solve the
  // frame, or the frame's own calibration was not determined.
  double centre_error_px = std::nan("");      // image-centre sky position vs the reference, in px
  double focal_error_percent = std::nan("");  // single-frame calibration vs the reference focal
  double residual_rms_px = 0.0, reference_rms_px = 0.0;
  bool principal_point_fitted = false;
  std::string calibration;  // free parameters of the single-frame calibration and its note
  double false_match_probability = 1.0;
  double detect_identify_ms = 0.0;
  double searched_field_deg = std::nan("");  // with a field range: the field the search found
};

struct RealGroupCheck {
  std::vector<std::string> images;
  bool calibrated = false;
  std::string reason;
  double focal_px = 0.0, reference_mean_focal_px = 0.0, focal_error_percent = 0.0;
  double focal_standard_error_px = 0.0;
  std::string parameters;
};

struct RealEvaluation {
  std::vector<RealFrameCheck> frames;
  std::vector<RealGroupCheck> groups;
  int solvable = 0, identified = 0, wrong_frames = 0, refused_negatives = 0, negatives = 0;
  nlohmann::json toJson() const;
  std::string text() const;  // the per-frame table and the totals, for the console
};

// Throws InputError when `dir` holds no image with a reference beside it.
// `catalog_choice`: as --catalog ("auto": each frame's camera gets the catalog its field needs).
RealEvaluation evaluateRealFrames(const std::string& dir, const std::string& catalog_choice, const RealEvalOptions& options);

}  // namespace starcal
