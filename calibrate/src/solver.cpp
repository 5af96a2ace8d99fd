// The fit: Gauss-Newton over the pair equations, with Huber weights, the checks that the data
// determine the free parameters, and the sandwich covariance of the estimate.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <optional>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "pair_model.hpp"
#include "pair_system.hpp"
#include "star_selection.hpp"
#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

using calib::kSlots;
using calib::Matrix;
using calib::PairSystem;
using calib::selectStars;
using calib::Vector;
using calib::withParameters;

// Slots (in the model's layout) of the parameters the options free: f always; the principal point
// unless held; the joint model's radial terms (q1, or k1, up to the third) and, for
// Brown-Conrady, its decentering p1, p2, unless held; any other term of the model freed by name.
std::vector<int> freeParameters(const CalibrationOptions& options, DistortionModel model) {
  std::vector<CameraParameter> candidates = {CameraParameter::kFocal, CameraParameter::kCx, CameraParameter::kCy};
  if (options.model == CalibrationModel::kJoint) {
    const bool brown = model == DistortionModel::kBrownConrady;
    const CameraParameter radial[] = {CameraParameter::kQ1, CameraParameter::kQ2, CameraParameter::kQ3};
    const CameraParameter k_terms[] = {CameraParameter::kK1, CameraParameter::kK2, CameraParameter::kK3};
    const CameraParameter* terms = model == DistortionModel::kRadial ? radial : k_terms;
    // A fisheye frees k1 and k2 at least: over a wide fisheye's field k1 alone can all but cancel
    // a lens's k2 and be dropped as noise, leaving the fit of f to both.
    const int least = model == DistortionModel::kFisheye ? 2 : 1;
    candidates.insert(candidates.end(), terms, terms + std::clamp(options.distortion_terms, least, 3));
    if (brown) candidates.insert(candidates.end(), {CameraParameter::kP1, CameraParameter::kP2});
    for (CameraParameter p : parametersOfModel(model)) {
      const bool listed = std::find(candidates.begin(), candidates.end(), p) != candidates.end();
      if (!listed && options.kept_free.has(p)) candidates.push_back(p);
    }
  }
  std::vector<int> free;
  for (CameraParameter p : parametersOfModel(model)) {  // in the layout's order
    const bool candidate = std::find(candidates.begin(), candidates.end(), p) != candidates.end();
    if (candidate && (p == CameraParameter::kFocal || !options.held.has(p))) free.push_back(slotOf(model, p));
  }
  return free;
}

// Where the fit starts, and so what a parameter it does not fit keeps: the nominal camera's value
// (a user's nominal q1 survives --hold q1). The paper's model has no distortion (eqs. 1-6): its
// distortion terms are 0 whatever the nominal camera says.
template <DistortionModel M>
Vector<kSlots<M>> startingParameters(const CameraModel& nominal, CalibrationModel model) {
  const bool with_distortion = model == CalibrationModel::kJoint;
  Vector<kSlots<M>> theta = calib::parametersOf<M>(nominal);
  const auto layout = parametersOfModel(M);
  for (int k = 0; k < kSlots<M>; ++k) {
    if (!with_distortion && groupOf(layout[k]) == ParameterGroup::kDistortion) theta[k] = 0.0;
  }
  return theta;
}

// The camera before the calibration as the identifications found it: the nominal camera with the
// focal length they measured (the median over the frames), so that the residual "before" is that
// of the field found, not of a rough guess of it.
template <DistortionModel M>
Vector<kSlots<M>> foundFieldParameters(const CameraModel& nominal, CalibrationModel model, const std::vector<CalibrationFrame>& frames) {
  std::vector<double> scales;
  for (const auto& frame : frames) scales.push_back(frame.identified_focal_scale);
  Vector<kSlots<M>> theta = startingParameters<M>(nominal, model);
  if (scales.empty()) return theta;
  std::nth_element(scales.begin(), scales.begin() + scales.size() / 2, scales.end());
  double median = scales[scales.size() / 2];
  if (scales.size() % 2 == 0) median = 0.5 * (median + *std::max_element(scales.begin(), scales.begin() + scales.size() / 2));
  theta[indexOf(CameraParameter::kFocal)] *= median;
  return theta;
}

// Too few distinct stars or pairs determine nothing: said before any iteration.
void requireEnoughData(const std::vector<CalibrationFrame>& frames, const CalibrationResult& result, const std::string& what) {
  std::vector<StarId> distinct;
  for (const auto& f : frames) {
    for (const auto& star : f.stars) distinct.push_back(star.catalog_id);
  }
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (!frames.empty() && distinct.size() < 3) {
    throw NoSolutionError(what + ": degenerate geometry, the selection holds only " + std::to_string(distinct.size()) +
                          " distinct stars (" + std::to_string(result.pairs) + " pairs of the same stars in " +
                          std::to_string(result.frames) + " frames cannot separate f, cx and cy)");
  }
  const int n_free = static_cast<int>(result.parameters.size());
  if (result.pairs < 3 * n_free) {
    throw NoSolutionError(what + ": only " + std::to_string(result.pairs) + " star pairs in " + std::to_string(result.frames) +
                          " frames, too few to determine " + std::to_string(n_free) + " parameters");
  }
}

// Degenerate geometry shows as a (near-)singular normal matrix once it is scaled to unit
// diagonal: e.g. one star pair seen 100 times fixes one combination of f, cx, cy only.
void requireWellConditioned(const Eigen::MatrixXd& normal, const CalibrationResult& result, const std::string& what) {
  const Eigen::VectorXd scale = normal.diagonal().cwiseSqrt();
  if ((scale.array() <= 0.0).any()) throw NoSolutionError(what + ": the star positions carry no information on some parameters");
  const Eigen::MatrixXd scaled = scale.cwiseInverse().asDiagonal() * normal * scale.cwiseInverse().asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(scaled);
  const double ratio = eigen.eigenvalues().minCoeff() / eigen.eigenvalues().maxCoeff();
  if (!(ratio > 1e-8)) {
    throw NoSolutionError(what + ": degenerate geometry (" + std::to_string(result.pairs) + " pairs from " +
                          std::to_string(result.stars) + " star images cannot separate " +
                          std::to_string(result.parameters.size()) + " parameters; normal-matrix conditioning " +
                          std::to_string(ratio) + ")");
  }
}

// Covariance of the free parameters. Pairs that share a star are not independent (a frame of n
// stars gives n(n-1)/2 pairs from only 2n measured coordinates), so the formal sigma^2 (J^T J)^-1
// is several times too small (6-7x on the he2016 experiment). The dyadic sandwich treats every
// two pairs that share a star as correlated, and the same catalog star in several frames as one
// (its catalog position error is common to them): A^-1 M A^-1 with
// M = sum_k S_k S_k^T - sum_pairs s s^T, s = w r dR/dtheta of a pair, S_k the sum of s over the
// pairs of catalog star k, and A = sum psi'(r) g g^T the slope of the Huber estimating equation
// (the pairs the fit down-weights count in M by their bounded influence, not in A).
// M is a difference, and with few stars a weakly determined direction can come out negative
// (correlations beyond 1): such eigenvalues are set to zero, as Cameron, Gelbach & Miller (2011)
// do for multi-way clustering, and the count is returned so that the quality says so.
struct Covariance {
  Eigen::MatrixXd matrix;
  int negative_eigenvalues = 0;
};
template <int N>
Covariance parameterCovariance(const Eigen::MatrixXd& normal, const Matrix<N>& dyadic, const std::vector<int>& free) {
  const int n_free = static_cast<int>(free.size());
  Eigen::MatrixXd meat(n_free, n_free);
  for (int a = 0; a < n_free; ++a) {
    for (int b = 0; b < n_free; ++b) meat(a, b) = dyadic(free[a], free[b]);
  }
  const Eigen::MatrixXd inverse = normal.inverse();
  Covariance out{inverse * meat * inverse};
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(out.matrix);
  Eigen::VectorXd values = eigen.eigenvalues();
  for (Eigen::Index k = 0; k < values.size(); ++k) {
    if (values[k] < 0.0) {
      values[k] = 0.0;
      ++out.negative_eigenvalues;
    }
  }
  if (out.negative_eigenvalues > 0) out.matrix = eigen.eigenvectors() * values.asDiagonal() * eigen.eigenvectors().transpose();
  return out;
}

// Gauss-Newton from the nominal camera, with Huber weights from the second iteration on. The
// robust scale returned is the one the last step ended with: the final weights. The first step's
// star directions, at the nominal camera, also give the RMS angle error before the fit.
template <int N>
struct Solution {
  Vector<N> theta;
  double robust_scale = 0.0;
};
template <DistortionModel M>
Solution<kSlots<M>> solve(const PairSystem<M>& system, const CameraModel& nominal, const std::vector<int>& free,
                          const CalibrationOptions& options, CalibrationResult& result, const std::string& what) {
  Vector<kSlots<M>> theta = startingParameters<M>(nominal, options.model);
  const int n_free = static_cast<int>(free.size());
  double robust_scale = 0.0;
  // While the median moves by more than its window (the first steps), the residuals are kept so
  // that it is selected from them without another pass; a median found in its window predicts
  // that the next one will be too.
  bool median_moving = true;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    const bool median_needed = options.robust && iteration >= 1;
    const typename PairSystem<M>::Linearised step = system.linearise(theta, robust_scale, robust_scale / kMadToSigma, median_needed && median_moving);
    if (iteration == 0) {
      requireWellConditioned(step.normal, result, what);
    }
    const Eigen::VectorXd delta = -step.normal.ldlt().solve(step.rhs);
    if (!delta.allFinite()) throw NoSolutionError(what + ": the least-squares step is not finite");
    // The next step's weights come from the residuals this step was linearised at.
    if (median_needed) {
      robust_scale = kMadToSigma * system.medianAbsoluteResidual(step);
      median_moving = !step.median_abs_residual.has_value();
    }
    for (int a = 0; a < n_free; ++a) theta[free[a]] += delta[a];
    result.iterations = iteration + 1;
    if (!(theta[0] > 0.5 * nominal.focal_mm && theta[0] < 2.0 * nominal.focal_mm) || !std::isfinite(theta[0])) {
      throw NoSolutionError(what + ": diverged (focal length " + std::to_string(theta[0]) + " mm)");
    }
    const bool small = std::abs(delta[0]) < 1e-9 && (n_free < 3 || delta.segment(1, std::min(2, n_free - 1)).norm() < 1e-9);
    if (small && iteration >= 2) break;
    if (iteration == options.max_iterations - 1) throw NoSolutionError(what + ": did not converge");
  }
  return {theta, robust_scale};
}

template <int N>
void setEstimate(const Covariance& estimated, const Vector<N>& theta, const std::vector<int>& free, CalibrationResult& result) {
  const Eigen::MatrixXd& covariance = estimated.matrix;
  result.covariance_negative_eigenvalues = estimated.negative_eigenvalues;
  const int n_free = static_cast<int>(free.size());
  result.standard_errors_method = "dyadic sandwich: pairs that share a star, in any frame, are correlated; Huber-bounded pairs by their influence";
  result.values.resize(n_free);
  result.standard_errors.resize(n_free);
  result.correlations.resize(n_free, n_free);
  for (int a = 0; a < n_free; ++a) {
    result.values[a] = theta[free[a]];
    result.standard_errors[a] = std::sqrt(covariance(a, a));
    for (int b = 0; b < n_free; ++b) {
      const double scale = std::sqrt(covariance(a, a) * covariance(b, b));
      result.correlations(a, b) = scale > 0.0 ? covariance(a, b) / scale : (a == b ? 1.0 : 0.0);
    }
  }
}

}  // namespace

namespace {

// sqrt(2) x the RMS of the frames' position residuals (per axis), as an angle at the nominal
// pixel scale: a pair's angle error sums two stars' errors along the pair. 0 when a frame does
// not say (identifications written before the residual was recorded).
double expectedPairRmsArcsec(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal) {
  double sum = 0.0;
  for (const auto& frame : frames) {
    if (!(frame.residual_rms_px > 0.0)) return 0.0;
    sum += frame.residual_rms_px * frame.residual_rms_px;
  }
  if (frames.empty()) return 0.0;
  const double pixel_arcsec = nominal.pitch_mm / nominal.focal_mm * kRadToArcsec;
  return std::sqrt(2.0 * sum / static_cast<double>(frames.size())) * pixel_arcsec;
}

}  // namespace

namespace {

// The fit itself, in camera model M's layout, once the stars are selected.
template <DistortionModel M>
void fitModel(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal, const CalibrationOptions& options,
              const std::vector<int>& free, const std::string& what, CalibrationResult& result) {
  const PairSystem<M> system(frames, nominal, free, options.pair_values_kept_at_most);
  const auto [theta, robust_scale] = solve<M>(system, nominal, free, options, result, what);
  result.rms_before_arcsec = system.angleErrorRms(foundFieldParameters<M>(nominal, options.model, frames));
  typename PairSystem<M>::AfterFit after = system.afterFit(theta, robust_scale);
  setEstimate(parameterCovariance(after.bread, after.dyadic, free), theta, free, result);
  result.information = after.bread;
  result.camera = withParameters<M>(nominal, theta);
  result.rms_after_arcsec = after.rms_arcsec;
  result.robust_sigma_after_arcsec = after.robust_sigma_arcsec;
  result.outliers = std::move(after.outliers);
}

// The model a fit is in: the one the options name; else Brown-Conrady when they hold or free a
// term only it has (--free p1); else the nominal camera's. A term named that the model lacks is
// refused, never silently left out.
DistortionModel fittedModelOf(const CameraModel& nominal, const CalibrationOptions& options) {
  const unsigned named = options.held.bits | options.kept_free.bits;
  auto names_a_term_missing_from = [&](DistortionModel model) -> std::optional<CameraParameter> {
    for (const CameraParameterInfo& info : kCameraParameters) {
      if ((named >> indexOf(info.parameter) & 1u) && slotOf(model, info.parameter) < 0) return info.parameter;
    }
    return std::nullopt;
  };
  DistortionModel model = nominal.distortion_model;
  if (options.distortion_model) {
    model = *options.distortion_model;
  } else if (names_a_term_missing_from(model) && !names_a_term_missing_from(DistortionModel::kBrownConrady)) {
    model = DistortionModel::kBrownConrady;
  }
  if (const auto missing = names_a_term_missing_from(model)) {
    std::string terms;
    for (CameraParameter p : parametersOfModel(model)) terms += (terms.empty() ? "" : ", ") + std::string(kCameraParameters[indexOf(p)].short_name);
    throw InputError(std::string("hold/free: ") + parameterName(*missing) + " is not a term of the " + distortionModelName(model) +
                     " model (its terms: " + terms + ")");
  }
  return model;
}

// The camera the fit starts from: the nominal one, in the model fitted, with the frames' parity
// (frames of both parities are of two different optical paths, and refused).
CameraModel startingCamera(const std::vector<CalibrationFrame>& frames, const CameraModel& given, const CalibrationOptions& options) {
  const DistortionModel fitted = fittedModelOf(given, options);
  if (isPinhole(fitted) != isPinhole(given.distortion_model)) {
    throw InputError(std::string("the ") + distortionModelName(fitted) + " model cannot be fitted from a " + distortionModelName(given.distortion_model) +
                     " nominal camera: a pinhole lens (f tan(theta)) and a fisheye (f theta) image the sky differently; give the camera "
                     "as the lens it is (a sensor file's distortion.model)");
  }
  CameraModel nominal = withDistortionModel(given, fitted);
  for (const CalibrationFrame& frame : frames) {
    if (frame.parity != frames.front().parity) {
      throw InputError(frames.front().name + " and " + frame.name +
                       " are of opposite parities (one a mirror image of the other's camera): calibrate them separately");
    }
  }
  if (!frames.empty()) nominal.parity = frames.front().parity;
  return nominal;
}

}  // namespace

CalibrationResult calibrate(const std::vector<CalibrationFrame>& input_frames, const CameraModel& given_nominal,
                            const CalibrationOptions& options) {
  const CameraModel nominal = startingCamera(input_frames, given_nominal, options);
  const DistortionModel fitted_model = nominal.distortion_model;
  CalibrationResult result;
  result.model = options.model;
  result.selection = options.selection;
  const double beta = betaMaxRad(options.q1_for_beta, nominal.focal_mm, options.epsilon_mm);
  result.beta_max_deg = beta * kRadToDeg;
  const std::vector<CalibrationFrame> frames = selectStars(input_frames, nominal, options, beta);
  const std::vector<int> free = freeParameters(options, fitted_model);
  for (int slot : free) result.parameters.push_back(parametersOfModel(fitted_model)[slot]);
  result.frames = static_cast<int>(frames.size());
  result.sky = skyOfFrames(input_frames, options.sky_model);
  for (const auto& f : frames) {
    result.stars += static_cast<int>(f.stars.size());
    result.pairs += static_cast<int>(f.stars.size() * (f.stars.size() - 1) / 2);
  }
  const std::string lens = fitted_model == DistortionModel::kRadial || options.model == CalibrationModel::kPaper
                               ? ""
                               : std::string(" (") + distortionModelName(fitted_model) + ")";
  const std::string what = toString(options.model) + " model" + lens + ", " + toString(options.selection) + " stars";
  requireEnoughData(frames, result, what);

  if (fitted_model == DistortionModel::kBrownConrady) {
    fitModel<DistortionModel::kBrownConrady>(frames, nominal, options, free, what, result);
  } else if (fitted_model == DistortionModel::kFisheye) {
    fitModel<DistortionModel::kFisheye>(frames, nominal, options, free, what, result);
  } else {
    fitModel<DistortionModel::kRadial>(frames, nominal, options, free, what, result);
  }
  result.rms_expected_arcsec = expectedPairRmsArcsec(frames, nominal);
  return result;
}

}  // namespace starcal
