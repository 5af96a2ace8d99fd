#include "starcal/calibrations.hpp"

#include "starcal/error.hpp"

namespace starcal {

std::string CalibrationOutcome::name() const {
  return "calibration_" + toString(fit.model) + "_" + toString(fit.selection);
}

std::vector<CalibrationOutcome> calibrateTable2Fits(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                                    std::optional<DistortionModel> lens, SkyModel sky_model) {
  std::vector<CalibrationOutcome> outcomes;
  for (const CalibrationFit& fit : kTable2Fits) {
    CalibrationOutcome& outcome = outcomes.emplace_back(CalibrationOutcome{fit, std::nullopt, ""});
    CalibrationOptions options;
    options.model = fit.model;
    options.selection = fit.selection;
    options.sky_model = sky_model;
    if (fit.model == CalibrationModel::kJoint) options.distortion_model = lens;
    try {
      // The joint model fits what the data determine (a narrow field may hold the principal point).
      outcome.result = calibrateWithPolicy(frames, nominal, options);
    } catch (const NoSolutionError& error) {
      outcome.reason = error.what();
    }
  }
  return outcomes;
}

nlohmann::json toJson(const CalibrationOutcome& outcome, const CameraModel* truth) {
  if (!outcome.result) {
    return {{"model", toString(outcome.fit.model)},
            {"selection", toString(outcome.fit.selection)},
            {"determined", false},
            {"reason", outcome.reason}};
  }
  const CameraModel& camera = outcome.result->camera;
  nlohmann::json j = toJson(*outcome.result);
  j["recommended"] = outcome.recommended();
  if (truth) {
    j["error_vs_truth"] = {{"f_mm", camera.focal_mm - truth->focal_mm},
                           {"cx_mm", camera.cx_mm - truth->cx_mm},
                           {"cy_mm", camera.cy_mm - truth->cy_mm},
                           {"q1", camera.q1 - truth->q1}};
    const bool fisheye = camera.distortion_model == DistortionModel::kFisheye, true_fisheye = truth->distortion_model == DistortionModel::kFisheye;
    if (fisheye || true_fisheye) {
      // A fisheye's terms compare with a fisheye's only (a pinhole lens has no fisheye form).
      j["error_vs_truth"].erase("q1");
      if (fisheye && true_fisheye) {
        const Fisheye &a = camera.fisheye, &b = truth->fisheye;
        j["error_vs_truth"].update({{"k1", a.k1 - b.k1}, {"k2", a.k2 - b.k2}, {"k3", a.k3 - b.k3}, {"k4", a.k4 - b.k4}});
      }
    } else if (camera.distortion_model == DistortionModel::kBrownConrady || truth->distortion_model == DistortionModel::kBrownConrady) {
      // Either in Brown-Conrady's terms (a radial camera's k1 = q1 f^2).
      const CameraModel a = withDistortionModel(camera, DistortionModel::kBrownConrady);
      const CameraModel b = withDistortionModel(*truth, DistortionModel::kBrownConrady);
      j["error_vs_truth"].update({{"k1", a.brown.k1 - b.brown.k1}, {"p1", a.brown.p1 - b.brown.p1}, {"p2", a.brown.p2 - b.brown.p2}});
    }
  }
  return j;
}

}  // namespace starcal
