#include "starcal/detect_eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include "starcal/attitude.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

constexpr int kListedExamples = 100;  // missed stars and false detections kept as examples
constexpr int kPhaseBins = 10;

double effectiveBackground(const FrameTruth& truth) {
  return truth.background_e_per_px + truth.read_noise_e * truth.read_noise_e +
         truth.gain_e_per_adu * truth.gain_e_per_adu / 12.0;
}

double truthSnr(const FrameTruth& truth, const TruthStar& star) {
  const double aperture = 4.0 * kPi * truth.psf_sigma_px * truth.psf_sigma_px;
  return star.electrons / std::sqrt(star.electrons + aperture * effectiveBackground(truth));
}

std::vector<CompletenessBin> magnitudeBins() {
  return {{"< 3", -5, 3},     {"3-4", 3, 4},     {"4-5", 4, 5},     {"5-5.5", 5, 5.5},
          {"5.5-6", 5.5, 6}, {"6-6.5", 6, 6.5}, {"6.5-7", 6.5, 7}, {">= 7", 7, 99}};
}

std::vector<CompletenessBin> snrBins() {
  return {{"< 5", 0, 5},     {"5-10", 5, 10},     {"10-20", 10, 20},     {"20-30", 20, 30},
          {"30-50", 30, 50}, {"50-100", 50, 100}, {"100-300", 100, 300}, {">= 300", 300, 1e9}};
}

int binOf(const std::vector<CompletenessBin>& bins, double value) {
  for (std::size_t i = 0; i < bins.size(); ++i) {
    if (value >= bins[i].low && value < bins[i].high) return static_cast<int>(i);
  }
  return -1;
}

void count(std::vector<CompletenessBin>& bins, double value, bool found) {
  if (int b = binOf(bins, value); b >= 0) {
    ++bins[b].stars;
    bins[b].found += found;
  }
}

struct MatchedStar {
  double dx = 0, dy = 0, snr = 0, crlb_variance = 0, phase_x = 0, phase_y = 0;
  bool saturated = false, blended = false, crowded = false;
};

struct Accumulator {
  int n = 0;
  double sum_dx = 0, sum_dy = 0, sum_sq = 0, sum_crlb = 0;
  void add(const MatchedStar& m) {
    ++n;
    sum_dx += m.dx;
    sum_dy += m.dy;
    sum_sq += m.dx * m.dx + m.dy * m.dy;
    sum_crlb += m.crlb_variance;
  }
  double rmsPerAxis() const { return n ? std::sqrt(sum_sq / (2.0 * n)) : 0.0; }
  CentroidAccuracy accuracy() const {
    return {n, n ? sum_dx / n : 0.0, n ? sum_dy / n : 0.0, rmsPerAxis(), n ? std::sqrt(sum_crlb / n) : 0.0};
  }
};

// Catalogue doubles closer than two PSF sigmas make one spot; only the brighter can be found.
std::vector<bool> unresolvedCompanions(const FrameTruth& truth) {
  const auto& stars = truth.stars;
  std::vector<bool> companion(stars.size(), false);
  for (std::size_t i = 0; i < stars.size(); ++i) {
    for (std::size_t k = 0; k < stars.size(); ++k) {
      const double d = std::hypot(stars[k].x_px - stars[i].x_px, stars[k].y_px - stars[i].y_px);
      if (k != i && d < 2.0 * truth.psf_sigma_px &&
          (stars[k].electrons > stars[i].electrons || (stars[k].electrons == stars[i].electrons && k < i))) {
        companion[i] = true;
      }
    }
  }
  return companion;
}

// Closest pairs first, each star and spot used once: spot index of each star (-1: missed).
std::vector<int> matchStarsToSpots(const FrameDetection& frame, const std::vector<bool>& companion, double radius_px,
                                   std::vector<int>& star_of_spot) {
  const auto& stars = frame.truth.stars;
  const auto& spots = frame.spots.spots;
  struct Candidate {
    double distance;
    int star, spot;
  };
  std::vector<Candidate> candidates;
  for (int i = 0; i < static_cast<int>(stars.size()); ++i) {
    if (companion[i]) continue;
    for (int j = 0; j < static_cast<int>(spots.size()); ++j) {
      const double d = std::hypot(spots[j].x_px - stars[i].x_px, spots[j].y_px - stars[i].y_px);
      if (d <= radius_px) candidates.push_back({d, i, j});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](auto& a, auto& b) { return a.distance < b.distance; });
  std::vector<int> spot_of_star(stars.size(), -1);
  star_of_spot.assign(spots.size(), -1);
  for (const auto& c : candidates) {
    if (spot_of_star[c.star] >= 0 || star_of_spot[c.spot] >= 0) continue;
    spot_of_star[c.star] = c.spot;
    star_of_spot[c.spot] = c.star;
  }
  return spot_of_star;
}

// How far a star of the frame moves during its exposure (px): the camera's turn about x and y
// moves every star alike, its roll moves a star at the corner the most.
double smearLengthPx(const FrameTruth& truth) {
  if (!truth.motion) return 0.0;
  const Eigen::Vector3d rate = truth.motion->rate_deg_per_s * kDegToRad;
  const CameraModel& c = truth.true_camera;
  const double corner_px = 0.5 * std::hypot(c.width_px, c.height_px);
  return (std::hypot(rate.x(), rate.y()) * c.focal_mm / c.pitch_mm + std::abs(rate.z()) * corner_px) * truth.motion->exposure_s;
}

// A streak the detector's edge cuts: its middle is no longer the middle of its light.
bool isCutByEdge(const FrameTruth& truth, const TruthStar& star) {
  const double smear = smearLengthPx(truth);
  if (smear <= 0.0) return false;
  const double reach = 0.5 * smear + 3.0 * truth.psf_sigma_px;
  return star.x_px < reach - 0.5 || star.y_px < reach - 0.5 || star.x_px > truth.true_camera.width_px - 0.5 - reach ||
         star.y_px > truth.true_camera.height_px - 0.5 - reach;
}

// Another star close enough to add more than 1 % of light under this one's PSF (drawn out by
// the frame's motion, two streaks are that much closer).
bool isCrowded(const FrameTruth& truth, int index) {
  const TruthStar& star = truth.stars[index];
  const double smear = smearLengthPx(truth);
  for (int k = 0; k < static_cast<int>(truth.stars.size()); ++k) {
    if (k == index) continue;
    const double d = std::max(0.0, std::hypot(truth.stars[k].x_px - star.x_px, truth.stars[k].y_px - star.y_px) - smear);
    if (d < 6.0 * truth.psf_sigma_px && truth.stars[k].electrons * std::exp(-d * d / 4.0) > 0.01 * star.electrons) {
      return true;
    }
  }
  return false;
}

MatchedStar measure(const FrameTruth& truth, int index, const Spot& spot, double snr) {
  const TruthStar& star = truth.stars[index];
  MatchedStar m;
  m.dx = spot.x_px - star.x_px;
  m.dy = spot.y_px - star.y_px;
  m.snr = snr;
  m.crlb_variance = centroidCrlbVariance(truth.psf_sigma_px, star.electrons, effectiveBackground(truth));
  m.phase_x = star.x_px - std::floor(star.x_px + 0.5);
  m.phase_y = star.y_px - std::floor(star.y_px + 0.5);
  m.saturated = spot.saturated;
  m.blended = spot.blended;
  m.crowded = isCrowded(truth, index) || isCutByEdge(truth, star);
  return m;
}

// Completeness counts, examples and centroid errors of one frame.
void evaluateFrame(const FrameDetection& frame, int frame_index, DetectionEvaluation& result,
                   std::vector<MatchedStar>& matched) {
  const auto& stars = frame.truth.stars;
  const auto& spots = frame.spots.spots;
  const std::vector<bool> companion = unresolvedCompanions(frame.truth);
  result.rejected_spikes += frame.spots.rejected_spikes;
  result.rejected_tracks += frame.spots.rejected_tracks;
  std::vector<int> star_of_spot;
  const std::vector<int> spot_of_star = matchStarsToSpots(frame, companion, result.match_radius_px, star_of_spot);
  for (int j = 0; j < static_cast<int>(spots.size()); ++j) {
    if (star_of_spot[j] >= 0) continue;
    ++result.false_detections;
    if (result.false_examples.size() < kListedExamples) {
      result.false_examples.push_back({frame_index, spots[j].x_px, spots[j].y_px, spots[j].snr, spots[j].npix, spots[j].blended});
    }
  }
  for (int i = 0; i < static_cast<int>(stars.size()); ++i) {
    const TruthStar& star = stars[i];
    if (!star.on_detector) continue;
    if (companion[i]) {
      ++result.unresolved_companions;
      continue;
    }
    const double snr = truthSnr(frame.truth, star);
    const bool found = spot_of_star[i] >= 0;
    ++result.truth_stars;
    result.detected += found;
    count(result.by_magnitude, star.mag, found);
    for (auto& bin : result.by_snr) {
      if (snr >= bin.completeness.low && snr < bin.completeness.high) {
        ++bin.completeness.stars;
        bin.completeness.found += found;
        break;
      }
    }
    if (snr >= 10) {
      ++result.stars_snr_ge_10;
      result.found_snr_ge_10 += found;
    }
    if (!found) {
      if (snr >= 10 && result.missed_snr_ge_10.size() < kListedExamples) {
        result.missed_snr_ge_10.push_back({frame_index, star.catalog_id, star.mag, star.x_px, star.y_px, snr});
      }
      continue;
    }
    const MatchedStar m = measure(frame.truth, i, spots[spot_of_star[i]], snr);
    matched.push_back(m);
    result.records.push_back({star.x_px, star.y_px, m.dx, m.dy, snr, star.mag, std::sqrt(m.crlb_variance), m.saturated,
                              m.blended, m.crowded});
  }
}

std::vector<PhaseBin> phaseCurve(const std::vector<Accumulator>& bins, bool x_axis) {
  std::vector<PhaseBin> curve;
  for (int b = 0; b < kPhaseBins; ++b) {
    const auto& a = bins[b];
    const double mean = a.n ? (x_axis ? a.sum_dx : a.sum_dy) / a.n : 0.0;
    const double error = a.n > 1 ? std::sqrt(a.sum_sq / a.n) / std::sqrt(double(a.n)) : 0.0;
    curve.push_back({-0.5 + 0.1 * b, a.n, mean, error});
  }
  return curve;
}

// The largest mean error of either S-curve, with its standard error.
void setSCurveMaximum(DetectionEvaluation& result) {
  for (const auto* curve : {&result.s_curve_x, &result.s_curve_y}) {
    for (const auto& bin : *curve) {
      if (std::abs(bin.mean_error_px) > result.s_curve_max_abs_px) {
        result.s_curve_max_abs_px = std::abs(bin.mean_error_px);
        result.s_curve_max_abs_standard_error_px = bin.standard_error_px;
      }
    }
  }
}

// Centroid accuracy: isolated, unsaturated stars (saturated and crowded ones reported apart).
void summariseCentroids(const std::vector<MatchedStar>& matched, DetectionEvaluation& result) {
  Accumulator clean_snr20, saturated, crowded;
  std::vector<Accumulator> by_snr(result.by_snr.size());
  std::vector<Accumulator> phase_x(kPhaseBins), phase_y(kPhaseBins);
  const auto bins = snrBins();
  for (const auto& m : matched) {
    if (m.saturated) {
      saturated.add(m);
      continue;
    }
    if (m.crowded || m.blended) {
      crowded.add(m);
      continue;
    }
    if (int b = binOf(bins, m.snr); b >= 0) by_snr[b].add(m);
    if (m.snr < 20) continue;
    clean_snr20.add(m);
    MatchedStar only_x = m, only_y = m;
    only_x.dy = 0;
    only_y.dx = 0;
    phase_x[std::clamp(static_cast<int>((m.phase_x + 0.5) * kPhaseBins), 0, kPhaseBins - 1)].add(only_x);
    phase_y[std::clamp(static_cast<int>((m.phase_y + 0.5) * kPhaseBins), 0, kPhaseBins - 1)].add(only_y);
  }
  for (std::size_t b = 0; b < by_snr.size(); ++b) result.by_snr[b].centroid = by_snr[b].accuracy();
  result.centroid_snr_ge_20 = clean_snr20.accuracy();
  result.centroid_saturated = saturated.accuracy();
  result.centroid_crowded_or_blended = crowded.accuracy();
  result.s_curve_x = phaseCurve(phase_x, true);
  result.s_curve_y = phaseCurve(phase_y, false);
  setSCurveMaximum(result);
}

nlohmann::json toJson(const CentroidAccuracy& a) {
  return {{"stars", a.stars},
          {"bias_x_px", a.bias_x_px},
          {"bias_y_px", a.bias_y_px},
          {"rms_per_axis_px", a.rms_per_axis_px},
          {"rms_radial_px", a.rms_per_axis_px * std::sqrt(2.0)},
          {"crlb_per_axis_px", a.crlb_per_axis_px}};
}

nlohmann::json toJson(const std::vector<PhaseBin>& curve) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& bin : curve) {
    out.push_back({{"phase_from", bin.phase_from},
                   {"stars", bin.stars},
                   {"mean_error_px", bin.mean_error_px},
                   {"standard_error_px", bin.standard_error_px}});
  }
  return out;
}

std::string format(const char* pattern, auto... values) {
  char line[512];
  std::snprintf(line, sizeof line, pattern, values...);
  return line;
}

}  // namespace

double centroidCrlbVariance(double sigma_px, double electrons, double background_e_per_px) {
  const double sa2 = sigma_px * sigma_px + 1.0 / 12.0;
  return sa2 / electrons * (16.0 / 9.0 + 8.0 * kPi * sa2 * background_e_per_px / electrons);
}

DetectionEvaluation evaluateDetection(const std::vector<FrameDetection>& frames, double match_radius_px) {
  DetectionEvaluation result;
  result.frames = static_cast<int>(frames.size());
  result.match_radius_px = match_radius_px;
  result.by_magnitude = magnitudeBins();
  for (const auto& bin : snrBins()) result.by_snr.push_back({bin, {}});
  std::vector<MatchedStar> matched;
  for (int f = 0; f < result.frames; ++f) evaluateFrame(frames[f], f, result, matched);
  summariseCentroids(matched, result);
  return result;
}

nlohmann::json toJson(const DetectionEvaluation& e) {
  nlohmann::json j;
  j["frames"] = e.frames;
  j["match_radius_px"] = e.match_radius_px;
  j["truth_stars_on_detector"] = e.truth_stars;
  j["detected"] = e.detected;
  j["unresolved_companions_excluded"] = e.unresolved_companions;
  j["false_detections"] = e.false_detections;
  j["false_detections_per_frame"] = e.falseDetectionsPerFrame();
  j["rejected"] = {{"spikes", e.rejected_spikes}, {"tracks", e.rejected_tracks}};
  j["completeness_snr_ge_10"] = e.completenessSnrGe10();
  j["stars_snr_ge_10"] = e.stars_snr_ge_10;
  for (const auto& bin : e.by_magnitude) {
    j["completeness_by_magnitude"].push_back(
        {{"bin", bin.bin}, {"stars", bin.stars}, {"found", bin.found}, {"completeness", bin.completeness()}});
  }
  for (const auto& [bin, centroid] : e.by_snr) {
    j["by_snr"].push_back({{"bin", bin.bin},
                           {"stars", bin.stars},
                           {"found", bin.found},
                           {"completeness", bin.completeness()},
                           {"centroid_stars", centroid.stars},
                           {"rms_per_axis_px", centroid.rms_per_axis_px},
                           {"crlb_per_axis_px", centroid.crlb_per_axis_px},
                           {"rms_over_crlb", centroid.rmsOverCrlb()}});
  }
  j["centroid_snr_ge_20"] = toJson(e.centroid_snr_ge_20);
  j["centroid_saturated"] = toJson(e.centroid_saturated);
  j["centroid_crowded_or_blended"] = toJson(e.centroid_crowded_or_blended);
  j["s_curve_x"] = toJson(e.s_curve_x);
  j["s_curve_y"] = toJson(e.s_curve_y);
  j["missed_snr_ge_10_first_100"] = nlohmann::json::array();
  for (const auto& m : e.missed_snr_ge_10) {
    nlohmann::json missed = {{"frame", m.frame}, {"mag", m.mag}, {"x_px", m.x_px}, {"y_px", m.y_px}, {"snr", m.snr}};
    addStarId(missed, m.catalog_id);
    j["missed_snr_ge_10_first_100"].push_back(std::move(missed));
  }
  j["false_detections_first_100"] = nlohmann::json::array();
  for (const auto& s : e.false_examples) {
    j["false_detections_first_100"].push_back({{"frame", s.frame}, {"x_px", s.x_px}, {"y_px", s.y_px}, {"snr", s.snr},
                                               {"npix", s.npix}, {"blended", s.blended}});
  }
  j["s_curve_max_abs_px"] = e.s_curve_max_abs_px;
  j["s_curve_max_abs_standard_error_px"] = e.s_curve_max_abs_standard_error_px;
  return j;
}

namespace {

CentroidAccuracy centroidFromJson(const FieldReader& f) {
  return {f.integer("stars"), f.number("bias_x_px", 0.0), f.number("bias_y_px", 0.0), f.number("rms_per_axis_px"),
          f.number("crlb_per_axis_px")};
}

std::vector<PhaseBin> phaseCurveFromJson(const FieldReader& top, const char* key) {
  std::vector<PhaseBin> curve;
  const Json& bins = top.array(key);
  for (std::size_t k = 0; k < bins.size(); ++k) {
    const FieldReader f = top.element(bins[k], key, k);
    curve.push_back({f.number("phase_from"), f.integer("stars"), f.number("mean_error_px"), f.number("standard_error_px")});
  }
  return curve;
}

// Sums of a centroid statistic over its stars, so that parts pool exactly as their stars would.
struct PooledAccuracy {
  double n = 0, sum_dx = 0, sum_dy = 0, sum_sq = 0, sum_crlb = 0;
  void add(const CentroidAccuracy& a) {
    n += a.stars;
    sum_dx += a.stars * a.bias_x_px;
    sum_dy += a.stars * a.bias_y_px;
    sum_sq += 2.0 * a.stars * a.rms_per_axis_px * a.rms_per_axis_px;
    sum_crlb += a.stars * a.crlb_per_axis_px * a.crlb_per_axis_px;
  }
  CentroidAccuracy accuracy() const {
    if (n == 0) return {};
    return {static_cast<int>(n), sum_dx / n, sum_dy / n, std::sqrt(sum_sq / (2.0 * n)), std::sqrt(sum_crlb / n)};
  }
};

// One phase bin's sums from its mean and standard error (phaseCurve's inverse; a bin of one star
// has its square in the mean, since the other axis is zero).
void addPhaseBin(const PhaseBin& bin, Accumulator& sums) {
  sums.n += bin.stars;
  sums.sum_dx += bin.stars * bin.mean_error_px;  // phaseCurve reads the axis of its curve
  sums.sum_dy += bin.stars * bin.mean_error_px;
  const double n = bin.stars;
  sums.sum_sq += bin.stars > 1 ? bin.standard_error_px * bin.standard_error_px * n * n : n * bin.mean_error_px * bin.mean_error_px;
}

template <class Example>
void appendExamples(const std::vector<Example>& from, int frame_offset, std::vector<Example>& to) {
  for (const Example& example : from) {
    if (to.size() >= kListedExamples) return;
    to.push_back(example);
    to.back().frame += frame_offset;
  }
}

}  // namespace

DetectionEvaluation detectionEvaluationFromJson(const nlohmann::json& json, const std::string& file) {
  const FieldReader f(json, file);
  DetectionEvaluation e;
  e.frames = f.integer("frames");
  e.match_radius_px = f.number("match_radius_px");
  e.truth_stars = f.integer("truth_stars_on_detector");
  e.detected = f.integer("detected");
  e.unresolved_companions = f.integer("unresolved_companions_excluded");
  e.false_detections = f.integer("false_detections");
  if (f.has("rejected")) {
    e.rejected_spikes = f.object("rejected").integer("spikes", 0);
    e.rejected_tracks = f.object("rejected").integer("tracks", 0);
  }
  e.stars_snr_ge_10 = f.integer("stars_snr_ge_10");
  e.found_snr_ge_10 = static_cast<int>(std::lround(f.number("completeness_snr_ge_10") * e.stars_snr_ge_10));
  const std::vector<CompletenessBin> magnitudes = magnitudeBins(), snrs = snrBins();
  const Json& by_magnitude = f.array("completeness_by_magnitude");
  const Json& by_snr = f.array("by_snr");
  if (by_magnitude.size() != magnitudes.size() || by_snr.size() != snrs.size()) f.fail("by_snr", "does not hold this version's bins");
  for (std::size_t k = 0; k < magnitudes.size(); ++k) {
    const FieldReader bin = f.element(by_magnitude[k], "completeness_by_magnitude", k);
    e.by_magnitude.push_back(magnitudes[k]);
    e.by_magnitude.back().stars = bin.integer("stars");
    e.by_magnitude.back().found = bin.integer("found");
  }
  for (std::size_t k = 0; k < snrs.size(); ++k) {
    const FieldReader bin = f.element(by_snr[k], "by_snr", k);
    SnrBin& out = e.by_snr.emplace_back(SnrBin{snrs[k], {}});
    out.completeness.stars = bin.integer("stars");
    out.completeness.found = bin.integer("found");
    out.centroid = {bin.integer("centroid_stars"), 0.0, 0.0, bin.number("rms_per_axis_px"), bin.number("crlb_per_axis_px")};
  }
  e.centroid_snr_ge_20 = centroidFromJson(f.object("centroid_snr_ge_20"));
  e.centroid_saturated = centroidFromJson(f.object("centroid_saturated"));
  e.centroid_crowded_or_blended = centroidFromJson(f.object("centroid_crowded_or_blended"));
  e.s_curve_x = phaseCurveFromJson(f, "s_curve_x");
  e.s_curve_y = phaseCurveFromJson(f, "s_curve_y");
  const Json& missed = f.array("missed_snr_ge_10_first_100");
  for (std::size_t k = 0; k < missed.size(); ++k) {
    const FieldReader m = f.element(missed[k], "missed_snr_ge_10_first_100", k);
    e.missed_snr_ge_10.push_back({m.integer("frame"), starIdFrom(m), m.number("mag"), m.number("x_px"), m.number("y_px"), m.number("snr")});
  }
  const Json& false_examples = f.array("false_detections_first_100");
  for (std::size_t k = 0; k < false_examples.size(); ++k) {
    const FieldReader m = f.element(false_examples[k], "false_detections_first_100", k);
    e.false_examples.push_back(
        {m.integer("frame"), m.number("x_px"), m.number("y_px"), m.number("snr"), m.integer("npix"), m.boolean("blended", false)});
  }
  e.s_curve_max_abs_px = f.number("s_curve_max_abs_px");
  e.s_curve_max_abs_standard_error_px = f.number("s_curve_max_abs_standard_error_px");
  return e;
}

DetectionEvaluation combineDetections(const std::vector<DetectionEvaluation>& parts) {
  DetectionEvaluation out;
  out.by_magnitude = magnitudeBins();
  for (const auto& bin : snrBins()) out.by_snr.push_back({bin, {}});
  PooledAccuracy snr20, saturated, crowded;
  std::vector<PooledAccuracy> by_snr(out.by_snr.size());
  std::vector<Accumulator> phase_x(kPhaseBins), phase_y(kPhaseBins);
  for (const DetectionEvaluation& part : parts) {
    appendExamples(part.missed_snr_ge_10, out.frames, out.missed_snr_ge_10);
    appendExamples(part.false_examples, out.frames, out.false_examples);
    out.frames += part.frames;
    out.match_radius_px = part.match_radius_px;
    out.truth_stars += part.truth_stars;
    out.detected += part.detected;
    out.false_detections += part.false_detections;
    out.rejected_spikes += part.rejected_spikes;
    out.rejected_tracks += part.rejected_tracks;
    out.unresolved_companions += part.unresolved_companions;
    out.stars_snr_ge_10 += part.stars_snr_ge_10;
    out.found_snr_ge_10 += part.found_snr_ge_10;
    for (std::size_t b = 0; b < out.by_magnitude.size() && b < part.by_magnitude.size(); ++b) {
      out.by_magnitude[b].stars += part.by_magnitude[b].stars;
      out.by_magnitude[b].found += part.by_magnitude[b].found;
    }
    for (std::size_t b = 0; b < out.by_snr.size() && b < part.by_snr.size(); ++b) {
      out.by_snr[b].completeness.stars += part.by_snr[b].completeness.stars;
      out.by_snr[b].completeness.found += part.by_snr[b].completeness.found;
      by_snr[b].add(part.by_snr[b].centroid);
    }
    snr20.add(part.centroid_snr_ge_20);
    saturated.add(part.centroid_saturated);
    crowded.add(part.centroid_crowded_or_blended);
    for (std::size_t b = 0; b < part.s_curve_x.size() && b < phase_x.size(); ++b) addPhaseBin(part.s_curve_x[b], phase_x[b]);
    for (std::size_t b = 0; b < part.s_curve_y.size() && b < phase_y.size(); ++b) addPhaseBin(part.s_curve_y[b], phase_y[b]);
  }
  for (std::size_t b = 0; b < out.by_snr.size(); ++b) out.by_snr[b].centroid = by_snr[b].accuracy();
  out.centroid_snr_ge_20 = snr20.accuracy();
  out.centroid_saturated = saturated.accuracy();
  out.centroid_crowded_or_blended = crowded.accuracy();
  out.s_curve_x = phaseCurve(phase_x, true);
  out.s_curve_y = phaseCurve(phase_y, false);
  setSCurveMaximum(out);
  return out;
}

std::string toText(const DetectionEvaluation& e) {
  std::string text = format(
      "frames %d, truth stars on detector %d (+%d unresolved companions of brighter stars), detected %d, "
      "false detections %d (%.3f/frame)\n",
      e.frames, e.truth_stars, e.unresolved_companions, e.detected, e.false_detections, e.falseDetectionsPerFrame());
  text += format("rejected as no star: %d spikes of one or two pixels, %d sharp tracks (%.2f and %.2f per frame)\n",
                 e.rejected_spikes, e.rejected_tracks, e.frames ? double(e.rejected_spikes) / e.frames : 0.0,
                 e.frames ? double(e.rejected_tracks) / e.frames : 0.0);
  text += format("completeness for SNR >= 10: %.4f (%d stars)\n", e.completenessSnrGe10(), e.stars_snr_ge_10);
  text += "  SNR bin     stars  found  complete  centroid-n  rms/axis px  CRLB px  rms/CRLB\n";
  for (const auto& [bin, c] : e.by_snr) {
    text += format("  %-10s %6d %6d  %8.4f  %10d  %11.4f  %7.4f  %8.3f\n", bin.bin.c_str(), bin.stars, bin.found,
                   bin.completeness(), c.stars, c.rms_per_axis_px, c.crlb_per_axis_px, c.rmsOverCrlb());
  }
  text += "  magnitude  stars  found  complete\n";
  for (const auto& bin : e.by_magnitude) {
    text += format("  %-9s %6d %6d  %8.4f\n", bin.bin.c_str(), bin.stars, bin.found, bin.completeness());
  }
  const auto& c = e.centroid_snr_ge_20;
  text += format(
      "centroid, SNR >= 20, isolated, unsaturated: %d stars, rms/axis %.4f px (radial %.4f), bias (%.5f, %.5f) px, "
      "CRLB/axis %.4f px\n",
      c.stars, c.rms_per_axis_px, c.rms_per_axis_px * std::sqrt(2.0), c.bias_x_px, c.bias_y_px, c.crlb_per_axis_px);
  text += format("centroid, saturated: %d stars, rms/axis %.4f px; crowded/blended: %d stars, rms/axis %.4f px\n",
                 e.centroid_saturated.stars, e.centroid_saturated.rms_per_axis_px, e.centroid_crowded_or_blended.stars,
                 e.centroid_crowded_or_blended.rms_per_axis_px);
  text += format("S-curve (mean error vs sub-pixel phase, 10 bins per axis): max |mean| %.5f px +- %.5f\n",
                 e.s_curve_max_abs_px, e.s_curve_max_abs_standard_error_px);
  return text;
}

}  // namespace starcal
