// starcal.calibrate and the Calibration it gives: `starcal calibrate` on Solutions in memory.
#include <algorithm>
#include <cstdio>

#include "bindings.hpp"
#include "starcal/error.hpp"
#include "starcal/jobs.hpp"
#include "starcal/json_io.hpp"

namespace starcal::python {
namespace {

// ---------------------------------------------------------------- the options, as the CLI checks them

std::vector<std::string> parameterNames(const py::object& names, const char* option) {
  if (names.is_none()) return {};
  if (py::isinstance<py::str>(names)) return splitCommaList(names.cast<std::string>());  // "cx,cy": the CLI's --hold text
  try {
    return names.cast<std::vector<std::string>>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(option) + ": expected parameter names (\"cx,cy\" or [\"cx\", \"cy\"])");
  }
}

// The --hold/--free names (validate() refuses f among them).
CameraParameterSet parameterSet(const py::object& names, const char* option) {
  try {
    return parameterSetFromNames(parameterNames(names, option));
  } catch (const UsageError& error) {
    throw UsageError(std::string(option) + ": " + error.what());
  }
}

struct CalibrateArguments {
  std::string model = "joint", selection = "all";
  std::string sky_model = toString(CalibrationOptions{}.sky_model);
  py::object hold, free;
  int distortion_terms = CalibrationOptions{}.distortion_terms;
  double epsilon_mm = CalibrationOptions{}.epsilon_mm, gamma_deg = CalibrationOptions{}.gamma_deg;
};

// `starcal calibrate`'s options (CalibrateCommand), with its ranges.
CalibrationOptions calibrationOptions(const CalibrateArguments& given) {
  CalibrationOptions options;
  chooseModelByName(options, given.model);
  options.selection = starSelectionFromString(given.selection);
  options.distortion_terms = given.distortion_terms;
  options.epsilon_mm = given.epsilon_mm;
  options.gamma_deg = given.gamma_deg;
  options.held = parameterSet(given.hold, "hold");
  options.kept_free = parameterSet(given.free, "free");
  options.sky_model = skyModelFromString(given.sky_model);
  validate(options);  // the library's rules, before any work
  return options;
}

// ---------------------------------------------------------------- the inputs, as the CLI refuses them

std::string label(std::size_t index) { return "solutions[" + std::to_string(index) + "]"; }

// One calibration is of one camera (refuseMixedCameras, as `starcal calibrate`): solutions
// identified with different cameras are refused unless allow_mixed.
void refuseMixedCameras(const std::vector<SolutionPtr>& solutions) {
  std::vector<std::string> labels;
  std::vector<Identification> ids;
  for (std::size_t k = 0; k < solutions.size(); ++k) {
    labels.push_back(label(k));
    ids.push_back(solutions[k]->identification);
  }
  starcal::refuseMixedCameras(labels, ids, "; pass allow_mixed=True to calibrate them together");
}

// Reference vectors come from the catalog the stars were named in: one catalog for all.
std::shared_ptr<const LoadedCatalog> commonCatalog(const std::vector<SolutionPtr>& solutions) {
  const auto& catalog = solutions.front()->catalog;
  for (std::size_t k = 1; k < solutions.size(); ++k) {
    if (solutions[k]->catalog->path != catalog->path) {
      throw InputError(label(k) + ": identified with the catalog " + solutions[k]->catalog->path + ", " + label(0) + " with " +
                       catalog->path);
    }
  }
  return catalog;
}

// The starting camera: the one given, else the one the first solution was identified with, as
// `starcal calibrate` takes the camera the files record.
CameraModel nominalCamera(const std::vector<SolutionPtr>& solutions, const Camera* camera) {
  if (!camera) {
    const auto& recorded = solutions.front()->identification.nominal_camera;
    if (!recorded) throw UsageError(label(0) + ": records no camera; give camera=");
    return *recorded;
  }
  for (std::size_t k = 0; k < solutions.size(); ++k) {
    const Identification& id = solutions[k]->identification;
    checkSizeBelongsToSensor(id.width_px, id.height_px, camera->sensor(), label(k), "the identification's image");
  }
  return camera->sensor().nominal;
}

std::shared_ptr<Calibration> calibrate(const std::vector<SolutionPtr>& solutions, const std::string& model, const py::object& hold,
                                       const py::object& free, const std::string& selection, int distortion_terms,
                                       double epsilon_mm, double gamma_deg, const Camera* camera, bool allow_mixed,
                                       const std::string& sky_model) {
  if (solutions.empty()) throw InputError("calibrate: no solutions given");
  for (std::size_t k = 0; k < solutions.size(); ++k) {
    if (!solutions[k]) throw py::type_error(label(k) + ": is None, not a starcal.Solution");
  }
  const CalibrationOptions options = calibrationOptions({model, selection, sky_model, hold, free, distortion_terms, epsilon_mm, gamma_deg});
  const CameraModel nominal = nominalCamera(solutions, camera);
  if (!allow_mixed) refuseMixedCameras(solutions);
  const auto catalog = commonCatalog(solutions);
  std::vector<Identification> identifications;
  std::vector<std::string> labels;
  for (std::size_t k = 0; k < solutions.size(); ++k) {
    identifications.push_back(solutions[k]->identification);
    labels.push_back(label(k));
  }
  auto calibration = std::make_shared<Calibration>();
  {
    const py::gil_scoped_release released;
    // What `starcal calibrate` does with the same identifications read from files.
    calibration->result = calibrateIdentifications(identifications, labels, nominal, catalog->stars, options);
  }
  return calibration;
}

// ---------------------------------------------------------------- the Calibration's attributes

py::dict byParameter(const CalibrationResult& result, const Eigen::VectorXd& values) {
  py::dict out;
  for (std::size_t a = 0; a < result.parameters.size(); ++a) out[py::str(parameterName(result.parameters[a]))] = values[static_cast<Eigen::Index>(a)];
  return out;
}

py::tuple principalPointPx(const CameraModel& c) {
  const CameraInPixels px = cameraInPixels(c);
  return py::make_tuple(px.principal_x_px, px.principal_y_px);
}

py::list outliersOf(const CalibrationResult& result) {
  py::list out;
  for (const auto& outlier : result.outliers) {
    py::dict entry;
    entry["frame"] = outlier.frame;
    entry["catalog"] = catalogueCode(outlier.catalog_id.catalogue);
    entry["catalog_id"] = outlier.catalog_id.number;
    entry["median_residual_arcsec"] = outlier.median_residual_arcsec;
    out.append(entry);
  }
  return out;
}

std::string describe(const Calibration& calibration) {
  const CalibrationResult& r = calibration.result;
  const CameraModel& c = r.camera;
  const CalibrationQuality quality = assessCalibration(r);
  char text[480];
  std::snprintf(text, sizeof text, "<starcal.Calibration %s/%s: %d frames, %d stars; %s; residual %.2f\" -> %.2f\"; quality %s>",
                toString(r.model).c_str(), toString(r.selection).c_str(), r.frames, r.stars, describeInPixels(c).c_str(),
                r.rms_before_arcsec, r.rms_after_arcsec, quality.weak ? "weak" : "good");
  return text;
}

}  // namespace

void bindCalibration(py::module_& module) {
  using Self = const Calibration&;
  py::class_<Calibration, std::shared_ptr<Calibration>>(module, "Calibration", R"doc(
A calibration as ``starcal calibrate`` writes it: the calibrated camera, each fitted parameter with
its standard error, their correlations and the quality verdict. Parameter names and units are the
JSON's: f_mm (mm), cx_mm, cy_mm (mm from the detector centre), q1 (mm^-2), q2, q3.
)doc")
      .def_property_readonly("model", [](Self c) { return toString(c.result.model); }, "\"joint\" or \"paper\".")
      .def_property_readonly(
          "model_choice",
          [](Self c) { return c.result.model_choice ? pythonOfJson(toJson(*c.result.model_choice)) : py::object(py::none()); },
          "How the data chose the camera model (a dict: chosen, reason, wald_statistic, threshold, candidates with their residuals), or None "
          "when a model was named.")
      .def_property_readonly(
          "distortion_model", [](Self c) { return std::string(distortionModelName(c.result.camera.distortion_model)); },
          "The camera model fitted: \"radial\" (q1-q3), \"brown_conrady\" (k1.., p1, p2) or \"fisheye\" (k1..k4; see to_opencv).")
      .def_property_readonly("selection", [](Self c) { return toString(c.result.selection); }, "Stars used: \"all\", \"case1\".. \"case3\".")
      .def_property_readonly(
          "camera", [](Self c) { return cameraOfModel(c.result.camera, "the calibrated camera"); }, "The calibrated camera.")
      .def_property_readonly("focal_mm", [](Self c) { return c.result.camera.focal_mm; }, "Focal length (mm).")
      .def_property_readonly(
          "focal_px", [](Self c) { return cameraInPixels(c.result.camera).focal_px; }, "Focal length in pixels.")
      .def_property_readonly(
          "principal_point_mm", [](Self c) { return py::make_tuple(c.result.camera.cx_mm, c.result.camera.cy_mm); },
          "(cx, cy) in mm from the detector centre.")
      .def_property_readonly(
          "principal_point_px", [](Self c) { return principalPointPx(c.result.camera); },
          "(x, y) in pixel coordinates (pixel (0, 0) the centre of the top-left pixel).")
      .def_property_readonly(
          "distortion", [](Self c) { return py::make_tuple(c.result.camera.q1, c.result.camera.q2, c.result.camera.q3); },
          "(q1, q2, q3): distorted = ideal (1 + q1 r^2 + q2 r^4 + q3 r^6), r in mm.")
      .def_property_readonly(
          "distortion_k",
          [](Self c) {
            const CameraInPixels px = cameraInPixels(c.result.camera);
            return py::make_tuple(px.k1, px.k2, px.k3);
          },
          "(k1, k2, k3): the radial distortion as OpenCV's, in normalised coordinates (k1 = q1 f^2): no pixel pitch changes it.")
      .def_property_readonly(
          "pitch_known", [](Self c) { return c.result.camera.pitch_known; },
          "False when the camera was known by its field of view alone: the mm values then rest on an assumed 0.005 mm pitch.")
      .def_property_readonly("parameters", [](Self c) { return parameterNames(c.result.parameters); }, "The fitted parameters' names, in order.")
      .def_property_readonly("values", [](Self c) { return byParameter(c.result, c.result.values); }, "Fitted value of each parameter.")
      .def_property_readonly(
          "standard_errors", [](Self c) { return byParameter(c.result, c.result.standard_errors); },
          "Standard error of each fitted parameter, in its unit (sandwich estimate: pairs sharing a star are correlated).")
      .def_property_readonly(
          "correlations", [](Self c) { return matrixArray(c.result.correlations); },
          "Correlation matrix of the fitted parameters (numpy, in the order of `parameters`).")
      .def_property_readonly(
          "quality", [](Self c) { return pythonOfJson(toJson(assessCalibration(c.result))); },
          "dict: verdict (\"good\"/\"weak\"), held (parameters kept at the nominal values), standard_errors_px, "
          "largest_correlation, most_correlated, warnings.")
      .def_property_readonly("frames", [](Self c) { return c.result.frames; }, "Frames used.")
      .def_property_readonly("stars", [](Self c) { return c.result.stars; }, "Stars used.")
      .def_property_readonly("pairs", [](Self c) { return c.result.pairs; }, "Star pairs used.")
      .def_property_readonly("iterations", [](Self c) { return c.result.iterations; }, "Gauss-Newton iterations.")
      .def_property_readonly("beta_max_deg", [](Self c) { return c.result.beta_max_deg; }, "Eq. 15's incidence angle (deg).")
      .def_property_readonly(
          "residual_rms_before_arcsec", [](Self c) { return c.result.rms_before_arcsec; }, "Pair-angle RMS before the calibration, through the nominal camera at the focal length the identifications found.")
      .def_property_readonly(
          "residual_rms_after_arcsec", [](Self c) { return c.result.rms_after_arcsec; }, "Pair-angle RMS after the fit.")
      .def_property_readonly(
          "residual_rms_expected_arcsec", [](Self c) { return c.result.rms_expected_arcsec; },
          "The RMS the spots' own noise predicts (0 when unknown).")
      .def_property_readonly("outliers", [](Self c) { return outliersOf(c.result); }, "Stars whose pairs fit badly: frame, hr, median residual.")
      .def_property_readonly("note", [](Self c) { return c.result.note; }, "Set when fewer parameters were fitted than asked, and why.")
      .def_property_readonly("sky", [](Self c) { return c.result.sky; },
                             "The sky the stars' directions were of: the observed sky's corrections, or why the angles "
                             "include the atmosphere's.")
      .def("to_opencv", [](Self c) { return openCvArrays(c.result.camera); },
           "(K, distortion) as numpy arrays, as Camera.to_opencv (what the CLI's YAML beside the JSON holds).")
      .def("to_json", [](Self c) { return jsonFileText(toJson(c.result)); },
           "The calibration as the text ``starcal calibrate --out FILE`` writes in FILE.")
      .def("__repr__", &describe);

  module.def(
      "calibrate",
      [](const std::vector<SolutionPtr>& solutions, const std::string& model, const py::object& hold, const py::object& free,
         const std::string& selection, int distortion_terms, double epsilon_mm, double gamma_deg, const Camera* camera,
         bool allow_mixed, const std::string& sky_model) {
        return calibrate(solutions, model, hold, free, selection, distortion_terms, epsilon_mm, gamma_deg, camera, allow_mixed,
                         sky_model);
      },
      py::arg("solutions"), py::arg("model") = "joint", py::arg("hold") = py::none(), py::kw_only(), py::arg("free") = py::none(),
      py::arg("selection") = toString(CalibrationOptions{}.selection), py::arg("distortion_terms") = CalibrationOptions{}.distortion_terms,
      py::arg("epsilon_mm") = CalibrationOptions{}.epsilon_mm, py::arg("gamma_deg") = CalibrationOptions{}.gamma_deg,
      py::arg("camera") = py::none(), py::arg("allow_mixed") = false, py::arg("sky_model") = toString(CalibrationOptions{}.sky_model),
      R"doc(
Calibrates the focal length, principal point and distortion from identified frames of one camera,
as ``starcal calibrate`` does with their .id.json files (the same options, defaults and policy: the
joint model holds the principal point when its standard error would exceed 1 % of the diagonal and
the distortion when q1 is within twice its standard error; ``hold``/``free`` override it).

``solutions``: Solutions (unsolved ones are skipped). ``model``: "joint" or "paper". ``hold``,
``free``: parameter names, "cx,cy" or ["cx", "cy"] (cx, cy, q1, q2, q3). ``selection``: "all",
"case1", "case2", "case3". ``distortion_terms``: 1..3 (joint model). ``epsilon_mm``, ``gamma_deg``:
the beta_max tolerance and the case-2 band. ``camera``: the starting camera (default: the one the
solutions were identified with). Solutions identified with different cameras are refused unless
``allow_mixed``. ``sky_model``: "observed" (each Solution identified under a Sky is fitted against
its observed sky) or "catalog" (the catalog places, to compare), as ``--sky-model``. Raises ValueError for bad options or inputs, NoSolutionError when the data do not
determine the focal length. The GIL is released while fitting.
)doc");
}

}  // namespace starcal::python
