#include "starcal/identify_eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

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

IdentifyEvaluation evaluateIdentification(const std::vector<FrameIdentification>& frames, double radius_px) {
  IdentifyEvaluation result;
  result.frames = static_cast<int>(frames.size());
  std::vector<double> times, boresight_arcsec, roll_arcsec, matches, focal_scale_error;
  int failed = 0, solved_any = 0, wrong_matches = 0, total_matches = 0;
  nlohmann::json failures = nlohmann::json::array();
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const auto& truth = frames[f].truth;
    const auto& id = frames[f].identification;
    times.push_back(id.time_ms);
    if (!id.solved) {
      ++failed;
      if (failures.size() < 50) failures.push_back({{"frame", f}, {"reason", id.reason}});
      continue;
    }
    ++solved_any;
    int wrong = 0;
    for (const auto& m : id.matches) {
      const auto it = std::find_if(truth.stars.begin(), truth.stars.end(),
                                   [&](const TruthStar& s) { return s.catalog_id == m.catalog_id; });
      if (it == truth.stars.end() || std::hypot(it->x_px - m.x_px, it->y_px - m.y_px) > radius_px) ++wrong;
    }
    wrong_matches += wrong;
    total_matches += static_cast<int>(id.matches.size());
    if (wrong > 0) {
      ++result.frames_with_wrong;
      if (failures.size() < 50) failures.push_back({{"frame", f}, {"reason", "wrong matches: " + std::to_string(wrong)}});
      continue;
    }
    if (id.matches.size() >= 5) ++result.solved;
    matches.push_back(static_cast<double>(id.matches.size()));
    boresight_arcsec.push_back(boresightSeparationDeg(id.attitude, truth.attitude) * 3600.0);
    roll_arcsec.push_back(std::abs(rollDifferenceDeg(id.attitude, truth.attitude)) * 3600.0);
    focal_scale_error.push_back(id.focal_scale - truth.true_camera.focal_mm / truth.nominal_camera.focal_mm);
  }
  auto& r = result.report;
  r["frames"] = result.frames;
  r["solved_correct_ge_5_matches"] = result.solved;
  r["solved_rate"] = result.frames ? double(result.solved) / result.frames : 0.0;
  r["frames_with_any_wrong_match"] = result.frames_with_wrong;
  r["wrong_rate"] = result.frames ? double(result.frames_with_wrong) / result.frames : 0.0;
  r["failed"] = failed;
  r["wrong_matches"] = wrong_matches;
  r["matches_total"] = total_matches;
  r["matches_per_solved_frame_median"] = percentile(matches, 0.5);
  r["boresight_error_arcsec_median"] = percentile(boresight_arcsec, 0.5);
  r["boresight_error_arcsec_p95"] = percentile(boresight_arcsec, 0.95);
  r["roll_error_arcsec_median"] = percentile(roll_arcsec, 0.5);
  r["roll_error_arcsec_p95"] = percentile(roll_arcsec, 0.95);
  r["focal_scale_error_median_abs"] = percentile([&] {
    std::vector<double> a;
    for (double e : focal_scale_error) a.push_back(std::abs(e));
    return a;
  }(), 0.5);
  r["time_ms_median"] = percentile(times, 0.5);
  r["time_ms_p99"] = percentile(times, 0.99);
  r["time_ms_max"] = percentile(times, 1.0);
  r["failures_first_50"] = failures;
  char line[512];
  std::snprintf(line, sizeof line,
                "frames %d: solved (>= 5 matches, all correct) %d (%.2f %%), any wrong match %d (%.2f %%), failed %d\n"
                "matches per solved frame: median %.0f; boresight error median %.1f\" (p95 %.1f\"), roll error median "
                "%.1f\" (p95 %.1f\")\n"
                "identification time per frame: median %.3f ms, p99 %.3f ms, max %.3f ms\n",
                result.frames, result.solved, 100.0 * r["solved_rate"].get<double>(), result.frames_with_wrong,
                100.0 * r["wrong_rate"].get<double>(), failed, r["matches_per_solved_frame_median"].get<double>(),
                r["boresight_error_arcsec_median"].get<double>(), r["boresight_error_arcsec_p95"].get<double>(),
                r["roll_error_arcsec_median"].get<double>(), r["roll_error_arcsec_p95"].get<double>(),
                r["time_ms_median"].get<double>(), r["time_ms_p99"].get<double>(), r["time_ms_max"].get<double>());
  result.text = line;
  return result;
}

}  // namespace starcal
