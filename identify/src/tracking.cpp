// Tracking identification: a frame whose attitude is roughly known (the frame before it, say)
// is matched to the catalog stars of that part of the sky directly, without patterns: a pair of
// bright spots and a pair of bright stars whose angle agrees give an attitude, kept only within
// the hint's uncertainty, and verified as lost in space verifies (verify.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "starcal/identify.hpp"
#include "verify.hpp"

namespace starcal {
namespace {

using verification::angleBetween;
using verification::Frame;
using verification::Model;
using verification::SpotGrid;
using verification::Verified;

// The brightest catalog stars the hinted attitude puts on the detector, within the hint's
// uncertainty beyond its edges: where the frame's brightest spots must come from.
constexpr int kTrackedStars = 16;
// Spot pairs tried, brightest first, and hypotheses verified at most: a right hint is confirmed
// by one of the first few; a stale one is given up quickly, for lost in space to take over.
constexpr int kTrackedSpots = 10;
constexpr int kTrackingHypotheses = 60;
// How far a pair's angle may differ from the star pair's through a known camera: its distortion
// is in the bearings, so what is left is the centroids' noise and the focal length's drift.
constexpr double kKnownCameraScaleTolerance = 0.01;

std::vector<int> hintedStars(const StarCatalog& catalog, const CameraModel& nominal, const AttitudeHint& hint,
                             double magnitude) {
  const double margin_px = hint.uncertainty_deg * kDegToRad * nominal.focal_mm / nominal.pitch_mm;
  std::vector<VisibleStar> visible = catalog.starsOnDetector(nominal, hint.attitude, magnitude, margin_px);
  std::vector<int> stars;
  for (const auto& star : visible) stars.push_back(star.catalog_index);
  const auto kept = stars.begin() + std::min<std::ptrdiff_t>(kTrackedStars, static_cast<std::ptrdiff_t>(stars.size()));
  std::partial_sort(stars.begin(), kept, stars.end(),
                    [&](int a, int b) { return catalog.stars()[a].vmag < catalog.stars()[b].vmag; });
  stars.erase(kept, stars.end());
  return stars;
}

// The rotation taking the two stars onto the two spots' bearings (TRIAD: the first exactly, the
// second's plane), camera from inertial.
Eigen::Matrix3d triad(const Eigen::Vector3d& b1, const Eigen::Vector3d& b2, const Eigen::Vector3d& r1,
                      const Eigen::Vector3d& r2) {
  auto frame_of = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    Eigen::Matrix3d m;
    const Eigen::Vector3d t2 = a.cross(b).normalized();
    m.col(0) = a;
    m.col(1) = t2;
    m.col(2) = a.cross(t2);
    return m;
  };
  return frame_of(b1, b2) * frame_of(r1, r2).transpose();
}

double rotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = std::clamp(((a.transpose() * b).trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c);
}

struct TrackingSearch {
  const Frame& frame;
  const AttitudeHint& hint;
  std::vector<int> spots;  // pattern spots, brightest first
  std::vector<int> stars;  // hinted stars, brightest first
  std::vector<Eigen::Vector3d> bearings;  // through the hint's camera, else the nominal one
  int hypotheses = 0;

  // Spot pair (a, b) as star pair (i, j): the attitude, if the angles agree within the focal
  // tolerance and the attitude is within the hint's uncertainty, verified.
  std::optional<Verified> tryPair(int a, int b, int i, int j) {
    const auto& catalog = frame.catalog.stars();
    const Eigen::Vector3d& r1 = catalog[stars[i]].unit;
    const Eigen::Vector3d& r2 = catalog[stars[j]].unit;
    const double image_angle = angleBetween(bearings[a], bearings[b]);
    const double sky_angle = angleBetween(r1, r2);
    if (image_angle < frame.options.min_pattern_edge_deg * kDegToRad) return std::nullopt;
    const double scale = sky_angle / image_angle;  // ~ f_nominal / f_true
    // A known camera's angles agree to the centroids' noise and the distortion left in a pair.
    const double scale_tolerance = hint.camera ? kKnownCameraScaleTolerance : frame.options.max_focal_scale_error;
    if (std::abs(scale - 1.0) > scale_tolerance) return std::nullopt;
    Model model;
    model.camera = hint.camera.value_or(frame.nominal);
    if (!hint.camera) model.camera.focal_mm = frame.nominal.focal_mm / scale;
    const Spot& sa = frame.spots.spots[spots[a]];
    const Spot& sb = frame.spots.spots[spots[b]];
    model.rotation = triad(bearingFromPixel(model.camera, {sa.x_px, sa.y_px}), bearingFromPixel(model.camera, {sb.x_px, sb.y_px}), r1, r2);
    if (rotationAngle(model.rotation, cameraFromInertial(hint.attitude)) > hint.uncertainty_deg * kDegToRad) return std::nullopt;
    ++hypotheses;
    if (hint.camera) {
      Verified verified = verification::verifyTracked(model, frame);
      if (verified.ok) return verified;
      return std::nullopt;
    }
    const Eigen::Vector2d centre(0.5 * (sa.x_px + sb.x_px), 0.5 * (sa.y_px + sb.y_px));
    const double pair_radius_px = 0.5 * std::hypot(sa.x_px - sb.x_px, sa.y_px - sb.y_px);
    Verified verified = verification::verify(model, centre, pair_radius_px, frame);
    if (!verified.ok) return std::nullopt;
    Verified grown = verification::grownOutwards(verified, centre, frame);
    if (!grown.ok) return std::nullopt;
    return grown;
  }

  std::optional<Verified> run() {
    const int n = static_cast<int>(spots.size()), m = static_cast<int>(stars.size());
    for (int b = 1; b < n; ++b) {
      for (int a = 0; a < b; ++a) {
        for (int i = 0; i < m; ++i) {
          for (int j = 0; j < m; ++j) {
            if (i == j) continue;
            if (hypotheses >= kTrackingHypotheses) return std::nullopt;
            if (auto verified = tryPair(a, b, i, j)) return verified;
          }
        }
      }
    }
    return std::nullopt;
  }
};

std::string describeHint(const AttitudeHint& hint) {
  char text[160];
  std::snprintf(text, sizeof text, "the hint (RA %.4f, Dec %+.4f, roll %.2f deg, +-%.2g deg)", hint.attitude.ra_deg,
                hint.attitude.dec_deg, hint.attitude.roll_deg, hint.uncertainty_deg);
  return text;
}

}  // namespace

Identification identifyTracking(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                                const AttitudeHint& hint, const IdentifyOptions& given) {
  const auto start_time = std::chrono::steady_clock::now();
  IdentifyOptions options = given;
  // The hint stands in for the pattern: fewer stars can confirm it, and the chance that they do
  // at a wrong attitude is what verification bounds either way.
  options.min_matches = kFewestTrackedMatches;
  // Nor need they be a share of the catalog stars predicted: a short exposure shows only the
  // brightest of them. The chance probability still bounds a wrong attitude, per frame as lost in
  // space bounds it: its budget of hypotheses each at the given probability, here spread over
  // the few hypotheses tracking verifies.
  options.min_match_fraction = 0.0;
  options.max_false_match_probability = given.max_false_match_probability * given.max_hypotheses / kTrackingHypotheses;
  // Cells of 64 px: a tenth of lost in space's 32-px grid's allocations, for the few dozen
  // nearest-spot queries a tracked frame makes.
  const SpotGrid grid(spots, 64);
  const Frame frame{spots, grid, catalog, nominal, options};
  const CameraModel& believed = hint.camera ? *hint.camera : nominal;
  TrackingSearch search{frame, hint, verification::patternSpots(spots, nominal, options),
                        hintedStars(catalog, believed, hint, options.verify_magnitude), {}, 0};
  if (search.spots.size() > static_cast<std::size_t>(kTrackedSpots)) search.spots.resize(kTrackedSpots);
  for (int index : search.spots) {
    const Spot& spot = spots.spots[index];
    search.bearings.push_back(bearingFromPixel(believed, {spot.x_px, spot.y_px}));
  }
  Identification id;
  id.mode = "tracking";
  if (const auto verified = search.run()) {
    verification::recordSolution(id, *verified, frame);
    id.mode_note = "confirmed " + describeHint(hint) + " in " + std::to_string(search.hypotheses) + " hypotheses";
  } else {
    id.reason = describeHint(hint) + " matched no " + std::to_string(search.stars.size()) + " catalog stars it puts on the frame to its " +
                std::to_string(search.spots.size()) + " brightest spots (" + std::to_string(search.hypotheses) + " hypotheses)";
    id.failure = IdentifyFailure::kNoPatternMatched;
  }
  verification::recordFrame(id, spots, nominal, catalog, start_time);
  return id;
}

}  // namespace starcal
