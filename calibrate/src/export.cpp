// Text forms of a calibration: the names of its models and selections, its JSON, and the
// camera as OpenCV's YAML.
#include <opencv2/core/persistence.hpp>
#include <string>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"

namespace starcal {

std::string toString(CalibrationModel model) { return model == CalibrationModel::kPaper ? "paper" : "joint"; }

std::string toString(StarSelection selection) {
  switch (selection) {
    case StarSelection::kCase1: return "case1";
    case StarSelection::kCase2: return "case2";
    case StarSelection::kCase3: return "case3";
    case StarSelection::kAll: return "all";
  }
  return "?";
}

CalibrationModel calibrationModelFromString(const std::string& name) {
  if (name == "paper") return CalibrationModel::kPaper;
  if (name == "joint") return CalibrationModel::kJoint;
  throw InputError("unknown calibration model '" + name + "' (use paper or joint)");
}

StarSelection starSelectionFromString(const std::string& name) {
  if (name == "case1") return StarSelection::kCase1;
  if (name == "case2") return StarSelection::kCase2;
  if (name == "case3") return StarSelection::kCase3;
  if (name == "all") return StarSelection::kAll;
  throw InputError("unknown star selection '" + name + "' (use case1, case2, case3 or all)");
}

nlohmann::json toJson(const CalibrationResult& r) {
  nlohmann::json parameters = nlohmann::json::object();
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    parameters[r.parameters[a]] = {{"value", r.values[a]}, {"standard_error", r.standard_errors[a]}};
  }
  nlohmann::json correlations = nlohmann::json::array();
  for (Eigen::Index a = 0; a < r.correlations.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < r.correlations.cols(); ++b) row.push_back(r.correlations(a, b));
    correlations.push_back(row);
  }
  nlohmann::json outliers = nlohmann::json::array();
  for (const auto& o : r.outliers) {
    nlohmann::json outlier = {{"frame", o.frame}, {"median_residual_arcsec", o.median_residual_arcsec}};
    addStarId(outlier, o.catalog_id);
    outliers.push_back(std::move(outlier));
  }
  const auto& c = r.camera;
  return {{"model", toString(r.model)},
          {"selection", toString(r.selection)},
          {"beta_max_deg", r.beta_max_deg},
          {"camera",
           {{"focal_mm", c.focal_mm}, {"cx_mm", c.cx_mm}, {"cy_mm", c.cy_mm}, {"pitch_mm", c.pitch_mm},
            {"width_px", c.width_px}, {"height_px", c.height_px}, {"q1", c.q1}, {"q2", c.q2}, {"q3", c.q3}}},
          {"parameters", parameters},
          {"parameter_order", r.parameters},
          {"correlations", correlations},
          {"frames", r.frames},
          {"stars", r.stars},
          {"pairs", r.pairs},
          {"iterations", r.iterations},
          {"residual_rms_before_arcsec", r.rms_before_arcsec},
          {"residual_rms_after_arcsec", r.rms_after_arcsec},
          {"residual_rms_expected_arcsec", r.rms_expected_arcsec},
          {"standard_errors_method", r.standard_errors_method},
          {"covariance_negative_eigenvalues", r.covariance_negative_eigenvalues},
          {"quality", toJson(assessCalibration(r))},
          {"outliers", outliers},
          {"note", r.note}};
}

void writeOpenCvYaml(const std::string& path, const CameraModel& camera) {
  const OpenCvCamera cv_camera = toOpenCv(camera);
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    cv::FileStorage storage(temporary, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!storage.isOpened()) throw InputError(path + ": cannot create file");
    storage << "image_width" << camera.width_px;
    storage << "image_height" << camera.height_px;
    storage << "camera_matrix" << cv::Mat(cv_camera.camera_matrix);
    storage << "distortion_coefficients" << cv_camera.distortion;
    storage << "pixel_pitch_mm" << camera.pitch_mm;
    storage << "note" << "OpenCV frame = starcal camera frame rotated 180 deg about the boresight";
    storage.release();
  });
}

}  // namespace starcal
