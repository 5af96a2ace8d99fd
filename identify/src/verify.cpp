// Verification of a pattern hypothesis: see verify.hpp.
#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "starcal/identify.hpp"

#include "verify.hpp"

namespace starcal::verification {
namespace {

Eigen::Matrix3d smallRotation(const Eigen::Vector3d& angles) {
  const double angle = angles.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, angles / angle).toRotationMatrix();
}

// The fit's parameter vector: three small rotation angles, then camera parameters (core's
// CameraParameter names) in the order the data can carry them: f, the model's first radial term
// (q1, or the normalised k1 of Brown-Conrady, = q1 f^2, and of the fisheye), then the principal
// point, and for a fisheye its second term k2 (a wide fisheye's corners lie where k1 alone
// cannot follow a real lens).
constexpr int kRotationAngles = 3;
constexpr CameraParameter kFittedCameraParameters[] = {CameraParameter::kFocal, CameraParameter::kQ1, CameraParameter::kCx,
                                                       CameraParameter::kCy, CameraParameter::kK2};
// Finite-difference steps of each entry (rad, then the camera parameters' units).
constexpr double kJacobianSteps[kRotationAngles + std::size(kFittedCameraParameters)] = {1e-6, 1e-6, 1e-6, 1e-4,
                                                                                          1e-7, 1e-4, 1e-4, 1e-5};

CameraParameter fittedParameter(const CameraModel& camera, Eigen::Index k) {
  const CameraParameter p = kFittedCameraParameters[k - kRotationAngles];
  const bool radial = camera.distortion_model == DistortionModel::kRadial;
  return !radial && p == CameraParameter::kQ1 ? CameraParameter::kK1 : p;  // Brown-Conrady's or the fisheye's k1
}
double jacobianStep(const CameraModel& camera, int k) {
  const bool normalised_term = k >= kRotationAngles && fittedParameter(camera, k) == CameraParameter::kK1;
  return normalised_term ? kJacobianSteps[k] * camera.focal_mm * camera.focal_mm : kJacobianSteps[k];
}

// Which camera parameters the data can carry: few stars fit attitude and focal length only.
enum FreeParameters { kAttitudeFocal = 4, kWithDistortion = 5, kWithPrincipalPoint = 7, kWithFisheyeK2 = 8 };

static_assert(kWithFisheyeK2 == kRotationAngles + std::size(kFittedCameraParameters));

// The parameters of a fit with the principal point free: for a fisheye with its k2 too.
int withPrincipalPoint(const Frame& frame) { return isPinhole(frame.nominal.distortion_model) ? kWithPrincipalPoint : kWithFisheyeK2; }

int freeParametersFor(std::size_t pairs) { return pairs >= 8 ? kWithDistortion : kAttitudeFocal; }

Model applyStep(const Model& model, const Eigen::VectorXd& step) {
  Model out = model;
  out.rotation = smallRotation(step.head<kRotationAngles>()) * model.rotation;
  for (Eigen::Index k = kRotationAngles; k < step.size(); ++k) {
    const CameraParameter p = fittedParameter(model.camera, k);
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
  Eigen::VectorXd r0, r1;
  for (int iteration = 0; iteration < 6; ++iteration) {
    if (!residuals(out.model, pairs, frame, r0)) return out;
    Eigen::MatrixXd jacobian(r0.size(), free_parameters);
    for (int p = 0; p < free_parameters; ++p) {
      Eigen::VectorXd step = Eigen::VectorXd::Zero(free_parameters);
      step[p] = jacobianStep(out.model.camera, p);
      if (!residuals(applyStep(out.model, step), pairs, frame, r1)) return out;
      jacobian.col(p) = (r1 - r0) / step[p];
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

// Each pair's residual length (px) from the residual vector (x, y per pair).
std::vector<double> residualLengths(const Eigen::VectorXd& r) {
  std::vector<double> lengths;
  for (Eigen::Index i = 0; i + 1 < r.size(); i += 2) lengths.push_back(std::hypot(r[i], r[i + 1]));
  return lengths;
}

double median(std::vector<double> values) {
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// A spot that sits within the tolerance of a prediction by chance (a neighbour, a false spot)
// stands out against the fit of all the others.
std::vector<Pair> withoutStandouts(const std::vector<Pair>& pairs, const Eigen::VectorXd& r) {
  const std::vector<double> norms = residualLengths(r);
  const double limit = std::max(1.0, 5.0 * median(norms));
  std::vector<Pair> kept;
  for (std::size_t i = 0; i < norms.size(); ++i) {
    if (norms[i] <= limit) kept.push_back(pairs[i]);
  }
  return kept;
}

// The stars a tracked hypothesis is made from (a pair, by TRIAD).
constexpr int kTrackedPairStars = 2;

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
// the attitude is wrong and the spots lie at random, `given` of them being no evidence (the
// hypothesis was made from them).
double chanceOfMatches(const Frame& frame, int predicted, int matched, double tolerance_px, int given) {
  const double area = static_cast<double>(frame.spots.width_px) * frame.spots.height_px;
  const double p = std::min(1.0, frame.spots.spots.size() * kPi * tolerance_px * tolerance_px / area);
  return std::exp(logBinomialTail(predicted - given, matched - given, p));
}
// The same for a pattern's hypothesis: its four stars are no evidence, nor is one more star per
// camera parameter fitted beyond the attitude and focal length.
double falseMatchProbability(const Frame& frame, int predicted, int matched, double tolerance_px, int free_parameters) {
  return chanceOfMatches(frame, predicted, matched, tolerance_px, 4 + (free_parameters - kAttitudeFocal));
}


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
  const Refined free = refine(v.model, v.pairs, frame, withPrincipalPoint(frame));
  Eigen::VectorXd r;
  if (!residuals(free.model, v.pairs, frame, r)) return;
  const double dof = std::max<double>(1.0, static_cast<double>(r.size() - withPrincipalPoint(frame)));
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
  return distortionFractionAt(camera, half_diagonal_mm) <= frame.options.max_corner_distortion;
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

// The camera refitted to `pairs` from v's, taken with them when every star still images: true
// when v holds the refit.
bool adoptRefit(Verified& v, std::vector<Pair> pairs, const Frame& frame, int free_parameters) {
  const Model refitted = refine(v.model, pairs, frame, free_parameters).model;
  Eigen::VectorXd r;
  if (!residuals(refitted, pairs, frame, r)) return false;
  v.model = refitted;
  v.pairs = std::move(pairs);
  v.rms_px = rmsPx(r);
  return true;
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
  adoptRefit(v, std::move(kept), frame, free_parameters);
}

// The median of the pairs' residual lengths under `model` (-1 when a star falls off the camera).
double medianResidualPx(const Model& model, const std::vector<Pair>& pairs, const Frame& frame) {
  Eigen::VectorXd r;
  if (pairs.empty() || !residuals(model, pairs, frame, r)) return -1.0;
  return median(residualLengths(r));
}

// A wrong match near the edge, where the fit has few other stars, bends the fit towards itself:
// its own residual shrinks (2.3 px for a spot 5.6 px from its star, in 10 000 frames with 40 %
// of the spots dropped) and every right match's grows, so that it no longer stands out. Each of
// the few largest residuals is judged against a fit of the others alone, with the principal
// point free where they are enough to carry it (held 10 px off, it alone leaves them 0.5 px).
// The match is wrong when that fit would not have matched it (beyond the tolerance and far out
// of its scatter) and the others agree far better without it. A right star where the fit
// extrapolates (a corner of a real lens left near 1 px, cedar_tree.jpg) may lie 6 px from the
// others' fit, but leaving it out does not make the others agree: it stays.
// True when it removed one.
bool dropMatchesTheFitBentTowards(Verified& v, const Frame& frame, int free_parameters, double tolerance_px) {
  constexpr std::size_t kJudged = 3;     // the largest residuals: a bending match is among them
  constexpr double kOutOfScatter = 8.0;  // times the others' median residual in their own fit
  constexpr double kAgreeBetter = 3.0;   // the others' median residual, with it over without it
  if (v.pairs.size() < static_cast<std::size_t>(free_parameters) + 6) return false;  // too few to judge one by the rest
  Eigen::VectorXd r;
  if (!residuals(v.model, v.pairs, frame, r)) return false;
  const std::vector<double> lengths = residualLengths(r);
  std::vector<std::size_t> largest(v.pairs.size());
  std::iota(largest.begin(), largest.end(), 0);
  std::sort(largest.begin(), largest.end(), [&](std::size_t a, std::size_t b) { return lengths[a] > lengths[b]; });
  // A match's residual in the fit is its left-out residual shrunk by its leverage (1 - h, h below
  // a half but where a star alone holds a parameter): a match that the others' fit would put
  // beyond the tolerance shows at least half of it here. Most fits have none, and cost nothing.
  if (lengths[largest.front()] < 0.5 * tolerance_px) return false;
  const bool principal_point_carried = v.pairs.size() > 12 && frame.options.max_principal_point_error_px > 0.0;
  const int free = principal_point_carried ? withPrincipalPoint(frame) : free_parameters;
  const Model with_all = refine(v.model, v.pairs, frame, free).model;
  std::size_t worst = v.pairs.size();
  double worst_distance = 0.0;
  for (std::size_t k = 0; k < std::min(kJudged, largest.size()); ++k) {
    std::vector<Pair> others = v.pairs;
    others.erase(others.begin() + static_cast<std::ptrdiff_t>(largest[k]));
    const Model without = refine(v.model, others, frame, free).model;
    const double scatter_without = medianResidualPx(without, others, frame);
    const double scatter_with = medianResidualPx(with_all, others, frame);
    Eigen::VectorXd alone;
    if (scatter_without < 0.0 || scatter_with < 0.0 || !residuals(without, {v.pairs[largest[k]]}, frame, alone)) continue;
    const bool out_of_reach = alone.norm() > std::max(tolerance_px, kOutOfScatter * scatter_without);
    const bool others_agree_without = scatter_with > kAgreeBetter * scatter_without;
    if (out_of_reach && others_agree_without && alone.norm() > worst_distance) worst_distance = alone.norm(), worst = largest[k];
  }
  if (worst == v.pairs.size()) return false;
  std::vector<Pair> kept = v.pairs;
  kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(worst));
  return adoptRefit(v, std::move(kept), frame, free_parameters);
}

// The tolerance of the last match, earned by the fit: the tighter it is, the less chance explains.
double earnedTolerancePx(double rms_px) { return std::clamp(4.0 * rms_px, 1.0, 2.5); }

}  // namespace

// Grows the match from the pattern outwards, refitting the camera as more stars join, then
// accepts the hypothesis only if the camera is plausible and chance cannot explain the matches.
Verified verify(Model model, const Eigen::Vector2d& pattern_centre, double pattern_radius_px, const Frame& frame) {
  struct Round {
    double reach_px, tolerance_px;
  };
  const double diagonal = std::hypot(frame.spots.width_px, frame.spots.height_px);
  const Round rounds[] = {{0.3 * diagonal, 10.0}, {0.6 * diagonal, 8.0}, {2.0 * diagonal, 5.0}, {2.0 * diagonal, 2.5}};
  Verified result;
  for (const Round& round : rounds) {
    const double reach_px = std::max(round.reach_px, pattern_radius_px + round.tolerance_px);
    std::vector<Pair> pairs = matchPredictions(model, frame, pattern_centre, reach_px, round.tolerance_px, &result.predicted);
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
  double tolerance = earnedTolerancePx(rmsPx(r));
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
      const Model refitted = refine(result.model, again, frame, withPrincipalPoint(frame)).model;
      if (residuals(refitted, again, frame, r)) {
        result.model = refitted;
        result.pairs = std::move(again);
        result.rms_px = rmsPx(r);
      }
    }
  }
  const int final_free = result.principal_point_fitted ? withPrincipalPoint(frame) : free;
  dropStandoutsOfTheFinalFit(result, frame, final_free);
  if (dropMatchesTheFitBentTowards(result, frame, final_free, tolerance)) {
    // Without it the fit is tighter: matched again at the tolerance it earns now, which the
    // chance of the match is then judged by (cedar_tree.jpg: 0.94 px -> 0.06 px, 2.5 -> 1 px).
    tolerance = earnedTolerancePx(result.rms_px);
    std::vector<Pair> again = withoutPhotometricMisfits(
        matchPredictions(result.model, frame, pattern_centre, 2.0 * diagonal, tolerance, &result.predicted), frame);
    const Model refitted = again.size() >= 4 ? refine(result.model, again, frame, final_free).model : result.model;
    if (again.size() >= 4 && residuals(refitted, again, frame, r)) {
      result.model = refitted;
      result.pairs = std::move(again);
      result.rms_px = rmsPx(r);
    }
  }
  const int matched = static_cast<int>(result.pairs.size());
  result.false_match_probability = falseMatchProbability(frame, result.predicted, matched, tolerance, final_free);
  const IdentifyOptions& options = frame.options;
  result.ok = matched >= options.min_matches && matched >= options.min_match_fraction * result.predicted &&
              result.rms_px < 1.5 && result.false_match_probability <= options.max_false_match_probability &&
              isPlausibleCamera(result.model.camera, frame) && staysInsideTheTolerance(result, pattern_centre, frame);
  return result;
}

Verified verifyTracked(Model model, const Frame& frame) {
  const double reach_px = 2.0 * std::hypot(frame.spots.width_px, frame.spots.height_px);
  const Eigen::Vector2d centre(0.5 * (frame.spots.width_px - 1), 0.5 * (frame.spots.height_px - 1));
  Verified result;
  // The camera is the frame before's, so the whole frame is matched at once, in a window for
  // the pair's attitude, and the attitude refitted to every star.
  constexpr double kPairAttitudeWindowPx = 5.0;
  result.pairs = matchPredictions(model, frame, centre, reach_px, kPairAttitudeWindowPx, &result.predicted);
  if (static_cast<int>(result.pairs.size()) < kFewestTrackedMatches) return result;
  model = refine(model, result.pairs, frame, kRotationAngles).model;
  Eigen::VectorXd r;
  if (!residuals(model, result.pairs, frame, r)) return result;
  const double tolerance = earnedTolerancePx(rmsPx(r));
  std::vector<Pair> pairs =
      withoutPhotometricMisfits(matchPredictions(model, frame, centre, reach_px, tolerance, &result.predicted), frame);
  if (static_cast<int>(pairs.size()) < kFewestTrackedMatches) return result;
  model = refine(model, pairs, frame, kRotationAngles).model;
  if (!residuals(model, pairs, frame, r)) return result;
  result.pairs = std::move(pairs);
  result.model = model;
  result.rms_px = rmsPx(r);
  const int matched = static_cast<int>(result.pairs.size());
  // The hypothesis came from a pair of stars, which set the three angles fitted: the rest are
  // the evidence.
  result.false_match_probability = chanceOfMatches(frame, result.predicted, matched, tolerance, kTrackedPairStars);
  const IdentifyOptions& options = frame.options;
  // Only the attitude was fitted: the camera is the one the frame before was accepted with, whose
  // plausibility its own verification established.
  result.ok = matched >= options.min_matches && matched >= options.min_match_fraction * result.predicted && result.rms_px < 1.5 &&
              result.false_match_probability <= options.max_false_match_probability;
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
  // Its matches reach the frame's edge now: the first round needs no pattern of its own.
  Verified grown = verify(model, pattern_centre, 0.0, frame);
  if (grown.pairs.size() <= accepted.pairs.size()) return accepted;  // nothing more to find: the fit stands
  if (grown.ok) return grown;
  // More stars fit a camera the checks refuse (a focal length beyond the tolerance, most often):
  // the accepted fit was held where it was by its own few matches, and is not an answer either.
  Verified refused = accepted;
  refused.ok = false;
  return refused;
}

}  // namespace starcal::verification
