// starcal.Camera: the camera given as the CLI takes it (--fov-deg, --focal-mm/--pitch-mm,
// --sensor), and the catalog and pattern databases its identifications reuse.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "bindings.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

namespace starcal::python {

Identifier::Identifier(std::shared_ptr<const Sensor> camera_sensor, std::shared_ptr<const LoadedCatalog> stars,
                       double tolerance, const std::string& cache_dir)
    : sensor(std::move(camera_sensor)),
      catalog(std::move(stars)),
      focal_tolerance(tolerance),
      // As `starcal identify` sets them up (identifySpotFiles): the nominal camera's field, its
      // tolerance, the user's cache folder.
      databases(catalog->stars, sensor->nominal, tolerance, cache_dir) {}

FrameStages Identifier::stages(CentroidMethod method, double threshold_sigma) const {
  FrameStages stages = FrameStages::forSensor(*sensor, catalog->stars, databases, method, focal_tolerance);
  // forSensor detects at the default threshold; the same choice of detection at the caller's.
  stages.spot_finder = SpotFinder::forSensor(sensor.get(), method, threshold_sigma);
  return stages;
}

Camera::Camera(Sensor sensor) : sensor_(std::make_shared<const Sensor>(std::move(sensor))) {}

std::shared_ptr<const LoadedCatalog> Camera::catalogLocked(const std::string& path) const {
  if (const auto found = catalogs_.find(path); found != catalogs_.end()) return found->second;
  // Kept only once it has loaded: a path that failed is tried again next time.
  auto loaded = std::make_shared<const LoadedCatalog>(LoadedCatalog{path, catalogFor(path, sensor_->nominal, defaultPatternCacheDir())});
  catalogs_.emplace(path, loaded);
  return loaded;
}

std::shared_ptr<const LoadedCatalog> Camera::catalog(const std::string& path) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return catalogLocked(path);
}

std::shared_ptr<const Identifier> Camera::identifier(const std::string& catalog_path, double focal_tolerance) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  const std::pair<std::string, double> key{catalog_path, focal_tolerance};
  if (const auto found = identifiers_.find(key); found != identifiers_.end()) return found->second;
  auto made = std::make_shared<const Identifier>(sensor_, catalogLocked(catalog_path), focal_tolerance, defaultPatternCacheDir());
  identifiers_.emplace(key, made);
  return made;
}

CameraPtr cameraOfModel(const CameraModel& model, const std::string& name) {
  // As sensorOfIdentification (pipeline/src/jobs.cpp) makes the camera an identification recorded.
  Sensor sensor = sensorFromFocalLength(model.width_px, model.height_px, model.focal_mm, model.pitch_mm, name);
  sensor.name = name;
  sensor.nominal = model;
  sensor.truth = model;
  return std::make_shared<Camera>(std::move(sensor));
}

namespace {

const CameraModel& nominalOf(const Camera& camera) { return camera.sensor().nominal; }

// The lens a caller describes (distortion= as the camera JSON's "distortion" object, parity=)
// put on the camera, nominal and true alike, with the sensor file's checks.
// A field of view given is a pinhole's (2 atan(w / 2f)): a fisheye is given by its focal length.
Sensor withLens(Sensor sensor, const py::object& distortion, int parity, bool field_given = false) {
  Json lens = Json::object();
  if (!distortion.is_none()) {
    const std::string text = py::module_::import("json").attr("dumps")(distortion).cast<std::string>();
    lens = Json::parse(text);
    if (!lens.is_object()) throw InputError("distortion: expected a dict such as {\"model\": \"brown_conrady\", \"k1\": 0.1, \"p1\": 1e-4}");
    distortionFromJson(FieldReader(lens, "distortion"), sensor.nominal);
    if (field_given && !isPinhole(sensor.nominal.distortion_model)) {
      throw InputError("Camera.from_fov: a fisheye is given by its focal length (its field is width / f, not 2 atan(width / 2f)): "
                       "Camera.from_focal(width_px, height_px, focal_mm, pitch_mm, distortion={\"model\": \"fisheye\", ...})");
    }
  }
  if (parity != 1 && parity != -1) throw InputError("parity: must be 1 or -1 (-1: a mirror image)");
  sensor.nominal.parity = parity;
  validateCamera(sensor.nominal, "Camera", "distortion");
  sensor.truth = sensor.nominal;
  return sensor;
}

double focalPx(const CameraModel& c) { return c.focal_mm / c.pitch_mm; }

py::tuple principalPointPx(const CameraModel& c) {
  const CameraInPixels px = cameraInPixels(c);
  return py::make_tuple(px.principal_x_px, px.principal_y_px);
}

std::string describe(const Camera& camera) {
  const CameraModel& c = nominalOf(camera);
  const FieldOfView fov = fieldOfView(c);
  char text[200];
  std::snprintf(text, sizeof text, "<starcal.Camera '%s': %dx%d px, f %.5g mm = %.1f px, pitch %.4g mm, field %.3f x %.3f deg>",
                camera.sensor().name.c_str(), c.width_px, c.height_px, c.focal_mm, focalPx(c), c.pitch_mm, fov.width_deg,
                fov.height_deg);
  return text;
}

}  // namespace

void bindCamera(py::module_& module) {
  py::class_<Camera, CameraPtr>(module, "Camera", R"doc(
A camera (a starcal sensor): its nominal geometry, and for rendering its true camera, photometry
and detector. Made as the CLI takes a camera:

- ``Camera.from_fov(width_px, height_px, fov_deg)`` is ``--fov-deg``,
- ``Camera.from_focal(width_px, height_px, focal_mm, pitch_mm)`` is ``--focal-mm --pitch-mm``,
- ``Camera.load(path)`` is ``--sensor FILE``.

Attributes describe the nominal camera, in pixels and millimetres (detector millimetres relative
to the detector centre; pixel (0, 0) is the centre of the top-left pixel, x right, y down).

A Camera keeps the star catalog and the pattern database its identifications need once it has
loaded them (the first ``identify``/``solve`` with it: the catalog, and the database from the
cache folder or built in about 0.4 s), so use one Camera object for all frames of a camera.
It is immutable otherwise, and may be shared between threads.
)doc")
      .def_static(
          "from_fov",
          [](int width_px, int height_px, double fov_deg, const py::object& distortion, int parity) {
            return std::make_shared<Camera>(withLens(sensorFromFieldOfView(width_px, height_px, fov_deg, "Camera.from_fov"), distortion, parity, true));
          },
          py::arg("width_px"), py::arg("height_px"), py::arg("fov_deg"), py::kw_only(), py::arg("distortion") = py::none(),
          py::arg("parity") = 1,
          R"doc(A camera of this pixel count and field of view across the width (degrees, pinhole), as ``--fov-deg``:
the pitch is taken as 0.005 mm (angles depend on focal/pitch alone). Raises ValueError for an
impossible field (NaN, <= 0, >= 170 deg) or size.

``distortion``: the lens as the camera JSON's ``distortion`` object, e.g. ``{"model": "brown_conrady",
"k1": 0.98, "p1": 5e-4, "p2": -3e-4}`` (OpenCV's coefficients; those not given are 0).
``parity``: -1 for a mirror image.)doc")
      .def_static(
          "from_focal",
          [](int width_px, int height_px, double focal_mm, double pitch_mm, const py::object& distortion, int parity) {
            return std::make_shared<Camera>(
                withLens(sensorFromFocalLength(width_px, height_px, focal_mm, pitch_mm, "Camera.from_focal"), distortion, parity));
          },
          py::arg("width_px"), py::arg("height_px"), py::arg("focal_mm"), py::arg("pitch_mm"), py::kw_only(),
          py::arg("distortion") = py::none(), py::arg("parity") = 1,
          R"doc(A camera of this pixel count, focal length and pixel pitch (mm), as ``--focal-mm F --pitch-mm P``.
Raises ValueError (the sensor-file message, naming the field) for a NaN or out-of-range value.
``distortion`` and ``parity`` as in ``from_fov``.)doc")
      .def_static(
          "load", [](const py::object& path) { return std::make_shared<Camera>(loadSensor(pathOf(path))); }, py::arg("path"),
          R"doc(The camera of a sensor JSON file (``--sensor FILE``; format in docs/formats.md). A file with a
``detector`` section detects with its gain, saturation and PSF width, as the CLI does.)doc")
      .def_property_readonly("name", [](const Camera& c) { return c.sensor().name; }, "The sensor's name.")
      .def_property_readonly("width_px", [](const Camera& c) { return nominalOf(c).width_px; }, "Pixels across.")
      .def_property_readonly("height_px", [](const Camera& c) { return nominalOf(c).height_px; }, "Pixels down.")
      .def_property_readonly("focal_mm", [](const Camera& c) { return nominalOf(c).focal_mm; }, "Focal length (mm).")
      .def_property_readonly("pitch_mm", [](const Camera& c) { return nominalOf(c).pitch_mm; }, "Pixel pitch (mm).")
      .def_property_readonly("focal_px", [](const Camera& c) { return focalPx(nominalOf(c)); }, "Focal length in pixels.")
      .def_property_readonly(
          "principal_point_mm", [](const Camera& c) { return py::make_tuple(nominalOf(c).cx_mm, nominalOf(c).cy_mm); },
          "(cx, cy): the principal point in mm from the detector centre.")
      .def_property_readonly(
          "principal_point_px", [](const Camera& c) { return principalPointPx(nominalOf(c)); },
          "(x, y): the principal point in pixel coordinates (pixel (0, 0) the centre of the top-left pixel).")
      .def_property_readonly(
          "distortion", [](const Camera& c) { return py::make_tuple(nominalOf(c).q1, nominalOf(c).q2, nominalOf(c).q3); },
          "(q1, q2, q3): radial distortion, distorted = ideal (1 + q1 r^2 + q2 r^4 + q3 r^6), r in mm (mm^-2, mm^-4, mm^-6).")
      .def_property_readonly(
          "distortion_model", [](const Camera& c) { return std::string(distortionModelName(nominalOf(c).distortion_model)); },
          "\"radial\" (the paper's q1-q3), \"brown_conrady\" or \"fisheye\" (OpenCV's coefficients: see to_opencv).")
      .def_property_readonly("parity", [](const Camera& c) { return nominalOf(c).parity; }, "1, or -1 for a mirror image.")
      .def_property_readonly(
          "fov_deg",
          [](const Camera& c) {
            const FieldOfView fov = fieldOfView(nominalOf(c));
            return py::make_tuple(fov.width_deg, fov.height_deg);
          },
          "(across, down): the field of view in degrees through the principal point, distortion left out (a fisheye's: width / f).")
      .def_property_readonly(
          "has_detector", [](const Camera& c) { return c.sensor().has_detector; },
          "True when the sensor describes its detector (gain, saturation, PSF): detection then uses it.")
      .def("to_opencv", [](const Camera& c) { return openCvArrays(nominalOf(c)); },
           R"doc(``(K, distortion)``: OpenCV's 3x3 camera matrix and its coefficients as numpy arrays, in OpenCV's
order: (k1, k2, p1, p2, k3) for the radial model (k1 = q1 f^2, k2 = q2 f^4, k3 = q3 f^6, f in mm)
and for Brown-Conrady, 8 with the rational k4-k6, 12 with the thin prism s1-s4; a fisheye's
(k1, k2, k3, k4), for cv2.fisheye.projectPoints (which stops at 90 deg from the boresight). A
mirror image has fx < 0. OpenCV's camera frame is starcal's rotated 180 degrees about the boresight: rotate
object points by diag(-1, -1, 1) before cv2.projectPoints to get starcal's pixels.)doc")
      .def("to_json", [](const Camera& c) { return jsonFileText(toJson(c.sensor())); },
           "The camera as a sensor JSON file's text (``--sensor`` reads it).")
      .def("__repr__", &describe);
}

}  // namespace starcal::python
