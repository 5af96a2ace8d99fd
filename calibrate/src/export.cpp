// Text forms of a calibration: the names of its models and selections, its JSON, and the
// camera as OpenCV's YAML.
#include <opencv2/core/persistence.hpp>
#include <cmath>
#include <string>

#include "starcal/calibrate.hpp"
#include "starcal/sky.hpp"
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

void chooseModelByName(CalibrationOptions& options, const std::string& name) {
  if (const auto lens = distortionModelFromName(name)) {
    options.model = CalibrationModel::kJoint;
    options.distortion_model = lens;
    return;
  }
  if (name != "paper" && name != "joint") throw InputError("unknown calibration model '" + name + "' (use paper, joint, radial, brown_conrady or fisheye)");
  options.model = calibrationModelFromString(name);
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
    parameters[parameterName(r.parameters[a])] = {{"value", r.values[a]}, {"standard_error", r.standard_errors[a]}};
  }
  nlohmann::json correlations = nlohmann::json::array();
  for (Eigen::Index a = 0; a < r.correlations.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < r.correlations.cols(); ++b) row.push_back(r.correlations(a, b));
    correlations.push_back(row);
  }
  nlohmann::json information = nlohmann::json::array();
  for (Eigen::Index a = 0; a < r.information.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < r.information.cols(); ++b) row.push_back(r.information(a, b));
    information.push_back(row);
  }
  nlohmann::json outliers = nlohmann::json::array();
  for (const auto& o : r.outliers) {
    nlohmann::json outlier = {{"frame", o.frame}, {"median_residual_arcsec", o.median_residual_arcsec}};
    addStarId(outlier, o.catalog_id);
    outliers.push_back(std::move(outlier));
  }
  const CameraInPixels px = cameraInPixels(r.camera);
  nlohmann::json out = {{"model", toString(r.model)},
          {"selection", toString(r.selection)},
          {"beta_max_deg", r.beta_max_deg},
          {"camera", toJson(r.camera)},
          // The same camera as a user without a pixel pitch has it (no assumed pitch changes it).
          {"camera_px",
           {{"focal_px", px.focal_px},
            {"principal_point_px", {px.principal_x_px, px.principal_y_px}},
            {"k1", px.k1},
            {"k2", px.k2},
            {"k3", px.k3}}},
          {"parameters", parameters},
          {"parameter_order", parameterNames(r.parameters)},
          {"correlations", correlations},
          {"information_matrix", information},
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
  if (r.camera.distortion_model == DistortionModel::kBrownConrady) {
    out["camera_px"]["p1"] = px.p1;
    out["camera_px"]["p2"] = px.p2;
  }
  if (r.model_choice) out["model_choice"] = toJson(*r.model_choice);
  // Only a calibration of the observed sky, or of catalog places on request, says which: the
  // files of every other are as they were before frames had a sky.
  if (r.sky != kUncorrectedSkyNote) out["sky"] = r.sky;
  return out;
}

nlohmann::json toJson(const CalibrationResult::ModelChoice& choice) {
  nlohmann::json candidates = nlohmann::json::array();
  for (const auto& c : choice.candidates) {
    nlohmann::json candidate = {{"model", c.model}};
    if (c.refused.empty()) {
      candidate["parameters"] = c.parameters;
      candidate["robust_sigma_arcsec"] = c.robust_sigma_arcsec;
      candidate["residual_rms_after_arcsec"] = c.rms_after_arcsec;
    } else {
      candidate["not_fitted"] = c.refused;
    }
    candidates.push_back(candidate);
  }
  return {{"chosen", choice.chosen},
          {"reason", choice.reason},
          {"wald_statistic", choice.statistic},
          {"threshold", choice.threshold},
          {"candidates", candidates}};
}

std::string describeModelChoice(const CalibrationResult& result) {
  if (!result.model_choice) return "";
  return "model: " + result.model_choice->chosen + ", chosen by the data: " + result.model_choice->reason;
}

namespace {

Eigen::MatrixXd squareMatrixFrom(const FieldReader& fields, const char* key, std::size_t size) {
  const Json& rows = fields.array(key);
  if (rows.size() != size) fields.fail(key, "has " + std::to_string(rows.size()) + " rows, not " + std::to_string(size));
  Eigen::MatrixXd matrix(size, size);
  for (std::size_t a = 0; a < size; ++a) {
    if (!rows[a].is_array() || rows[a].size() != size) fields.fail(key, "row " + std::to_string(a) + " is not " + std::to_string(size) + " numbers");
    for (std::size_t b = 0; b < size; ++b) {
      if (!rows[a][b].is_number() || !std::isfinite(rows[a][b].get<double>())) fields.fail(key, "holds a value that is not a finite number");
      matrix(a, b) = rows[a][b].get<double>();
    }
  }
  return matrix;
}

}  // namespace

CalibrationResult calibrationResultFromJson(const nlohmann::json& json, const std::string& file) {
  const FieldReader fields(json, file);
  CalibrationResult r;
  r.model = calibrationModelFromString(fields.text("model"));
  r.selection = starSelectionFromString(fields.text("selection"));
  r.beta_max_deg = fields.number("beta_max_deg");
  r.camera = cameraFromJson(fields.object("camera"));
  const Json& order = fields.array("parameter_order");
  const FieldReader parameters = fields.object("parameters");
  r.values.resize(static_cast<Eigen::Index>(order.size()));
  r.standard_errors.resize(static_cast<Eigen::Index>(order.size()));
  for (std::size_t a = 0; a < order.size(); ++a) {
    const auto known = order[a].is_string() ? parameterFromName(order[a].get<std::string>()) : std::nullopt;
    if (!known) fields.fail("parameter_order", "names an unknown parameter");
    r.parameters.push_back(*known);
    const FieldReader parameter = parameters.object(order[a].get<std::string>().c_str());
    r.values[static_cast<Eigen::Index>(a)] = parameter.number("value");
    r.standard_errors[static_cast<Eigen::Index>(a)] = parameter.number("standard_error");
  }
  r.correlations = squareMatrixFrom(fields, "correlations", order.size());
  r.information = squareMatrixFrom(fields, "information_matrix", order.size());
  r.frames = fields.integer("frames");
  r.stars = fields.integer("stars");
  r.pairs = fields.integer("pairs");
  r.iterations = fields.integer("iterations");
  r.rms_before_arcsec = fields.number("residual_rms_before_arcsec");
  r.rms_after_arcsec = fields.number("residual_rms_after_arcsec");
  r.rms_expected_arcsec = fields.number("residual_rms_expected_arcsec", 0.0);
  r.standard_errors_method = fields.text("standard_errors_method", "");
  r.covariance_negative_eigenvalues = fields.integer("covariance_negative_eigenvalues", 0);
  const Json& outliers = fields.array("outliers");
  for (std::size_t k = 0; k < outliers.size(); ++k) {
    const FieldReader outlier = fields.element(outliers[k], "outliers", k);
    r.outliers.push_back({outlier.text("frame"), starIdFrom(outlier), outlier.number("median_residual_arcsec")});
  }
  r.note = fields.text("note", "");
  r.sky = fields.text("sky", kUncorrectedSkyNote);
  if (fields.has("model_choice")) {
    const FieldReader choice = fields.object("model_choice");
    CalibrationResult::ModelChoice read{choice.text("chosen"), choice.text("reason"), {}, choice.number("wald_statistic", 0.0),
                                        choice.number("threshold", 0.0)};
    const Json& candidates = choice.array("candidates");
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      const FieldReader c = choice.element(candidates[k], "candidates", k);
      read.candidates.push_back({c.text("model"), c.integer("parameters", 0), c.number("robust_sigma_arcsec", 0.0),
                                 c.number("residual_rms_after_arcsec", 0.0), c.text("not_fitted", "")});
    }
    r.model_choice = std::move(read);
  }
  return r;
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
    // A fisheye's four coefficients are cv::fisheye's, not cv::projectPoints' (which a file without the line means).
    if (cv_camera.fisheye) storage << "distortion_model" << "fisheye";
    storage << "pixel_pitch_mm" << camera.pitch_mm;
    storage << "note" << "OpenCV frame = starcal camera frame rotated 180 deg about the boresight";
    storage.release();
  });
}

}  // namespace starcal
