#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "starcal/identify.hpp"

namespace starcal {
namespace {

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}


// Spots binned on a coarse grid, for nearest-spot queries during verification.
class SpotGrid {
 public:
  SpotGrid(const SpotList& spots, int cell_px) : spots_(spots), cell_(cell_px) {
    nx_ = spots.width_px / cell_ + 1;
    ny_ = spots.height_px / cell_ + 1;
    cells_.assign(static_cast<std::size_t>(nx_) * ny_, {});
    for (int i = 0; i < static_cast<int>(spots.spots.size()); ++i) {
      cells_[cellOf(spots.spots[i].x_px, spots.spots[i].y_px)].push_back(i);
    }
  }
  // Nearest spot within radius of (x, y), or -1.
  int nearest(double x, double y, double radius) const {
    int best = -1;
    double best_d2 = radius * radius;
    const int cx0 = std::clamp(static_cast<int>((x - radius) / cell_), 0, nx_ - 1);
    const int cx1 = std::clamp(static_cast<int>((x + radius) / cell_), 0, nx_ - 1);
    const int cy0 = std::clamp(static_cast<int>((y - radius) / cell_), 0, ny_ - 1);
    const int cy1 = std::clamp(static_cast<int>((y + radius) / cell_), 0, ny_ - 1);
    for (int cy = cy0; cy <= cy1; ++cy) {
      for (int cx = cx0; cx <= cx1; ++cx) {
        for (int i : cells_[cy * nx_ + cx]) {
          const double dx = spots_.spots[i].x_px - x, dy = spots_.spots[i].y_px - y;
          const double d2 = dx * dx + dy * dy;
          if (d2 < best_d2) {
            best_d2 = d2;
            best = i;
          }
        }
      }
    }
    return best;
  }

 private:
  std::size_t cellOf(double x, double y) const {
    const int cx = std::clamp(static_cast<int>(x / cell_), 0, nx_ - 1);
    const int cy = std::clamp(static_cast<int>(y / cell_), 0, ny_ - 1);
    return static_cast<std::size_t>(cy) * nx_ + cx;
  }
  const SpotList& spots_;
  int cell_, nx_, ny_;
  std::vector<std::vector<int>> cells_;
};

struct Model {
  Eigen::Matrix3d rotation;  // camera from inertial
  CameraModel camera;
};

struct Pair {
  int spot;
  int catalog_index;
};

// What the whole verification works with, so the helpers take one argument instead of six.
struct Frame {
  const SpotList& spots;
  const SpotGrid& grid;
  const StarCatalog& catalog;
  const CameraModel& nominal;
  const IdentifyOptions& options;
};

Eigen::Matrix3d smallRotation(const Eigen::Vector3d& angles) {
  const double angle = angles.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, angles / angle).toRotationMatrix();
}

// The fit's parameter vector: three small rotation angles, then camera parameters (core's
// CameraParameter names) in the order the data can carry them: f, q1, then the principal point.
constexpr int kRotationAngles = 3;
constexpr CameraParameter kFittedCameraParameters[] = {CameraParameter::kFocal, CameraParameter::kQ1, CameraParameter::kCx,
                                                       CameraParameter::kCy};
// Finite-difference steps of each entry (rad, then the camera parameters' units).
constexpr double kJacobianSteps[kRotationAngles + std::size(kFittedCameraParameters)] = {1e-6, 1e-6, 1e-6, 1e-4,
                                                                                          1e-7, 1e-4, 1e-4};

// Which camera parameters the data can carry: few stars fit attitude and focal length only.
enum FreeParameters { kAttitudeFocal = 4, kWithDistortion = 5, kWithPrincipalPoint = 7 };

static_assert(kWithPrincipalPoint == kRotationAngles + std::size(kFittedCameraParameters));

int freeParametersFor(std::size_t pairs) { return pairs >= 8 ? kWithDistortion : kAttitudeFocal; }

Model applyStep(const Model& model, const Eigen::VectorXd& step) {
  Model out = model;
  out.rotation = smallRotation(step.head<kRotationAngles>()) * model.rotation;
  for (Eigen::Index k = kRotationAngles; k < step.size(); ++k) {
    const CameraParameter p = kFittedCameraParameters[k - kRotationAngles];
    setParameter(out.camera, p, parameterValue(out.camera, p) + step[k]);
  }
  return out;
}

bool residuals(const Model& model, const std::vector<Pair>& pairs, const Frame& frame, Eigen::VectorXd& r) {
  r.resize(2 * static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const auto pixel =
        pixelFromBearing(model.camera, model.rotation * frame.catalog.stars()[pairs[i].catalog_index].unit);
    if (!pixel) return false;
    r[2 * i] = frame.spots.spots[pairs[i].spot].x_px - pixel->x();
    r[2 * i + 1] = frame.spots.spots[pairs[i].spot].y_px - pixel->y();
  }
  return true;
}

struct Refined {
  Model model;
  Eigen::MatrixXd normal;  // J^T J at the last linearisation, for standard errors
};

// Gauss-Newton on pixel residuals with a numerical Jacobian (a handful of parameters).
Refined refine(const Model& start, const std::vector<Pair>& pairs, const Frame& frame, int free_parameters) {
  Refined out{start, Eigen::MatrixXd::Zero(free_parameters, free_parameters)};
  const double* steps = kJacobianSteps;
  Eigen::VectorXd r0, r1;
  for (int iteration = 0; iteration < 6; ++iteration) {
    if (!residuals(out.model, pairs, frame, r0)) return out;
    Eigen::MatrixXd jacobian(r0.size(), free_parameters);
    for (int p = 0; p < free_parameters; ++p) {
      Eigen::VectorXd step = Eigen::VectorXd::Zero(free_parameters);
      step[p] = steps[p];
      if (!residuals(applyStep(out.model, step), pairs, frame, r1)) return out;
      jacobian.col(p) = (r1 - r0) / steps[p];
    }
    out.normal = jacobian.transpose() * jacobian;
    const Eigen::VectorXd delta = -out.normal.ldlt().solve(jacobian.transpose() * r0);
    if (!delta.allFinite()) return out;
    out.model = applyStep(out.model, delta);
    if (delta.head<3>().norm() < 1e-9) break;
  }
  return out;
}

// Spots paired with the catalog stars predicted within `reach_px` of `centre`: each spot goes to
// its nearest prediction within `tolerance_px`.
std::vector<Pair> matchPredictions(const Model& model, const Frame& frame, const Eigen::Vector2d& centre,
                                   double reach_px, double tolerance_px, int* predicted_count) {
  const Attitude attitude = attitudeFromCameraFromInertial(model.rotation);
  // Stars predicted up to the tolerance beyond the edge compete for the spots too: a bright star
  // whose prediction falls just off the detector still owns the spot it makes on the edge, which
  // a fainter neighbour predicted inside would otherwise take (a wrong match, found in 10 000
  // rendered frames). But it is no match: only part of its image is on the detector, and the
  // centroid of that part lies pixels inside the star (found in 10 000 frames with false and
  // dropped spots). Only stars predicted on the detector count as predicted, or are matched.
  const auto predicted = frame.catalog.starsOnDetector(model.camera, attitude, frame.options.verify_magnitude, tolerance_px);
  constexpr int kNoOwner = -1, kOwnedFromOffTheDetector = -2;
  std::vector<int> owner(frame.spots.spots.size(), kNoOwner);
  std::vector<double> owner_distance(frame.spots.spots.size(), 1e30);
  *predicted_count = 0;
  for (const auto& star : predicted) {
    if ((star.pixel - centre).norm() > reach_px) continue;
    const bool on_detector = isOnDetector(model.camera, star.pixel);
    if (on_detector) ++*predicted_count;
    const int spot = frame.grid.nearest(star.pixel.x(), star.pixel.y(), tolerance_px);
    if (spot < 0) continue;
    const double d = std::hypot(frame.spots.spots[spot].x_px - star.pixel.x(), frame.spots.spots[spot].y_px - star.pixel.y());
    if (d < owner_distance[spot]) {
      owner_distance[spot] = d;
      owner[spot] = on_detector ? star.catalog_index : kOwnedFromOffTheDetector;
    }
  }
  std::vector<Pair> pairs;
  for (int s = 0; s < static_cast<int>(owner.size()); ++s) {
    if (owner[s] >= 0) pairs.push_back({s, owner[s]});
  }
  return pairs;
}

double rmsPx(const Eigen::VectorXd& r) { return std::sqrt(r.squaredNorm() / std::max<Eigen::Index>(1, r.size() / 2)); }

// A spot that sits within the tolerance of a prediction by chance (a neighbour, a false spot)
// stands out against the fit of all the others.
std::vector<Pair> withoutStandouts(const std::vector<Pair>& pairs, const Eigen::VectorXd& r) {
  std::vector<double> norms;
  for (Eigen::Index i = 0; i + 1 < r.size(); i += 2) norms.push_back(std::hypot(r[i], r[i + 1]));
  std::vector<double> sorted = norms;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double limit = std::max(1.0, 5.0 * sorted[sorted.size() / 2]);
  std::vector<Pair> kept;
  for (std::size_t i = 0; i < norms.size(); ++i) {
    if (norms[i] <= limit) kept.push_back(pairs[i]);
  }
  return kept;
}

// log P(X >= k) for X ~ Binomial(n, p).
double logBinomialTail(int n, int k, double p) {
  if (k <= 0) return 0.0;
  if (k > n || p <= 0.0) return -1e300;
  if (p >= 1.0) return 0.0;
  double log_sum = -1e300;
  for (int i = k; i <= n; ++i) {
    const double term = std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) + i * std::log(p) +
                        (n - i) * std::log1p(-p);
    log_sum = std::max(log_sum, term) + std::log1p(std::exp(-std::abs(log_sum - term)));
  }
  return log_sum;
}

// Probability that `matched` of `predicted` catalog stars find a spot within `tolerance_px` when
// the attitude is wrong and the spots lie at random. The four pattern stars are no evidence (the
// hypothesis was made from them), nor is one more star per fitted camera parameter.
double falseMatchProbability(const Frame& frame, int predicted, int matched, double tolerance_px, int free_parameters) {
  const double area = static_cast<double>(frame.spots.width_px) * frame.spots.height_px;
  const double p = std::min(1.0, frame.spots.spots.size() * kPi * tolerance_px * tolerance_px / area);
  const int given = 4 + (free_parameters - kAttitudeFocal);
  return std::exp(logBinomialTail(predicted - given, matched - given, p));
}

struct Verified {
  bool ok = false;
  Model model;
  std::vector<Pair> pairs;
  double rms_px = 0.0;
  int predicted = 0;
  double false_match_probability = 1.0;
  bool principal_point_fitted = false;
};

// A spot far brighter than the magnitude of the star it is matched to says (kMaxExcessBrightnessDex
// above the flux the frame's other matches give a star of that magnitude) is not that star but
// a false spot (a glint, a satellite, a hot cluster) where a star too faint to be seen was
// predicted. Real frames' right matches stay within 0.9 dex of their frame's relation (18 frames
// of 5 cameras, JPEG gamma and red giants included); saturated spots, whose flux is only a
// floor, are never judged. Returns the pairs without such spots (all of them when fewer than 8
// can be judged, or the frame shows no brighter-for-brighter relation to judge by).
constexpr double kMaxExcessBrightnessDex = 1.3;
constexpr std::size_t kMinPhotometricPairs = 8;

std::vector<Pair> withoutPhotometricMisfits(std::vector<Pair> pairs, const Frame& frame) {
  for (;;) {
    std::vector<std::size_t> judged;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const Spot& spot = frame.spots.spots[pairs[i].spot];
      if (!spot.saturated && spot.flux > 0.0) judged.push_back(i);
    }
    if (judged.size() < kMinPhotometricPairs) return pairs;
    // log10(flux) = a + b V by least squares over the judged matches.
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (std::size_t i : judged) {
      const double v = frame.catalog.stars()[pairs[i].catalog_index].vmag;
      const double y = std::log10(frame.spots.spots[pairs[i].spot].flux);
      sx += v, sy += y, sxx += v * v, sxy += v * y;
    }
    const double n = static_cast<double>(judged.size());
    const double denominator = n * sxx - sx * sx;
    if (!(denominator > 0.0)) return pairs;
    const double b = (n * sxy - sx * sy) / denominator, a = (sy - b * sx) / n;
    if (!(b < 0.0)) return pairs;  // no brighter-for-brighter relation: nothing to judge by
    std::size_t worst = pairs.size();
    double worst_excess = kMaxExcessBrightnessDex;
    for (std::size_t i : judged) {
      const double v = frame.catalog.stars()[pairs[i].catalog_index].vmag;
      const double excess = std::log10(frame.spots.spots[pairs[i].spot].flux) - (a + b * v);
      if (excess > worst_excess) worst_excess = excess, worst = i;
    }
    if (worst == pairs.size()) return pairs;
    pairs.erase(pairs.begin() + static_cast<std::ptrdiff_t>(worst));  // then judge the rest again without it
  }
}

// The principal point is freed only when the matches pin it down (formal standard error in px).
void tryPrincipalPoint(Verified& v, const Frame& frame) {
  if (frame.options.max_principal_point_error_px <= 0.0 || v.pairs.size() < 12) return;
  const Refined free = refine(v.model, v.pairs, frame, kWithPrincipalPoint);
  Eigen::VectorXd r;
  if (!residuals(free.model, v.pairs, frame, r)) return;
  const double dof = std::max<double>(1.0, static_cast<double>(r.size() - kWithPrincipalPoint));
  const double variance = r.squaredNorm() / dof;
  const Eigen::MatrixXd covariance = variance * free.normal.inverse();
  const double pitch = frame.nominal.pitch_mm;
  const double se_x = std::sqrt(std::max(0.0, covariance(5, 5))) / pitch;
  const double se_y = std::sqrt(std::max(0.0, covariance(6, 6))) / pitch;
  if (!(se_x <= frame.options.max_principal_point_error_px && se_y <= frame.options.max_principal_point_error_px)) return;
  v.model = free.model;
  v.rms_px = rmsPx(r);
  v.principal_point_fitted = true;
}

// A fitted camera that no lens gives: focal length outside the tolerance, a principal point off
// the middle of the detector, or distortion that folds or bends the field beyond reason.
bool isPlausibleCamera(const CameraModel& camera, const Frame& frame) {
  const CameraModel& nominal = frame.nominal;
  // The tolerance the user gave, exactly: a camera just outside it is refused, never reported.
  if (std::abs(camera.focal_mm / nominal.focal_mm - 1.0) > frame.options.max_focal_scale_error) return false;
  const double half_diagonal_mm = 0.5 * std::hypot(nominal.width_px, nominal.height_px) * nominal.pitch_mm;
  if (std::hypot(camera.cx_mm - nominal.cx_mm, camera.cy_mm - nominal.cy_mm) > 0.1 * half_diagonal_mm) return false;
  if (!isDistortionInvertibleOnDetector(camera)) return false;
  const double r2 = half_diagonal_mm * half_diagonal_mm;
  return std::abs(radialDistortionFactor(camera, r2) - 1.0) <= frame.options.max_corner_distortion;
}

// A fit near the edge of the focal tolerance may be held there by its own matches: with the true
// focal length just beyond the tolerance, the outer stars fall outside the match windows of a
// camera inside it, and the inner ones fit it with a bent distortion (two such frames in 1000
// with the truth 10.5 % off and a 10 % tolerance, each with wrong matches). Matched again with
// wide windows, narrowing, and refitted, such a fit walks out of the tolerance; a right one stays.
bool staysInsideTheTolerance(const Verified& verified, const Eigen::Vector2d& pattern_centre, const Frame& frame) {
  const CameraModel& camera = verified.model.camera;
  const double scale_error = std::abs(camera.focal_mm / frame.nominal.focal_mm - 1.0);
  if (scale_error < 0.8 * frame.options.max_focal_scale_error) return true;
  const double diagonal = std::hypot(frame.spots.width_px, frame.spots.height_px);
  Model model = verified.model;
  int predicted = 0;
  for (const double window_px : {15.0, 10.0, 6.0}) {
    const std::vector<Pair> pairs = matchPredictions(model, frame, pattern_centre, 2.0 * diagonal, window_px, &predicted);
    if (pairs.size() < 8) return true;  // too few to say more than the fit that was accepted
    model = refine(model, pairs, frame, freeParametersFor(pairs.size())).model;
  }
  return isPlausibleCamera(model.camera, frame);
}

// A match that a loose fit let in stands out once the fit is tight. With the principal point
// held at its nominal place, 10 px from the truth, the residuals were near 0.5 px, and the final
// tolerance (four times them) let in the spot of a close pair's other star, or a fragment of a
// star whose own spot was missing, 3 to 5 px from the star (three wrong matches in 30 000
// rendered frames with false and dropped spots). Judged against the final fit it stands out: it
// is removed and the camera refitted without it.
void dropStandoutsOfTheFinalFit(Verified& v, const Frame& frame, int free_parameters) {
  Eigen::VectorXd r;
  if (!residuals(v.model, v.pairs, frame, r)) return;
  std::vector<Pair> kept = withoutStandouts(v.pairs, r);
  if (kept.size() == v.pairs.size() || kept.size() < 4) return;
  const Model refitted = refine(v.model, kept, frame, free_parameters).model;
  if (!residuals(refitted, kept, frame, r)) return;
  v.model = refitted;
  v.pairs = std::move(kept);
  v.rms_px = rmsPx(r);
}

// Grows the match from the pattern outwards, refitting the camera as more stars join, then
// accepts the hypothesis only if the camera is plausible and chance cannot explain the matches.
Verified verify(Model model, const Eigen::Vector2d& pattern_centre, const Frame& frame) {
  struct Round {
    double reach_px, tolerance_px;
  };
  const double diagonal = std::hypot(frame.spots.width_px, frame.spots.height_px);
  const Round rounds[] = {{0.3 * diagonal, 10.0}, {0.6 * diagonal, 8.0}, {2.0 * diagonal, 5.0}, {2.0 * diagonal, 2.5}};
  Verified result;
  for (const Round& round : rounds) {
    std::vector<Pair> pairs = matchPredictions(model, frame, pattern_centre, round.reach_px, round.tolerance_px, &result.predicted);
    if (pairs.size() < 4) return result;
    model = refine(model, pairs, frame, freeParametersFor(pairs.size())).model;
    result.pairs = std::move(pairs);
  }
  Eigen::VectorXd r;
  if (!residuals(model, result.pairs, frame, r)) return result;
  std::vector<Pair> kept = withoutStandouts(result.pairs, r);
  if (kept.size() < result.pairs.size() && kept.size() >= 4) {
    model = refine(model, kept, frame, freeParametersFor(kept.size())).model;
    result.pairs = std::move(kept);
  }
  // Last match at a tolerance the fit has earned: the tighter it is, the less chance explains.
  if (!residuals(model, result.pairs, frame, r)) return result;
  const double tolerance = std::clamp(4.0 * rmsPx(r), 1.0, 2.5);
  std::vector<Pair> final_pairs = withoutPhotometricMisfits(
      matchPredictions(model, frame, pattern_centre, 2.0 * diagonal, tolerance, &result.predicted), frame);
  if (final_pairs.size() < 4) return result;
  const int free = freeParametersFor(final_pairs.size());
  model = refine(model, final_pairs, frame, free).model;
  result.pairs = std::move(final_pairs);
  if (!residuals(model, result.pairs, frame, r)) return result;
  result.model = model;
  result.rms_px = rmsPx(r);
  tryPrincipalPoint(result, frame);
  if (result.principal_point_fitted) {
    // With the principal point in place the outer stars fall closer: match them once more.
    std::vector<Pair> again = withoutPhotometricMisfits(
        matchPredictions(result.model, frame, pattern_centre, 2.0 * diagonal, tolerance, &result.predicted), frame);
    if (again.size() >= result.pairs.size()) {
      const Model refitted = refine(result.model, again, frame, kWithPrincipalPoint).model;
      if (residuals(refitted, again, frame, r)) {
        result.model = refitted;
        result.pairs = std::move(again);
        result.rms_px = rmsPx(r);
      }
    }
  }
  dropStandoutsOfTheFinalFit(result, frame, result.principal_point_fitted ? kWithPrincipalPoint : free);
  const int matched = static_cast<int>(result.pairs.size());
  result.false_match_probability = falseMatchProbability(frame, result.predicted, matched, tolerance,
                                                         result.principal_point_fitted ? kWithPrincipalPoint : free);
  const IdentifyOptions& options = frame.options;
  result.ok = matched >= options.min_matches && matched >= options.min_match_fraction * result.predicted &&
              result.rms_px < 1.5 && result.false_match_probability <= options.max_false_match_probability &&
              isPlausibleCamera(result.model.camera, frame) && staysInsideTheTolerance(result, pattern_centre, frame);
  return result;
}

// A fit that matched this share of the stars it predicts has no outer stars left to find: growing
// it would cost a second verification for nothing (the usual frame matches 90 % and more).
constexpr double kNothingLeftToGrowInto = 0.8;

Verified grownOutwards(const Verified& accepted, const Eigen::Vector2d& pattern_centre, const Frame& frame) {
  if (static_cast<double>(accepted.pairs.size()) >= kNothingLeftToGrowInto * accepted.predicted) return accepted;
  const double diagonal = std::hypot(frame.spots.width_px, frame.spots.height_px);
  Model model = accepted.model;
  std::size_t matched = 0;
  int predicted = 0;
  for (int round = 0; round < 8; ++round) {
    const std::vector<Pair> pairs = matchPredictions(model, frame, pattern_centre, 2.0 * diagonal, 15.0, &predicted);
    if (pairs.size() <= matched) break;
    matched = pairs.size();
    model = refine(model, pairs, frame, freeParametersFor(pairs.size())).model;
  }
  Verified grown = verify(model, pattern_centre, frame);
  if (grown.pairs.size() <= accepted.pairs.size()) return accepted;  // nothing more to find: the fit stands
  if (grown.ok) return grown;
  // More stars fit a camera the checks refuse (a focal length beyond the tolerance, most often):
  // the accepted fit was held where it was by its own few matches, and is not an answer either.
  Verified refused = accepted;
  refused.ok = false;
  return refused;
}

// An accepted fit whose matches stop short of the frame (the focal length and the distortion
// traded against each other on the inner stars: residuals far above the centroid noise, the outer
// predictions tens of pixels off) is grown outwards with wide windows until no more stars join,
// then verified again from there. The grown fit replaces it when it matches more stars.
Verified grownOutwards(const Verified& accepted, const Eigen::Vector2d& pattern_centre, const Frame& frame);

// The four spots of an image pattern, their nominal-camera bearings and sorted edges.
struct ImagePattern {
  std::array<int, 4> spots;
  std::array<Eigen::Vector3d, 4> bearings;
  std::array<double, 6> edges;
  Eigen::Vector2d centre;
};

// A hypothesis from an image pattern and a catalog pattern: the focal length from the ratio of
// their sizes, the star correspondence from the best permutation, the attitude from Wahba.
// Empty when the scale is outside the tolerance or the pattern cannot be rotated onto the sky
// (a mirror image, a different shape).
std::optional<Model> hypothesisFrom(const ImagePattern& image, const PatternDatabase::Pattern& pattern,
                                    const Frame& frame) {
  const auto& stars = frame.catalog.stars();
  const std::array<Eigen::Vector3d, 4> w = {stars[pattern.stars[0]].unit, stars[pattern.stars[1]].unit,
                                            stars[pattern.stars[2]].unit, stars[pattern.stars[3]].unit};
  const auto sky_edges = sortedEdges(w);
  double num = 0, den = 0;
  for (int e = 0; e < 6; ++e) {
    num += sky_edges[e] * image.edges[e];
    den += image.edges[e] * image.edges[e];
  }
  const double scale = num / den;  // sky angle / nominal angle ~ f_nominal / f_true
  if (std::abs(scale - 1.0) > frame.options.max_focal_scale_error) return std::nullopt;
  std::array<int, 4> perm = {0, 1, 2, 3}, best_perm = perm;
  double best_cost = 1e30;
  do {
    double cost = 0;
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        const double diff = angleBetween(image.bearings[i], image.bearings[j]) * scale - angleBetween(w[perm[i]], w[perm[j]]);
        cost += diff * diff;
      }
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_perm = perm;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  Model model;
  model.camera = frame.nominal;
  model.camera.focal_mm = frame.nominal.focal_mm / scale;
  std::vector<Eigen::Vector3d> camera_vectors, inertial_vectors;
  for (int i = 0; i < 4; ++i) {
    const Spot& spot = frame.spots.spots[image.spots[i]];
    camera_vectors.push_back(bearingFromPixel(model.camera, {spot.x_px, spot.y_px}));
    inertial_vectors.push_back(w[best_perm[i]]);
  }
  model.rotation = solveWahba(camera_vectors, inertial_vectors);
  // Small patterns get a proportionally small allowance, so a mirror image cannot slip through.
  const double allowance = std::min(0.5 * kDegToRad, 0.04 * sky_edges[5]);
  for (int i = 0; i < 4; ++i) {
    if (angleBetween(model.rotation * inertial_vectors[i], camera_vectors[i]) > allowance) return std::nullopt;
  }
  return model;
}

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

// The spots patterns are formed from: the brightest point-like ones. Spots on a textured
// background (trees, roofs, lit cloud) and spots spread far wider than the frame's compact
// population (flux over peak more than 3x its 20th percentile among the 100 brightest clean
// spots with SNR >= 20: stars are the most compact things in a sky frame, glints, foliage and
// nebulosity are not; the SNR floor keeps noise-sharpened faint spots out of the statistic) are
// left to verification.
std::vector<int> patternSpots(const SpotList& spots, int count) {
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
  std::vector<int> chosen;
  for (int i = 0; i < static_cast<int>(spots.spots.size()) && static_cast<int>(chosen.size()) < count; ++i) {
    const Spot& s = spots.spots[i];
    const bool extended = typical > 0.0 && !s.saturated && s.peak > 0.0 && s.flux / s.peak > 3.0 * typical;
    if (!s.cluttered && !extended) chosen.push_back(i);
  }
  return chosen;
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

// Why a frame was not identified, as a kind: some reasons hold for every pattern database.
using Failure = IdentifyFailure;

struct Attempt {
  Identification id;
  Failure failure = Failure::kNone;
};

// The 4-sets of the first `count` spots, brightest first: all sets of the first k spots before
// any set that needs spot k+1.
std::vector<std::array<int, 4>> brightestFirstQuads(int count) {
  std::vector<std::array<int, 4>> quads;
  for (int d = 3; d < count; ++d) {
    for (int c = 2; c < d; ++c) {
      for (int b = 1; b < c; ++b) {
        for (int a = 0; a < b; ++a) quads.push_back({a, b, c, d});
      }
    }
  }
  return quads;
}

// The pattern of four pattern spots (indices into `pattern_spots`), when its edges fit the
// database's limits.
std::optional<ImagePattern> imagePattern(const std::array<int, 4>& quad, const std::vector<int>& pattern_spots,
                                         const std::vector<Eigen::Vector3d>& bearings, const Frame& frame) {
  ImagePattern image{{pattern_spots[quad[0]], pattern_spots[quad[1]], pattern_spots[quad[2]], pattern_spots[quad[3]]},
                     {bearings[quad[0]], bearings[quad[1]], bearings[quad[2]], bearings[quad[3]]},
                     {},
                     {}};
  image.edges = sortedEdges(image.bearings);
  if (image.edges[5] > frame.options.max_pattern_edge_deg * kDegToRad ||
      image.edges[0] < frame.options.min_pattern_edge_deg * kDegToRad) {
    return std::nullopt;
  }
  image.centre = Eigen::Vector2d::Zero();
  for (int s : image.spots) image.centre += Eigen::Vector2d(frame.spots.spots[s].x_px, frame.spots.spots[s].y_px) / 4.0;
  return image;
}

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

// How far a pattern search may go, and which focal scales it leaves out (those an earlier search
// of the same frame tried already).
struct SearchBudget {
  int max_hypotheses = 0;
  double skip_scales_within = -1.0;  // |scale - 1| at or below this: not tried again
};

struct SearchOutcome {
  std::optional<Verified> verified;
  bool budget_spent = false;
};

// Patterns of the brightest spots against the database, each catalog candidate a hypothesis
// verified in full, until one holds or the budget is spent.
SearchOutcome firstVerifiedHypothesis(const std::vector<int>& pattern_spots, const Frame& frame,
                                      const PatternDatabase& database, const SearchBudget& budget) {
  std::vector<Eigen::Vector3d> bearings;
  for (int index : pattern_spots) {
    const Spot& spot = frame.spots.spots[index];
    bearings.push_back(bearingFromPixel(frame.nominal, {spot.x_px, spot.y_px}));
  }
  std::vector<std::uint32_t> candidates;
  int hypotheses = 0;  // verified in full (the expensive step)
  long lookups = 0;    // candidate patterns looked at
  for (const auto& quad : brightestFirstQuads(static_cast<int>(pattern_spots.size()))) {
    const auto image = imagePattern(quad, pattern_spots, bearings, frame);
    if (!image) continue;
    std::array<double, 5> ratios;
    for (int r = 0; r < 5; ++r) ratios[r] = image->edges[r] / image->edges[5];
    database.lookup(ratios, candidates);
    for (std::uint32_t candidate : candidates) {
      if (hypotheses >= budget.max_hypotheses || ++lookups > 50L * budget.max_hypotheses) return {std::nullopt, true};
      const auto model = hypothesisFrom(*image, database.pattern(candidate), frame);
      if (!model) continue;
      if (std::abs(frame.nominal.focal_mm / model->camera.focal_mm - 1.0) <= budget.skip_scales_within) continue;
      ++hypotheses;
      Verified verified = verify(*model, image->centre, frame);
      if (!verified.ok) continue;
      Verified grown = grownOutwards(verified, image->centre, frame);
      if (grown.ok) return {std::move(grown), false};
    }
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
  const SearchOutcome outcome = firstVerifiedHypothesis(pattern_spots, frame, database, {options.max_hypotheses});
  if (outcome.verified) {
    recordSolution(attempt.id, *outcome.verified, frame);
    return attempt;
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
  const std::vector<int> pattern_spots = patternSpots(spots, options.brightest_spots);
  const SpotGrid grid(spots, 32);
  const Frame frame{spots, grid, catalog, nominal, options};
  Attempt attempt = refusedUpFront(spots, static_cast<int>(pattern_spots.size()), frame, database)
                        .value_or(Attempt{});
  if (attempt.id.reason.empty()) attempt = searchPatterns(pattern_spots, frame, database);
  attempt.id.image = spots.image;
  attempt.id.nominal_camera = nominal;
  attempt.id.star_catalog = catalog.description();
  attempt.id.epoch_year = catalog.epochYear();
  attempt.id.width_px = spots.width_px;
  attempt.id.height_px = spots.height_px;
  attempt.id.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_time).count();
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
  const std::vector<int> pattern_spots = patternSpots(spots, options.brightest_spots);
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
  const double width_deg = fieldOfView(nominal).width_deg;
  options.max_pattern_edge_deg = std::round(kImagePatternEdgeOfField * width_deg * 1000.0) / 1000.0;
  if (patternNeighboursFor(catalog) > 0) {
    options.min_pattern_edge_deg = std::round(kDeepImageMinEdgeOfField * width_deg * 1000.0) / 1000.0;
  }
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

}  // namespace starcal
