// Which parameters a calibration fits: the policy that holds the principal point or the
// distortion when the data do not determine them, and falls back when a fit fails.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/camera.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

// A principal point known no better than 1 % of the detector diagonal (a lens centred by hand
// does as well) adds only its correlation with f and q1: the data do not determine it.
std::optional<std::string> principalPointUndetermined(const CalibrationResult& result, const CameraModel& nominal) {
  const double se_px = std::max(standardErrorOf(result, CameraParameter::kCx), standardErrorOf(result, CameraParameter::kCy)) / nominal.pitch_mm;
  const double limit_px = 0.01 * std::hypot(nominal.width_px, nominal.height_px);
  if (!(se_px > limit_px)) return std::nullopt;
  char text[160];
  std::snprintf(text, sizeof text, "its standard error would be %.1f px, more than 1 %% of the diagonal (%.1f px)", se_px,
                limit_px);
  return std::string(text);
}

// A distortion term smaller than twice its standard error is noise the fit would hand to f.
std::optional<std::string> distortionUndetermined(const CalibrationResult& result, const CalibrationOptions& options) {
  if (options.model != CalibrationModel::kJoint || options.distortion_terms != 1) return std::nullopt;
  // The model's first radial term (q1, or Brown-Conrady's k1): when it is noise, so is the rest.
  const CameraParameter first = result.camera.distortion_model == DistortionModel::kRadial ? CameraParameter::kQ1 : CameraParameter::kK1;
  const double value = parameterValue(result.camera, first), se = standardErrorOf(result, first);
  if (!(std::abs(value) < 2.0 * se)) return std::nullopt;
  char text[128];
  std::snprintf(text, sizeof text, "%s = %.3g is within twice its standard error (%.3g)", parameterName(first), value, se);
  return std::string(text);
}

// The principal-point parameters the policy may hold: those free and not kept free by request.
CameraParameterSet droppablePrincipalPoint(const CalibrationOptions& options) {
  CameraParameterSet droppable;
  for (CameraParameter p : parametersOfModel(DistortionModel::kRadial)) {
    if (groupOf(p) == ParameterGroup::kPrincipalPoint && !options.held.has(p) && !options.kept_free.has(p)) droppable.add(p);
  }
  return droppable;
}

bool distortionDroppable(const CalibrationOptions& options) {
  return options.model == CalibrationModel::kJoint && (options.kept_free.bits & parametersIn(ParameterGroup::kDistortion).bits) == 0;
}

CalibrationOptions holding(CalibrationOptions options, CameraParameterSet more) {
  options.held.bits |= more.bits;
  return options;
}

// The distortion held at zero is the paper's model (f, cx, cy).
CalibrationOptions withoutDistortion(CalibrationOptions options) {
  options.model = CalibrationModel::kPaper;
  return options;
}

// A fit that did not converge (or was degenerate) with everything free: fewer parameters, as
// calibrateWhatTheDataDetermine would hold them; rethrows when nothing may be dropped.
CalibrationResult calibrateWithFewer(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                     const CalibrationOptions& options, const NoSolutionError& first) {
  const CameraParameterSet principal_point = droppablePrincipalPoint(options);
  if (!principal_point.empty()) {
    try {
      CalibrationResult result = calibrate(frames, nominal, holding(options, principal_point));
      result.note = std::string("principal point fixed at its nominal value: ") + first.what();
      return result;
    } catch (const NoSolutionError&) {
      if (!distortionDroppable(options)) throw;
    }
  }
  if (!distortionDroppable(options)) throw first;
  CalibrationResult result = calibrate(frames, nominal, withoutDistortion(holding(options, principal_point)));
  result.note = std::string("focal length only (principal point and distortion fixed): ") + first.what();
  return result;
}

// The fit with the data's own choice of what to free (principal point, distortion), in the model
// the options name or the nominal camera's.
CalibrationResult fitWhatTheDataDetermine(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                          const CalibrationOptions& options);

}  // namespace

namespace {

// The data choose the lens model when nobody named one: the radial model unless Brown-Conrady's
// decentering is there. The test is Wald's on the terms it adds, p1 and p2, with the fit's own
// sandwich covariance (which counts pairs that share a star as correlated, and is robust to the
// odd bad match through the Huber weights), against Schwarz's penalty of ln n per term, n the
// measured star coordinates: the information criterion's threshold, without the pair residuals'
// correlation that a likelihood over pairs would ignore.
bool modelChoiceAsked(const CameraModel& nominal, const CalibrationOptions& options) {
  if (options.model != CalibrationModel::kJoint || options.distortion_model || nominal.distortion_model != DistortionModel::kRadial) {
    return false;
  }
  // Distortion terms named on request (--free q1, --hold p1) belong to one model: that model is
  // the choice.
  return ((options.held.bits | options.kept_free.bits) & parametersIn(ParameterGroup::kDistortion).bits) == 0;
}

CalibrationResult::ModelCandidate candidateOf(const CalibrationResult& r) {
  CalibrationResult::ModelCandidate c;
  c.model = distortionModelName(r.camera.distortion_model);
  c.parameters = static_cast<int>(r.parameters.size());
  c.robust_sigma_arcsec = r.robust_sigma_after_arcsec;
  c.rms_after_arcsec = r.rms_after_arcsec;
  return c;
}

// Wald's statistic of the decentering: p^T C^-1 p over (p1, p2), C their covariance.
double decenteringWald(const CalibrationResult& r) {
  int slot[2] = {-1, -1};
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    if (r.parameters[a] == CameraParameter::kP1) slot[0] = static_cast<int>(a);
    if (r.parameters[a] == CameraParameter::kP2) slot[1] = static_cast<int>(a);
  }
  if (slot[0] < 0 || slot[1] < 0) return 0.0;
  Eigen::Vector2d value;
  Eigen::Matrix2d covariance;
  for (int i = 0; i < 2; ++i) {
    value[i] = r.values[slot[i]];
    for (int j = 0; j < 2; ++j) covariance(i, j) = r.correlations(slot[i], slot[j]) * r.standard_errors[slot[i]] * r.standard_errors[slot[j]];
  }
  const double statistic = value.dot(covariance.ldlt().solve(value));
  return std::isfinite(statistic) ? statistic : 0.0;
}

bool principalPointFree(const CalibrationResult& r) {
  return std::find(r.parameters.begin(), r.parameters.end(), CameraParameter::kCx) != r.parameters.end() &&
         std::find(r.parameters.begin(), r.parameters.end(), CameraParameter::kCy) != r.parameters.end();
}

// To first order a principal point shift is a rotation plus part of p1's and p2's fields: with the
// principal point held, decentering terms would soak up its error and pass for a lens's.
constexpr const char* kHeldPrincipalPoint = "not tried: with the principal point held, p1 and p2 would take up its error";

CalibrationResult chooseTheModel(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal, const CalibrationOptions& options,
                                 CalibrationResult radial) {
  const double n = 2.0 * radial.stars;
  CalibrationResult::ModelChoice choice;
  choice.candidates.push_back(candidateOf(radial));
  CalibrationOptions brown_options = options;
  brown_options.distortion_model = DistortionModel::kBrownConrady;
  std::optional<CalibrationResult> brown;
  if (!principalPointFree(radial)) {
    choice.candidates.push_back({"brown_conrady", 0, 0.0, 0.0, kHeldPrincipalPoint});
  } else {
    try {
      brown = fitWhatTheDataDetermine(frames, nominal, brown_options);
      if (principalPointFree(*brown)) {
        choice.candidates.push_back(candidateOf(*brown));
      } else {
        choice.candidates.push_back({"brown_conrady", 0, 0.0, 0.0, std::string(kHeldPrincipalPoint) + " (" + brown->note + ")"});
        brown.reset();
      }
    } catch (const NoSolutionError& error) {
      choice.candidates.push_back({"brown_conrady", 0, 0.0, 0.0, std::string("not determined: ") + error.what()});
    }
  }
  char text[320];
  if (brown) {
    choice.statistic = decenteringWald(*brown);
    choice.threshold = 2.0 * std::log(n);
  }
  const bool brown_wins = brown && choice.statistic > choice.threshold;
  if (!brown) {
    choice.reason = "brown_conrady " + choice.candidates[1].refused;
  } else {
    std::snprintf(text, sizeof text, "p1, p2 differ from 0 by a Wald statistic of %.1f, %s 2 ln n = %.1f (robust residual %.3f\" against radial's %.3f\")",
                  choice.statistic, brown_wins ? "above" : "not above", choice.threshold, brown->robust_sigma_after_arcsec,
                  radial.robust_sigma_after_arcsec);
    choice.reason = text;
  }
  CalibrationResult chosen = brown_wins ? std::move(*brown) : std::move(radial);
  choice.chosen = distortionModelName(chosen.camera.distortion_model);
  chosen.model_choice = std::move(choice);
  return chosen;
}

}  // namespace

CalibrationResult calibrateWhatTheDataDetermine(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                                const CalibrationOptions& options) {
  CalibrationResult result = fitWhatTheDataDetermine(frames, nominal, options);
  if (!modelChoiceAsked(nominal, options) || result.model != CalibrationModel::kJoint) return result;
  return chooseTheModel(frames, nominal, options, std::move(result));
}

namespace {

CalibrationResult fitWhatTheDataDetermine(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                          const CalibrationOptions& options) {
  try {
    CalibrationResult result = calibrate(frames, nominal, options);
    CalibrationOptions fewer = options;
    std::string note;
    const CameraParameterSet principal_point = droppablePrincipalPoint(options);
    if (!principal_point.empty()) {
      if (const auto why = principalPointUndetermined(result, nominal)) {
        fewer = holding(fewer, principal_point);
        note = "principal point held at its nominal value: " + *why;
        result = calibrate(frames, nominal, fewer);
      }
    }
    if (distortionDroppable(options)) {
      if (const auto why = distortionUndetermined(result, options)) {
        fewer = withoutDistortion(fewer);
        note += std::string(note.empty() ? "" : "; ") + "distortion held at zero: " + *why;
        result = calibrate(frames, nominal, fewer);
      }
    }
    result.note = note;
    return result;
  } catch (const NoSolutionError& first) {
    return calibrateWithFewer(frames, nominal, options, first);
  }
}

}  // namespace

void validate(const CalibrationOptions& options) {
  if (options.distortion_terms < 1 || options.distortion_terms > kMostDistortionTerms) {
    std::string choices = "1";
    for (int n = 2; n <= kMostDistortionTerms; ++n) choices += (n == kMostDistortionTerms ? " or " : ", ") + std::to_string(n);
    throw InputError("distortion_terms: must be " + choices);
  }
  if (!(options.epsilon_mm > 0.0 && std::isfinite(options.epsilon_mm))) throw InputError("epsilon_mm: must be a positive number (mm)");
  if (!(options.gamma_deg > 0.0 && std::isfinite(options.gamma_deg))) throw InputError("gamma_deg: must be a positive number (deg)");
  for (const auto& [set, option] : {std::pair{options.held, "hold"}, std::pair{options.kept_free, "free"}}) {
    if (set.has(CameraParameter::kFocal)) throw UsageError(std::string(option) + ": f cannot be held or freed: it is always fitted");
  }
  if (options.held.bits & options.kept_free.bits) throw UsageError("hold and free name the same parameter");
}

CalibrationResult calibrateWithPolicy(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                      const CalibrationOptions& options) {
  validate(options);
  CalibrationResult result = options.model == CalibrationModel::kJoint ? calibrateWhatTheDataDetermine(frames, nominal, options)
                                                                        : calibrate(frames, nominal, options);
  std::string requested;
  for (const CameraParameterInfo& info : kCameraParameters) {
    const CameraParameter p = info.parameter;
    if (options.held.has(p)) requested += std::string(requested.empty() ? "" : ", ") + parameterName(p);
  }
  if (!requested.empty()) {
    result.note = "held at the nominal value on request: " + requested + (result.note.empty() ? "" : "; " + result.note);
  }
  return result;
}

}  // namespace starcal
