#include "starcal/detect_eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

namespace starcal {
namespace {

constexpr double kPiValue = 3.14159265358979323846;

double effectiveBackground(const FrameTruth& truth) {
  return truth.background_e_per_px + truth.read_noise_e * truth.read_noise_e +
         truth.gain_e_per_adu * truth.gain_e_per_adu / 12.0;
}

double truthSnr(const FrameTruth& truth, const TruthStar& star) {
  const double aperture = 4.0 * kPiValue * truth.psf_sigma_px * truth.psf_sigma_px;
  return star.electrons / std::sqrt(star.electrons + aperture * effectiveBackground(truth));
}

struct Bin {
  double low, high;
  std::string label;
};

const std::vector<Bin>& magnitudeBins() {
  static const std::vector<Bin> bins = {{-5, 3, "< 3"},     {3, 4, "3-4"},     {4, 5, "4-5"},   {5, 5.5, "5-5.5"},
                                        {5.5, 6, "5.5-6"}, {6, 6.5, "6-6.5"}, {6.5, 7, "6.5-7"}, {7, 99, ">= 7"}};
  return bins;
}

const std::vector<Bin>& snrBins() {
  static const std::vector<Bin> bins = {{0, 5, "< 5"},       {5, 10, "5-10"},     {10, 20, "10-20"},
                                        {20, 30, "20-30"},   {30, 50, "30-50"},   {50, 100, "50-100"},
                                        {100, 300, "100-300"}, {300, 1e9, ">= 300"}};
  return bins;
}

int binOf(const std::vector<Bin>& bins, double value) {
  for (std::size_t i = 0; i < bins.size(); ++i) {
    if (value >= bins[i].low && value < bins[i].high) return static_cast<int>(i);
  }
  return -1;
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
  double crlbPerAxis() const { return n ? std::sqrt(sum_crlb / n) : 0.0; }
};

}  // namespace

double centroidCrlbVariance(double sigma_px, double electrons, double background_e_per_px) {
  const double sa2 = sigma_px * sigma_px + 1.0 / 12.0;
  return sa2 / electrons * (16.0 / 9.0 + 8.0 * kPiValue * sa2 * background_e_per_px / electrons);
}

DetectionEvaluation evaluateDetection(const std::vector<FrameDetection>& frames, double match_radius_px) {
  DetectionEvaluation result;
  result.frames = static_cast<int>(frames.size());
  result.match_radius_px = match_radius_px;
  const auto& mag_bins = magnitudeBins();
  const auto& snr_bins = snrBins();
  std::vector<int> mag_total(mag_bins.size()), mag_found(mag_bins.size());
  std::vector<int> snr_total(snr_bins.size()), snr_found(snr_bins.size());
  std::vector<MatchedStar> matched;
  nlohmann::json missed = nlohmann::json::array(), false_spots = nlohmann::json::array();
  int frame_index = -1;
  int bright_total = 0, bright_found = 0;  // SNR >= 10

  for (const auto& frame : frames) {
    ++frame_index;
    const auto& stars = frame.truth.stars;
    const auto& spots = frame.spots.spots;
    struct Candidate {
      double distance;
      int star, spot;
    };
    // Catalogue doubles closer than two PSF sigmas make one spot; only the brighter can be found.
    std::vector<bool> companion(stars.size(), false);
    for (int i = 0; i < static_cast<int>(stars.size()); ++i) {
      for (int k = 0; k < static_cast<int>(stars.size()); ++k) {
        const double d = std::hypot(stars[k].x_px - stars[i].x_px, stars[k].y_px - stars[i].y_px);
        if (k != i && d < 2.0 * frame.truth.psf_sigma_px &&
            (stars[k].electrons > stars[i].electrons || (stars[k].electrons == stars[i].electrons && k < i))) {
          companion[i] = true;
        }
      }
    }
    std::vector<Candidate> candidates;
    for (int i = 0; i < static_cast<int>(stars.size()); ++i) {
      if (companion[i]) continue;
      for (int j = 0; j < static_cast<int>(spots.size()); ++j) {
        const double d = std::hypot(spots[j].x_px - stars[i].x_px, spots[j].y_px - stars[i].y_px);
        if (d <= match_radius_px) candidates.push_back({d, i, j});
      }
    }
    std::sort(candidates.begin(), candidates.end(), [](auto& a, auto& b) { return a.distance < b.distance; });
    std::vector<int> spot_of_star(stars.size(), -1), star_of_spot(spots.size(), -1);
    for (const auto& c : candidates) {
      if (spot_of_star[c.star] >= 0 || star_of_spot[c.spot] >= 0) continue;
      spot_of_star[c.star] = c.spot;
      star_of_spot[c.spot] = c.star;
    }
    for (int j = 0; j < static_cast<int>(spots.size()); ++j) {
      if (star_of_spot[j] >= 0) continue;
      ++result.false_detections;
      if (false_spots.size() < 100) {
        false_spots.push_back({{"frame", frame_index}, {"x_px", spots[j].x_px}, {"y_px", spots[j].y_px},
                               {"snr", spots[j].snr}, {"npix", spots[j].npix}, {"blended", spots[j].blended}});
      }
    }
    const double background = effectiveBackground(frame.truth);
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
      if (int b = binOf(mag_bins, star.mag); b >= 0) {
        ++mag_total[b];
        mag_found[b] += found;
      }
      if (int b = binOf(snr_bins, snr); b >= 0) {
        ++snr_total[b];
        snr_found[b] += found;
      }
      if (snr >= 10) {
        ++bright_total;
        bright_found += found;
      }
      if (!found) {
        if (snr >= 10 && missed.size() < 100) {
          missed.push_back({{"frame", frame_index}, {"catalog_id", star.catalog_id}, {"mag", star.mag},
                            {"x_px", star.x_px}, {"y_px", star.y_px}, {"snr", snr}});
        }
        continue;
      }
      const Spot& spot = spots[spot_of_star[i]];
      MatchedStar m;
      m.dx = spot.x_px - star.x_px;
      m.dy = spot.y_px - star.y_px;
      m.snr = snr;
      m.crlb_variance = centroidCrlbVariance(frame.truth.psf_sigma_px, star.electrons, background);
      m.phase_x = star.x_px - std::floor(star.x_px + 0.5);
      m.phase_y = star.y_px - std::floor(star.y_px + 0.5);
      m.saturated = spot.saturated;
      m.blended = spot.blended;
      // Another star close enough to add more than 1 % of light under this one's PSF.
      for (int k = 0; k < static_cast<int>(stars.size()); ++k) {
        if (k == i) continue;
        const double d = std::hypot(stars[k].x_px - star.x_px, stars[k].y_px - star.y_px);
        if (d < 6.0 * frame.truth.psf_sigma_px && stars[k].electrons * std::exp(-d * d / 4.0) > 0.01 * star.electrons) {
          m.crowded = true;
        }
      }
      matched.push_back(m);
      result.records.push_back({star.x_px, star.y_px, m.dx, m.dy, snr, star.mag, std::sqrt(m.crlb_variance),
                                m.saturated, m.blended, m.crowded});
    }
  }

  // Centroid accuracy: isolated, unsaturated stars (saturated and crowded ones reported apart).
  Accumulator clean_snr20, saturated, crowded;
  std::vector<Accumulator> by_snr(snr_bins.size());
  constexpr int kPhaseBins = 10;
  std::vector<Accumulator> phase_x(kPhaseBins), phase_y(kPhaseBins);
  for (const auto& m : matched) {
    if (m.saturated) {
      saturated.add(m);
      continue;
    }
    if (m.crowded || m.blended) {
      crowded.add(m);
      continue;
    }
    if (int b = binOf(snr_bins, m.snr); b >= 0) by_snr[b].add(m);
    if (m.snr < 20) continue;
    clean_snr20.add(m);
    const int bx = std::clamp(static_cast<int>((m.phase_x + 0.5) * kPhaseBins), 0, kPhaseBins - 1);
    const int by = std::clamp(static_cast<int>((m.phase_y + 0.5) * kPhaseBins), 0, kPhaseBins - 1);
    MatchedStar only_x = m, only_y = m;
    only_x.dy = 0;
    only_y.dx = 0;
    phase_x[bx].add(only_x);
    phase_y[by].add(only_y);
  }

  nlohmann::json report;
  report["frames"] = result.frames;
  report["match_radius_px"] = match_radius_px;
  report["truth_stars_on_detector"] = result.truth_stars;
  report["detected"] = result.detected;
  report["unresolved_companions_excluded"] = result.unresolved_companions;
  report["false_detections"] = result.false_detections;
  report["false_detections_per_frame"] = result.frames ? double(result.false_detections) / result.frames : 0.0;
  report["completeness_snr_ge_10"] = bright_total ? double(bright_found) / bright_total : 0.0;
  report["stars_snr_ge_10"] = bright_total;
  for (std::size_t b = 0; b < mag_bins.size(); ++b) {
    report["completeness_by_magnitude"].push_back(
        {{"bin", mag_bins[b].label}, {"stars", mag_total[b]}, {"found", mag_found[b]},
         {"completeness", mag_total[b] ? double(mag_found[b]) / mag_total[b] : 0.0}});
  }
  for (std::size_t b = 0; b < snr_bins.size(); ++b) {
    const auto& acc = by_snr[b];
    report["by_snr"].push_back({{"bin", snr_bins[b].label},
                                {"stars", snr_total[b]},
                                {"found", snr_found[b]},
                                {"completeness", snr_total[b] ? double(snr_found[b]) / snr_total[b] : 0.0},
                                {"centroid_stars", acc.n},
                                {"rms_per_axis_px", acc.rmsPerAxis()},
                                {"crlb_per_axis_px", acc.crlbPerAxis()},
                                {"rms_over_crlb", acc.n ? acc.rmsPerAxis() / acc.crlbPerAxis() : 0.0}});
  }
  const auto summary = [](const Accumulator& a) {
    return nlohmann::json{{"stars", a.n},
                          {"bias_x_px", a.n ? a.sum_dx / a.n : 0.0},
                          {"bias_y_px", a.n ? a.sum_dy / a.n : 0.0},
                          {"rms_per_axis_px", a.rmsPerAxis()},
                          {"rms_radial_px", a.rmsPerAxis() * std::sqrt(2.0)},
                          {"crlb_per_axis_px", a.crlbPerAxis()}};
  };
  report["centroid_snr_ge_20"] = summary(clean_snr20);
  report["centroid_saturated"] = summary(saturated);
  report["centroid_crowded_or_blended"] = summary(crowded);
  double worst_phase = 0.0, worst_phase_error = 0.0;
  for (int axis = 0; axis < 2; ++axis) {
    const auto& bins = axis == 0 ? phase_x : phase_y;
    for (int b = 0; b < kPhaseBins; ++b) {
      const auto& a = bins[b];
      const double mean = a.n ? (axis == 0 ? a.sum_dx : a.sum_dy) / a.n : 0.0;
      const double error = a.n > 1 ? std::sqrt(a.sum_sq / a.n) / std::sqrt(double(a.n)) : 0.0;
      report[axis == 0 ? "s_curve_x" : "s_curve_y"].push_back(
          {{"phase_from", -0.5 + 0.1 * b}, {"stars", a.n}, {"mean_error_px", mean}, {"standard_error_px", error}});
      if (std::abs(mean) > worst_phase) {
        worst_phase = std::abs(mean);
        worst_phase_error = error;
      }
    }
  }
  report["missed_snr_ge_10_first_100"] = missed;
  report["false_detections_first_100"] = false_spots;
  report["s_curve_max_abs_px"] = worst_phase;
  report["s_curve_max_abs_standard_error_px"] = worst_phase_error;
  result.report = report;

  char line[256];
  std::string text;
  std::snprintf(line, sizeof line,
                "frames %d, truth stars on detector %d (+%d unresolved companions of brighter stars), detected %d, "
                "false detections %d (%.3f/frame)\n",
                result.frames, result.truth_stars, result.unresolved_companions, result.detected, result.false_detections,
                report["false_detections_per_frame"].get<double>());
  text += line;
  std::snprintf(line, sizeof line, "completeness for SNR >= 10: %.4f (%d stars)\n",
                report["completeness_snr_ge_10"].get<double>(), bright_total);
  text += line;
  text += "  SNR bin     stars  found  complete  centroid-n  rms/axis px  CRLB px  rms/CRLB\n";
  for (const auto& row : report["by_snr"]) {
    std::snprintf(line, sizeof line, "  %-10s %6d %6d  %8.4f  %10d  %11.4f  %7.4f  %8.3f\n",
                  row["bin"].get<std::string>().c_str(), row["stars"].get<int>(), row["found"].get<int>(),
                  row["completeness"].get<double>(), row["centroid_stars"].get<int>(), row["rms_per_axis_px"].get<double>(),
                  row["crlb_per_axis_px"].get<double>(), row["rms_over_crlb"].get<double>());
    text += line;
  }
  text += "  magnitude  stars  found  complete\n";
  for (const auto& row : report["completeness_by_magnitude"]) {
    std::snprintf(line, sizeof line, "  %-9s %6d %6d  %8.4f\n", row["bin"].get<std::string>().c_str(),
                  row["stars"].get<int>(), row["found"].get<int>(), row["completeness"].get<double>());
    text += line;
  }
  const auto& c = report["centroid_snr_ge_20"];
  std::snprintf(line, sizeof line,
                "centroid, SNR >= 20, isolated, unsaturated: %d stars, rms/axis %.4f px (radial %.4f), bias (%.5f, %.5f) px, "
                "CRLB/axis %.4f px\n",
                c["stars"].get<int>(), c["rms_per_axis_px"].get<double>(), c["rms_radial_px"].get<double>(),
                c["bias_x_px"].get<double>(), c["bias_y_px"].get<double>(), c["crlb_per_axis_px"].get<double>());
  text += line;
  const auto& s = report["centroid_saturated"];
  std::snprintf(line, sizeof line, "centroid, saturated: %d stars, rms/axis %.4f px; crowded/blended: %d stars, rms/axis %.4f px\n",
                s["stars"].get<int>(), s["rms_per_axis_px"].get<double>(),
                report["centroid_crowded_or_blended"]["stars"].get<int>(),
                report["centroid_crowded_or_blended"]["rms_per_axis_px"].get<double>());
  text += line;
  std::snprintf(line, sizeof line, "S-curve (mean error vs sub-pixel phase, 10 bins per axis): max |mean| %.5f px +- %.5f\n",
                worst_phase, worst_phase_error);
  text += line;
  result.text = text;
  return result;
}

}  // namespace starcal
