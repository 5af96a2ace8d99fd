// How far a calibration can be trusted: its standard errors in pixels, its largest correlation,
// and the warnings that make it weak.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "starcal/calibrate.hpp"

namespace starcal {
namespace {

// A residual after the fit this many times what the spots' noise predicts is not noise. Three:
// the pair-angle RMS from the identifications' residuals is itself a rough prediction (each
// frame's own fit absorbs some error), so smaller factors would flag honest fits.
constexpr double kResidualBeyondNoise = 3.0;

}  // namespace

double standardErrorOf(const CalibrationResult& result, CameraParameter parameter) {
  for (std::size_t a = 0; a < result.parameters.size(); ++a) {
    if (result.parameters[a] == parameter) return result.standard_errors[static_cast<Eigen::Index>(a)];
  }
  return 0.0;
}

CalibrationQuality assessCalibration(const CalibrationResult& r) {
  CalibrationQuality q;
  // Held: the focal length, principal point and first distortion term (q1, or Brown-Conrady's k1)
  // that were not fitted (further terms are extras, never expected).
  const CameraParameter first_term = r.camera.distortion_model == DistortionModel::kRadial ? CameraParameter::kQ1 : CameraParameter::kK1;
  for (CameraParameter p : {CameraParameter::kFocal, CameraParameter::kCx, CameraParameter::kCy, first_term}) {
    if (std::find(r.parameters.begin(), r.parameters.end(), p) == r.parameters.end()) q.held.push_back(parameterName(p));
  }
  const CameraModel& c = r.camera;
  const double corner_mm = 0.5 * std::hypot(c.width_px, c.height_px) * c.pitch_mm;
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    const double se = r.standard_errors[static_cast<Eigen::Index>(a)];
    const CameraParameter p = r.parameters[a];
    if (p == CameraParameter::kQ1) {
      q.standard_errors_px.push_back({"q1_at_corner", se * corner_mm * corner_mm * corner_mm / c.pitch_mm});
    } else if (p == CameraParameter::kK1) {  // k1 r^3 in normalised units, at the corner, in px
      const double corner = corner_mm / c.focal_mm;
      q.standard_errors_px.push_back({"k1_at_corner", se * corner * corner * corner * c.focal_mm / c.pitch_mm});
    } else if (groupOf(p) != ParameterGroup::kDistortion) {
      q.standard_errors_px.push_back({kCameraParameters[indexOf(p)].short_name, se / c.pitch_mm});  // "f", "cx", "cy": in px
    }
    for (std::size_t b = a + 1; b < r.parameters.size(); ++b) {
      const double rho = std::abs(r.correlations(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)));
      if (rho > q.largest_correlation) {
        q.largest_correlation = rho;
        q.most_correlated = std::string(parameterName(r.parameters[a])) + "/" + parameterName(r.parameters[b]);
      }
    }
  }
  char text[160];
  const double focal_relative = r.standard_errors.size() > 0 ? r.standard_errors[0] / c.focal_mm : 0.0;
  if (focal_relative > 1e-3) {
    std::snprintf(text, sizeof text, "focal length known to %.2f %% only", 100.0 * focal_relative);
    q.warnings.push_back(text);
  }
  if (q.largest_correlation > 0.98) {
    std::snprintf(text, sizeof text, "%s correlated at %.3f: the data barely separate them", q.most_correlated.c_str(),
                  q.largest_correlation);
    q.warnings.push_back(text);
  }
  const double diagonal_px = std::hypot(c.width_px, c.height_px);
  for (const auto& [name, px] : q.standard_errors_px) {
    if ((name == "cx" || name == "cy") && px > 0.01 * diagonal_px) {
      std::snprintf(text, sizeof text, "%s known to %.1f px only (more than 1 %% of the diagonal)", name.c_str(), px);
      q.warnings.push_back(text);
    }
  }
  if (r.covariance_negative_eigenvalues > 0) {
    q.warnings.push_back("standard errors rough: the sandwich covariance had " + std::to_string(r.covariance_negative_eigenvalues) +
                         " negative eigenvalue(s), set to zero");
  }
  if (r.stars < 15) q.warnings.push_back("only " + std::to_string(r.stars) + " stars");
  if (r.rms_expected_arcsec > 0.0 && r.rms_after_arcsec > kResidualBeyondNoise * r.rms_expected_arcsec) {
    std::snprintf(text, sizeof text,
                  "residual after the fit %.3g\" is %.0f times what the spots' noise predicts (%.3g\"): the model "
                  "does not fit or matches are wrong",
                  r.rms_after_arcsec, r.rms_after_arcsec / r.rms_expected_arcsec, r.rms_expected_arcsec);
    q.warnings.push_back(text);
  }
  q.warnings.insert(q.warnings.end(), r.known_problems.begin(), r.known_problems.end());
  q.weak = !q.warnings.empty();
  return q;
}

nlohmann::json toJson(const CalibrationQuality& q) {
  nlohmann::json errors = nlohmann::json::object();
  for (const auto& [name, px] : q.standard_errors_px) errors[name] = px;
  return {{"verdict", q.weak ? "weak" : "good"},
          {"held", q.held},
          {"standard_errors_px", errors},
          {"largest_correlation", q.largest_correlation},
          {"most_correlated", q.most_correlated},
          {"warnings", q.warnings}};
}

std::string describeQuality(const CalibrationQuality& quality, const CameraModel& camera, const std::string& indent) {
  std::string errors;
  for (const auto& [name, px] : quality.standard_errors_px) {
    char text[96];
    if (name == "q1_at_corner" || name == "k1_at_corner") {
      std::snprintf(text, sizeof text, "%s%s %.2g px at the corner", errors.empty() ? "" : ", ", name.substr(0, 2).c_str(), px);
    } else if (camera.pitch_known) {
      std::snprintf(text, sizeof text, "%s%s %.2g px (%.2g um)", errors.empty() ? "" : ", ", name.c_str(), px, px * camera.pitch_mm * 1e3);
    } else {
      std::snprintf(text, sizeof text, "%s%s %.2g px", errors.empty() ? "" : ", ", name.c_str(), px);
    }
    errors += text;
  }
  std::string held;
  for (const auto& name : quality.held) held += (held.empty() ? "" : ", ") + name;
  char correlation[64];
  std::snprintf(correlation, sizeof correlation, "%.3f", quality.largest_correlation);
  std::string lines = indent + "quality: " + (quality.weak ? "weak" : "good") + "; standard errors " + errors +
                      "; largest correlation " + correlation + " (" + quality.most_correlated + ")" +
                      (held.empty() ? "" : "; held: ") + held + "\n";
  for (const auto& warning : quality.warnings) lines += indent + "WARNING: " + warning + "\n";
  return lines;
}

}  // namespace starcal
