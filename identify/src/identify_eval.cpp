#include "starcal/identify_eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "starcal/identify.hpp"

namespace starcal {
namespace {

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const std::size_t index = std::min(values.size() - 1, static_cast<std::size_t>(p * (values.size() - 1) + 0.5));
  return values[index];
}

}  // namespace

void perturbSpots(SpotList& spots, const SpotPerturbation& perturbation, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  if (perturbation.drop_fraction > 0.0) {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::erase_if(spots.spots, [&](const Spot&) { return unit(rng) < perturbation.drop_fraction; });
  }
  std::uniform_real_distribution<double> x(0.0, spots.width_px - 1.0), y(0.0, spots.height_px - 1.0);
  const std::size_t real_spots = spots.spots.size();
  for (int k = 0; k < perturbation.false_spots; ++k) {
    Spot fake;
    fake.x_px = x(rng);
    fake.y_px = y(rng);
    fake.flux = real_spots == 0 ? 1000.0 : spots.spots[std::min<std::size_t>(real_spots - 1, 3 + k)].flux;
    spots.spots.push_back(fake);
  }
  std::stable_sort(spots.spots.begin(), spots.spots.end(), [](const Spot& a, const Spot& b) { return a.flux > b.flux; });
  if (perturbation.mirror) {
    for (auto& spot : spots.spots) spot.x_px = spots.width_px - 1.0 - spot.x_px;
  }
}

namespace {

// Wrong matches of a solved frame: catalog stars not within radius_px of the spot in the truth,
// each said as "HR 1234 at (x, y) px, true (x, y) px" (or "not on the frame").
// A frame identified in the parity opposite to its truth's is the truth mirrored left-right
// (SpotPerturbation::mirror): its spots are compared with the truth mirrored so.
std::vector<std::string> wrongMatches(const FrameIdentification& frame, double radius_px) {
  std::vector<std::string> wrong;
  const auto& id = frame.identification;
  const bool mirrored = id.camera_estimate.parity != frame.truth.true_camera.parity;
  const double width = frame.truth.true_camera.width_px;
  for (const auto& m : id.matches) {
    const auto& stars = frame.truth.stars;
    const auto it = std::find_if(stars.begin(), stars.end(), [&](const TruthStar& s) { return s.catalog_id == m.catalog_id; });
    const double truth_x = it == stars.end() ? 0.0 : mirrored ? width - 1.0 - it->x_px : it->x_px;
    if (it != stars.end() && std::hypot(truth_x - m.x_px, it->y_px - m.y_px) <= radius_px) continue;
    char text[160];
    if (it == stars.end()) {
      std::snprintf(text, sizeof text, "%s at (%.1f, %.1f) px, not on the frame", toString(m.catalog_id).c_str(), m.x_px, m.y_px);
    } else {
      std::snprintf(text, sizeof text, "%s at (%.1f, %.1f) px, true (%.1f, %.1f) px", toString(m.catalog_id).c_str(), m.x_px, m.y_px, truth_x,
                    it->y_px);
    }
    wrong.push_back(text);
  }
  return wrong;
}

std::vector<double> absolute(std::vector<double> values) {
  for (double& v : values) v = std::abs(v);
  return values;
}

}  // namespace

bool IdentificationOutcome::countsAsSolved() const {
  return allRight() && matches >= (tracked ? kFewestTrackedMatches : 5);
}

IdentificationOutcome identificationOutcome(const FrameIdentification& frame, double radius_px) {
  const auto& truth = frame.truth;
  const auto& id = frame.identification;
  IdentificationOutcome outcome;
  outcome.time_ms = id.time_ms;
  outcome.solved = id.solved;
  outcome.tracked = id.mode == "tracking";
  if (!id.solved) {
    outcome.failure = id.reason;
    return outcome;
  }
  const std::vector<std::string> wrong = wrongMatches(frame, radius_px);
  outcome.matches = static_cast<int>(id.matches.size());
  outcome.wrong_matches = static_cast<int>(wrong.size());
  if (!wrong.empty()) {
    outcome.failure = "wrong matches: " + std::to_string(wrong.size()) + " of " + std::to_string(id.matches.size());
    for (const auto& match : wrong) outcome.failure += "; " + match;
    return outcome;
  }
  outcome.boresight_error_arcsec = boresightSeparationDeg(id.attitude, truth.attitude) * 3600.0;
  outcome.roll_error_arcsec = std::abs(rollDifferenceDeg(id.attitude, truth.attitude)) * 3600.0;
  // focal_scale is relative to the camera the identifier was told, which an evaluation may
  // make deliberately wrong.
  const double told_focal_mm = id.nominal_camera ? id.nominal_camera->focal_mm : truth.nominal_camera.focal_mm;
  outcome.focal_scale_error = id.focal_scale - truth.true_camera.focal_mm / told_focal_mm;
  return outcome;
}

IdentifyEvaluation evaluateOutcomes(const std::vector<IdentificationOutcome>& outcomes) {
  constexpr std::size_t kListedFailures = 50;
  IdentifyEvaluation result;
  result.frames = static_cast<int>(outcomes.size());
  std::vector<double> times, boresight_arcsec, roll_arcsec, matches, focal_scale_error;
  for (std::size_t f = 0; f < outcomes.size(); ++f) {
    const IdentificationOutcome& outcome = outcomes[f];
    times.push_back(outcome.time_ms);
    if (!outcome.solved) {
      ++result.failed;
    } else {
      result.wrong_matches += outcome.wrong_matches;
      result.matches_total += outcome.matches;
      result.frames_with_wrong += outcome.wrong_matches > 0;
    }
    if (!outcome.allRight()) {
      if (result.failures.size() < kListedFailures) result.failures.push_back({static_cast<int>(f), outcome.failure});
      continue;
    }
    if (outcome.countsAsSolved()) ++result.solved;
    matches.push_back(static_cast<double>(outcome.matches));
    boresight_arcsec.push_back(outcome.boresight_error_arcsec);
    roll_arcsec.push_back(outcome.roll_error_arcsec);
    focal_scale_error.push_back(outcome.focal_scale_error);
  }
  result.matches_per_solved_frame_median = percentile(matches, 0.5);
  result.boresight_error_arcsec_median = percentile(boresight_arcsec, 0.5);
  result.boresight_error_arcsec_p95 = percentile(boresight_arcsec, 0.95);
  result.roll_error_arcsec_median = percentile(roll_arcsec, 0.5);
  result.roll_error_arcsec_p95 = percentile(roll_arcsec, 0.95);
  result.focal_scale_error_median_abs = percentile(absolute(focal_scale_error), 0.5);
  result.time_ms_median = percentile(times, 0.5);
  result.time_ms_p99 = percentile(times, 0.99);
  result.time_ms_max = percentile(times, 1.0);
  return result;
}

IdentifyEvaluation evaluateIdentification(const std::vector<FrameIdentification>& frames, double radius_px) {
  std::vector<IdentificationOutcome> outcomes;
  outcomes.reserve(frames.size());
  for (const auto& frame : frames) outcomes.push_back(identificationOutcome(frame, radius_px));
  return evaluateOutcomes(outcomes);
}

nlohmann::json toJson(const IdentifyEvaluation& e, bool with_times) {
  nlohmann::json failures = nlohmann::json::array();
  for (const auto& failure : e.failures) failures.push_back({{"frame", failure.frame}, {"reason", failure.reason}});
  nlohmann::json j{{"frames", e.frames},
                   {"solved_correct_ge_5_matches", e.solved},
                   {"solved_rate", e.solvedRate()},
                   {"frames_with_any_wrong_match", e.frames_with_wrong},
                   {"wrong_rate", e.wrongRate()},
                   {"failed", e.failed},
                   {"wrong_matches", e.wrong_matches},
                   {"matches_total", e.matches_total},
                   {"matches_per_solved_frame_median", e.matches_per_solved_frame_median},
                   {"boresight_error_arcsec_median", e.boresight_error_arcsec_median},
                   {"boresight_error_arcsec_p95", e.boresight_error_arcsec_p95},
                   {"roll_error_arcsec_median", e.roll_error_arcsec_median},
                   {"roll_error_arcsec_p95", e.roll_error_arcsec_p95},
                   {"focal_scale_error_median_abs", e.focal_scale_error_median_abs},
                   {"failures_first_50", failures}};
  if (with_times) {
    j["time_ms_median"] = e.time_ms_median;
    j["time_ms_p99"] = e.time_ms_p99;
    j["time_ms_max"] = e.time_ms_max;
  }
  return j;
}

std::string toText(const IdentifyEvaluation& e) {
  char text[512];
  std::snprintf(text, sizeof text,
                "frames %d: solved (>= 5 matches, >= 3 tracking; all correct) %d (%.2f %%), any wrong match %d (%.2f %%), failed %d\n"
                "matches per solved frame: median %.0f; boresight error median %.1f\" (p95 %.1f\"), roll error median "
                "%.1f\" (p95 %.1f\")\n"
                "identification time per frame: median %.3f ms, p99 %.3f ms, max %.3f ms\n",
                e.frames, e.solved, 100.0 * e.solvedRate(), e.frames_with_wrong, 100.0 * e.wrongRate(), e.failed,
                e.matches_per_solved_frame_median, e.boresight_error_arcsec_median, e.boresight_error_arcsec_p95,
                e.roll_error_arcsec_median, e.roll_error_arcsec_p95, e.time_ms_median, e.time_ms_p99, e.time_ms_max);
  return text;
}

}  // namespace starcal
