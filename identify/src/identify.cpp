// The search for a frame's identity: image patterns of the brightest spots looked up in the
// pattern databases, each hypothesis handed to verification (verify.hpp), the budget, and what a
// frame that failed is told.
#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "starcal/identify.hpp"

#include "pattern_search.hpp"
#include "verify.hpp"

namespace starcal {
namespace {

using verification::angleBetween;
using verification::Frame;
using verification::SpotGrid;
using verification::Verified;
using pattern_search::Parity;
using pattern_search::SearchBudget;
using pattern_search::SearchSpending;

// "(assumed field 10.2 x 10.2 deg, focal length within +-10 % of nominal; ...)", for failures.
std::string assumptions(const CameraModel& nominal, const IdentifyOptions& options, const PatternDatabase& database) {
  const FieldOfView fov = fieldOfView(nominal);
  char text[256];
  std::snprintf(text, sizeof text,
                "assumed field %.1f x %.1f deg from focal length %.4g mm and pitch %.4g mm, within +-%.0f %%; "
                "%d catalog pattern stars to V %.1f",
                fov.width_deg, fov.height_deg, nominal.focal_mm, nominal.pitch_mm, 100.0 * options.max_focal_scale_error,
                database.patternStarCount(), database.options().max_magnitude);
  return text;
}

}  // namespace

namespace verification {

namespace {

// In a dense frame (a cluster, the Milky Way through a telescope: hundreds of point-like spots)
// the brightest spots may all lie in one clump, and patterns of them alone may all be the
// cluster's, or its halo's, or a nebula's knots. There each of kDenseFrameCells x
// kDenseFrameCells cells of the frame gives at most a quarter of the pattern spots, brightest
// first, so that at least four cells take part; cells with fewer spots leave their share to the
// next brightest anywhere.
std::vector<int> spreadOverTheFrame(const SpotList& spots, const std::vector<int>& eligible, int wanted) {
  const int per_cell = (wanted + 3) / 4;
  std::array<int, kDenseFrameCells * kDenseFrameCells> taken{};
  std::vector<int> chosen, passed_over;
  for (int index : eligible) {
    if (static_cast<int>(chosen.size()) >= wanted) break;
    const Spot& s = spots.spots[index];
    const int cx = std::clamp(static_cast<int>((s.x_px + 0.5) / spots.width_px * kDenseFrameCells), 0, kDenseFrameCells - 1);
    const int cy = std::clamp(static_cast<int>((s.y_px + 0.5) / spots.height_px * kDenseFrameCells), 0, kDenseFrameCells - 1);
    int& in_cell = taken[static_cast<std::size_t>(cy * kDenseFrameCells + cx)];
    if (in_cell < per_cell) {
      ++in_cell;
      chosen.push_back(index);
    } else {
      passed_over.push_back(index);
    }
  }
  // Too few cells hold spots to fill the share: the brightest passed over make up the rest.
  for (std::size_t k = 0; k < passed_over.size() && static_cast<int>(chosen.size()) < wanted; ++k) chosen.push_back(passed_over[k]);
  std::sort(chosen.begin(), chosen.end());  // brightest first, as patterns are formed
  return chosen;
}

}  // namespace

// The spots patterns are formed from: the brightest point-like ones (a fisheye's near its principal
// point, max_pattern_spot_angle_deg). Spots on a textured
// background (trees, roofs, lit cloud) and spots spread far wider than the frame's compact
// population (flux over peak more than 3x its 20th percentile among the 100 brightest clean
// spots with SNR >= 20: stars are the most compact things in a sky frame, glints, foliage and
// nebulosity are not; the SNR floor keeps noise-sharpened faint spots out of the statistic) are
// left to verification.
std::vector<int> patternSpots(const SpotList& spots, const CameraModel& nominal, const IdentifyOptions& options) {
  const double min_cosine = std::cos(options.max_pattern_spot_angle_deg * kDegToRad);
  const bool everywhere = options.max_pattern_spot_angle_deg >= 180.0;
  std::vector<double> spread;
  for (std::size_t i = 0; i < spots.spots.size() && spread.size() < 100; ++i) {
    const Spot& s = spots.spots[i];
    if (!s.saturated && !s.cluttered && s.peak > 0.0 && s.snr >= 20.0) spread.push_back(s.flux / s.peak);
  }
  double typical = 0.0;
  if (spread.size() >= 8) {
    std::nth_element(spread.begin(), spread.begin() + spread.size() / 5, spread.end());
    typical = spread[spread.size() / 5];
  }
  std::vector<int> eligible;
  const int dense = kDenseFramePatternSpotFactor * options.brightest_spots;
  for (int i = 0; i < static_cast<int>(spots.spots.size()); ++i) {
    const Spot& s = spots.spots[i];
    const bool extended = typical > 0.0 && !s.saturated && s.peak > 0.0 && s.flux / s.peak > 3.0 * typical;
    const bool near_enough = everywhere || bearingFromPixel(nominal, {s.x_px, s.y_px}).z() >= min_cosine;
    if (!s.cluttered && !extended && near_enough) eligible.push_back(i);
  }
  if (static_cast<int>(eligible.size()) <= dense) {
    eligible.resize(std::min<std::size_t>(eligible.size(), static_cast<std::size_t>(options.brightest_spots)));
    return eligible;
  }
  return spreadOverTheFrame(spots, eligible, options.brightest_spots);
}

void recordFrame(Identification& id, const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                 std::chrono::steady_clock::time_point start) {
  id.image = spots.image;
  id.nominal_camera = nominal;
  id.star_catalog = catalog.description();
  id.epoch_year = catalog.epochYear();
  id.width_px = spots.width_px;
  id.height_px = spots.height_px;
  id.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

void recordSolution(Identification& id, const Verified& verified, const Frame& frame) {
  const CameraModel& camera = verified.model.camera;
  id.solved = true;
  id.attitude = attitudeFromCameraFromInertial(verified.model.rotation);
  id.camera_estimate = camera;
  id.focal_scale = camera.focal_mm / frame.nominal.focal_mm;
  id.residual_rms_px = verified.rms_px;
  id.principal_point_fitted = verified.principal_point_fitted;
  id.predicted_stars = verified.predicted;
  id.false_match_probability = verified.false_match_probability;
  const Eigen::Vector2d centre(0.5 * (camera.width_px - 1), 0.5 * (camera.height_px - 1));
  const Eigen::Matrix3d inertial_from_camera = verified.model.rotation.transpose();
  raDecFromUnitVector(inertial_from_camera * bearingFromPixel(camera, centre), id.centre_ra_deg, id.centre_dec_deg);
  const Eigen::Vector2d half_px(0.5, 0.0);
  id.pixel_scale_arcsec =
      angleBetween(bearingFromPixel(camera, centre - half_px), bearingFromPixel(camera, centre + half_px)) * kRadToArcsec;
  for (const auto& pair : verified.pairs) {
    const Spot& spot = frame.spots.spots[pair.spot];
    id.matches.push_back({pair.spot, frame.catalog.stars()[pair.catalog_index].id, spot.x_px, spot.y_px});
  }
  std::sort(id.matches.begin(), id.matches.end(), [](auto& x, auto& y) { return x.spot < y.spot; });
}

}  // namespace verification


namespace {

using verification::patternSpots;
using verification::recordFrame;
using verification::recordSolution;

// Why a frame was not identified, as a kind: some reasons hold for every pattern database.
using Failure = IdentifyFailure;

struct Attempt {
  Identification id;
  Failure failure = Failure::kNone;
};

// A frame that no database can identify, said before any pattern is tried.
std::optional<Attempt> refusedUpFront(const SpotList& spots, int usable, const Frame& frame, const PatternDatabase& database) {
  Attempt attempt;
  if (usable < 4) {
    attempt.id.reason = "too few spots (" + std::to_string(spots.spots.size()) + ", " + std::to_string(usable) +
                        " point-like on clean sky) to form a 4-star pattern";
    attempt.failure = Failure::kTooFewSpots;
    return attempt;
  }
  const double per_field = catalogStarsPerField(frame.catalog, frame.nominal, database.options().max_magnitude);
  if (per_field >= kMinCatalogStarsPerField) return std::nullopt;
  char text[160];
  std::snprintf(text, sizeof text, "the field is too narrow for the catalog (%.1f catalog stars in it on average, %.0f needed); ",
                per_field, kMinCatalogStarsPerField);
  // The bundled catalog given for a field it cannot fill: the deep one could.
  const std::string deeper = frame.catalog.completeToMagnitude() <= kBundledCatalogDepth
                                 ? "the deep catalog (--catalog auto or deep) goes to V 10.5; "
                                 : "";
  attempt.id.reason = text + deeper + assumptions(frame.nominal, frame.options, database);
  attempt.failure = Failure::kFieldTooNarrow;
  return attempt;
}

struct SearchOutcome {
  std::optional<Verified> verified;
  bool budget_spent = false;
};

// Patterns of the brightest spots against the database, each catalog candidate a hypothesis
// verified in full, until one holds or the budget is spent.
SearchOutcome firstVerifiedHypothesis(const std::vector<int>& pattern_spots, const Frame& frame,
                                      const PatternDatabase& database, const SearchBudget& budget, Parity parity = Parity::kTold) {
  const std::vector<Eigen::Vector3d> bearings = pattern_search::patternBearings(pattern_spots, frame);
  std::vector<std::uint32_t> candidates;
  SearchSpending spending;
  for (const auto& quad : pattern_search::brightestFirstQuads(static_cast<int>(pattern_spots.size()))) {
    const auto image = pattern_search::imagePattern(quad, pattern_spots, bearings, frame);
    if (!image) continue;
    auto verified = pattern_search::verifiedFromPattern(*image, frame, database, budget, parity, spending, candidates);
    if (verified) return {std::move(verified), false};
    if (spending.exhausted) return {std::nullopt, true};
  }
  return {};
}

// How far beyond the tolerance a frame that failed is searched again, and with what budget: far
// enough for a field of view guessed 30-50 % wrong, cheap next to the search that failed.
constexpr double kDiagnosisScaleError = 0.5;
constexpr int kDiagnosisHypotheses = 200;

// The camera a frame that failed within the tolerance would be identified with if the focal
// length were allowed further off: an answer the user did not allow, so only a hint for them.
std::optional<CameraModel> cameraBeyondTheTolerance(const std::vector<int>& pattern_spots, const Frame& frame,
                                                    const PatternDatabase& database) {
  if (frame.options.max_focal_scale_error >= kDiagnosisScaleError) return std::nullopt;
  IdentifyOptions wider = frame.options;
  wider.max_focal_scale_error = kDiagnosisScaleError;
  const Frame widened{frame.spots, frame.grid, frame.catalog, frame.nominal, wider};
  const SearchOutcome outcome = firstVerifiedHypothesis(pattern_spots, widened, database,
                                                        {kDiagnosisHypotheses, frame.options.max_focal_scale_error});
  if (!outcome.verified) return std::nullopt;
  return outcome.verified->model.camera;
}

// "... but one fits 18.5 mm (+30 %: a field of 21.00 x 15.80 deg), outside that tolerance: widen
// --focal-tolerance to 35 or give that camera (--fov-deg 21.00)", the tolerance suggested in steps
// of 5 % a little beyond what the frame needs, and only where the CLI allows it.
std::string beyondTheToleranceHint(const CameraModel& found, const Frame& frame) {
  const double off = found.focal_mm / frame.nominal.focal_mm - 1.0;
  const double suggested_percent = std::ceil((100.0 * std::abs(off) + 3.0) / 5.0) * 5.0;
  const FieldOfView fov = fieldOfView(found);
  char found_text[256], widen_text[64] = "";
  std::snprintf(found_text, sizeof found_text,
                "no pattern matched with the focal length within +-%.0f %% of the nominal %.4g mm, but one fits %.4g mm "
                "(%+.0f %%: a field of %.2f x %.2f deg), outside that tolerance: ",
                100.0 * frame.options.max_focal_scale_error, frame.nominal.focal_mm, found.focal_mm, 100.0 * off,
                fov.width_deg, fov.height_deg);
  if (suggested_percent <= 100.0 * kWidestFocalTolerance) {
    std::snprintf(widen_text, sizeof widen_text, "widen --focal-tolerance to %.0f or ", suggested_percent);
  }
  char camera_text[64];
  std::snprintf(camera_text, sizeof camera_text, "give that camera (--fov-deg %.2f)", fov.width_deg);
  return std::string(found_text) + widen_text + camera_text;
}

Attempt searchPatterns(const std::vector<int>& pattern_spots, const Frame& frame, const PatternDatabase& database) {
  const IdentifyOptions& options = frame.options;
  Attempt attempt;
  SearchOutcome outcome;
  if (options.parity_search != ParitySearch::kMirroredOnly) {
    outcome = firstVerifiedHypothesis(pattern_spots, frame, database, {options.max_hypotheses});
    if (outcome.verified) {
      recordSolution(attempt.id, *outcome.verified, frame);
      return attempt;
    }
  }
  // A frame of the other parity (a periscope, a star diagonal, a file flipped left-right) fails
  // the search above: searched again as a mirror image, with a budget of its own, so that it
  // costs nothing to the frames that are what they were said to be.
  if (options.parity_search != ParitySearch::kToldOnly) {
    const SearchOutcome mirrored = firstVerifiedHypothesis(pattern_spots, frame, database, {options.max_hypotheses}, Parity::kMirrored);
    if (mirrored.verified) {
      recordSolution(attempt.id, *mirrored.verified, frame);
      return attempt;
    }
    if (options.parity_search == ParitySearch::kMirroredOnly) outcome = mirrored;
  }
  if (outcome.budget_spent) {
    attempt.id.reason = "no pattern hypothesis verified within " + std::to_string(options.max_hypotheses) + " tries (" +
                        assumptions(frame.nominal, options, database) + ")";
    attempt.failure = Failure::kBudgetSpent;
  } else {
    attempt.id.reason =
        "no 4-star pattern of the brightest spots matched the catalog (" + assumptions(frame.nominal, options, database) + ")";
    attempt.failure = Failure::kNoPatternMatched;
  }
  return attempt;
}

Attempt identifyWith(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                     const PatternDatabase& database, const IdentifyOptions& options) {
  const auto start_time = std::chrono::steady_clock::now();
  const std::vector<int> pattern_spots = patternSpots(spots, nominal, options);
  const SpotGrid grid(spots, 32);
  const Frame frame{spots, grid, catalog, nominal, options};
  Attempt attempt = refusedUpFront(spots, static_cast<int>(pattern_spots.size()), frame, database)
                        .value_or(Attempt{});
  if (attempt.id.reason.empty()) attempt = searchPatterns(pattern_spots, frame, database);
  recordFrame(attempt.id, spots, nominal, catalog, start_time);
  attempt.id.failure = attempt.failure;
  return attempt;
}


// A frame no database identified within the tolerance: searched once more (in the nominal
// database) for a pattern that fits a focal length beyond it, so the reason can say so.
void explainIfBeyondTheTolerance(Attempt& attempt, const SpotList& spots, const CameraModel& nominal,
                                 const StarCatalog& catalog, const PatternDatabase& database,
                                 const IdentifyOptions& options) {
  if (!options.explain_beyond_tolerance) return;
  if (attempt.failure != Failure::kNoPatternMatched && attempt.failure != Failure::kBudgetSpent) return;
  const auto start_time = std::chrono::steady_clock::now();
  const std::vector<int> pattern_spots = patternSpots(spots, nominal, options);
  const SpotGrid grid(spots, 32);
  const Frame frame{spots, grid, catalog, nominal, options};
  if (const auto beyond = cameraBeyondTheTolerance(pattern_spots, frame, database)) {
    attempt.id.reason = beyondTheToleranceHint(*beyond, frame) + " (" + assumptions(nominal, options, database) + ")";
    attempt.failure = attempt.id.failure = Failure::kFocalBeyondTolerance;
  }
  attempt.id.time_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_time).count();
}

}  // namespace

IdentifyOptions identifyOptionsFor(const CameraModel& nominal, const StarCatalog& catalog, double focal_tolerance) {
  IdentifyOptions options;
  options.verify_magnitude = catalogDepthFor(catalog, nominal);
  const double width_deg = patternFieldDeg(nominal);
  options.max_pattern_edge_deg = std::round(kImagePatternEdgeOfField * width_deg * 1000.0) / 1000.0;
  if (patternNeighboursFor(catalog) > 0) {
    options.min_pattern_edge_deg = std::round(kDeepImageMinEdgeOfField * width_deg * 1000.0) / 1000.0;
  }
  if (!isPinhole(nominal.distortion_model)) options.max_pattern_spot_angle_deg = options.max_pattern_edge_deg;
  options.max_focal_scale_error = focal_tolerance;
  return options;
}

Eigen::Matrix3d solveWahba(const std::vector<Eigen::Vector3d>& camera_vectors,
                           const std::vector<Eigen::Vector3d>& inertial_vectors, const std::vector<double>& weights) {
  Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < camera_vectors.size(); ++i) {
    b += (weights.empty() ? 1.0 : weights[i]) * camera_vectors[i] * inertial_vectors[i].transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(b, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Identification identifyStars(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                             const PatternDatabase& database, const IdentifyOptions& options) {
  Attempt attempt = identifyWith(spots, nominal, catalog, database, options);
  explainIfBeyondTheTolerance(attempt, spots, nominal, catalog, database, options);
  return attempt.id;
}

Identification identifyStars(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                             const FieldDatabases& databases, const IdentifyOptions& options) {
  Attempt attempt;
  double time_ms = 0.0;
  for (int k = 0; k < databases.count(); ++k) {
    attempt = identifyWith(spots, nominal, catalog, databases.at(k), options);
    time_ms += attempt.id.time_ms;
    // A frame with too few spots, or a field the catalog cannot fill, fails the same way in each.
    if (attempt.failure == Failure::kNone || attempt.failure == Failure::kTooFewSpots ||
        attempt.failure == Failure::kFieldTooNarrow) {
      break;
    }
  }
  attempt.id.time_ms = time_ms;
  explainIfBeyondTheTolerance(attempt, spots, nominal, catalog, databases.at(0), options);
  return attempt.id;
}

namespace {

// "05h35m21.7s" (units_per_degree 1/15) or "-05d18m04.0s"; with_sign puts + or - first.
std::string sexagesimal(double value, double units_per_degree, const char* marks, bool with_sign) {
  double rest = std::abs(value) * units_per_degree;
  const int whole = static_cast<int>(rest);
  rest = (rest - whole) * 60.0;
  const int minutes = static_cast<int>(rest);
  const double seconds = (rest - minutes) * 60.0;
  char text[48];
  std::snprintf(text, sizeof text, "%s%02d%c%02d%c%04.1f%c", with_sign ? (value < 0.0 ? "-" : "+") : "", whole, marks[0], minutes,
                marks[1], seconds, marks[2]);
  return text;
}

}  // namespace

std::string describeSolvedFrame(const Identification& id) {
  const std::string ra = sexagesimal(id.centre_ra_deg, 1.0 / 15.0, "hms", false);
  const std::string dec = sexagesimal(id.centre_dec_deg, 1.0, "dms", true);
  char text[256];
  std::snprintf(text, sizeof text,
                "centre RA %.4f deg (%s), Dec %+.4f deg (%s), roll %.2f deg, %.3f\"/px, %zu of %d predicted stars matched, "
                "P(chance) %.1e, residual %.2f px",
                id.centre_ra_deg, ra.c_str(), id.centre_dec_deg, dec.c_str(), id.attitude.roll_deg, id.pixel_scale_arcsec,
                id.matches.size(), id.predicted_stars, id.false_match_probability, id.residual_rms_px);
  const bool mirrored = id.camera_estimate.parity < 0;
  return std::string(text) + (mirrored ? ", a mirror image (parity -1)" : "");
}

}  // namespace starcal

