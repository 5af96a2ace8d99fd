#pragma once
// The C++ side of the Python module `starcal`, shared by its source files. Every function here
// converts between Python values and the library's own types and then calls the library: the
// per-frame path is FrameStages (pipeline/include/starcal/frames.hpp), the calibration policy
// calibrateWithPolicy, exactly as the CLI composes them (app/commands.cpp, pipeline/src/jobs.cpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/frames.hpp"
#include "starcal/ground_test.hpp"

namespace starcal::python {

namespace py = pybind11;

// ------------------------------------------------------------------ the camera and what it caches

// A star catalog with what --catalog called it ("auto", "bsc", "deep" or a CSV path).
struct LoadedCatalog {
  std::string path;
  StarCatalog stars;
};

// What identification with one camera needs beside the camera: the catalog and the pattern
// databases for the camera's field (FieldDatabases: loaded from the cache or built on first use,
// then kept). Immutable once made, so any number of threads share one.
struct Identifier {
  Identifier(std::shared_ptr<const Sensor> sensor, std::shared_ptr<const LoadedCatalog> catalog, double focal_tolerance,
             const std::string& cache_dir);
  Identifier(const Identifier&) = delete;
  Identifier& operator=(const Identifier&) = delete;

  // The per-frame path every command takes (FrameStages::forSensor), with the caller's centroid
  // method and detection threshold (the CLI's detect --method/--threshold).
  FrameStages stages(CentroidMethod method, double threshold_sigma) const;

  std::shared_ptr<const Sensor> sensor;
  std::shared_ptr<const LoadedCatalog> catalog;
  double focal_tolerance;
  FieldDatabases databases;
};

// starcal.Camera: a sensor (the nominal camera, and for rendering the true one, photometry and
// detector) that also keeps what its identifications need, so that a loop of solves loads the
// catalog and the pattern database once. The cache is the only mutable state of the module and
// lives as long as the Camera object; the camera itself never changes.
class Camera {
 public:
  explicit Camera(Sensor sensor);
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  const Sensor& sensor() const { return *sensor_; }
  // Both load on first use and are safe to call from any thread (never with the GIL held: they
  // may read files for a while).
  std::shared_ptr<const LoadedCatalog> catalog(const std::string& path) const;
  std::shared_ptr<const Identifier> identifier(const std::string& catalog_path, double focal_tolerance) const;

 private:
  std::shared_ptr<const LoadedCatalog> catalogLocked(const std::string& path) const;

  std::shared_ptr<const Sensor> sensor_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::shared_ptr<const LoadedCatalog>> catalogs_;
  mutable std::map<std::pair<std::string, double>, std::shared_ptr<const Identifier>> identifiers_;
};
using CameraPtr = std::shared_ptr<Camera>;

// A camera known by its geometry alone (a fitted camera: an identification's estimate, a
// calibration's result), as the CLI makes one of an identification's recorded camera.
CameraPtr cameraOfModel(const CameraModel& model, const std::string& name);

// ------------------------------------------------------------------ results

// starcal.Solution: one frame's identification, the spots it was made from, and the catalog
// whose stars it names.
struct Solution {
  Identification identification;
  SpotList spots;
  std::shared_ptr<const LoadedCatalog> catalog;
};
using SolutionPtr = std::shared_ptr<Solution>;

// starcal.Calibration: a calibration as `starcal calibrate` writes it.
struct Calibration {
  CalibrationResult result;
};

// ------------------------------------------------------------------ numpy conversions (arrays.cpp)

enum class PixelType { kUint8, kUint16, kFloat32 };

// Where a 2-D numpy array's pixels are, read without the GIL: the array object is kept
// referenced (so numpy will not resize or free it) and only its memory is read.
struct PixelSource {
  PixelType type = PixelType::kUint8;
  const char* origin = nullptr;  // pixel (0, 0)
  py::ssize_t width = 0, height = 0;
  py::ssize_t row_stride = 0, column_stride = 0;  // bytes, possibly negative (a reversed view)
};

// An `image` argument: a path (read as the CLI reads it) or a 2-D array. Hidden like pybind11's
// own types, which it holds (the module is built with hidden visibility anyway; this keeps a
// build without it free of the warning).
struct __attribute__((visibility("hidden"))) ImageArgument {
  std::optional<std::string> path;
  PixelSource pixels;
  py::object array;  // the array, referenced while its pixels are read
  double max_value = 0.0;
  std::string name;  // what the spots and the identification record as the image ("" for none)
  std::string what;  // how messages name it
};
// Checks the argument with the GIL held and says where its pixels are.
ImageArgument imageArgument(const py::object& image, std::optional<double> max_value, std::optional<std::string> name);
// The frame as detection takes it, built without the GIL: a path through loadImage, an array
// into a LoadedImage like the one loadImage makes of a file of that type.
LoadedImage loadImageArgument(const ImageArgument& argument);

// The file's pixels as the CLI reads them, as an array of the file's type.
py::array arrayOfLoadedImage(LoadedImage loaded);

// Spots <-> structured arrays (x_px, y_px, flux, peak, snr, npix, flags), brightest first.
inline constexpr std::uint8_t kSpotSaturated = 1, kSpotBlended = 2, kSpotCluttered = 4;
py::array spotArray(const SpotList& spots);
// The array's spots on a detector of the sensor's size (any structured array with x_px and
// y_px; flux, peak, snr, npix and flags default to 0, as in a .spots.json without them).
SpotList spotListOfArray(const py::object& spots, const Sensor& sensor, const std::string& name);
// The matches of a solved frame (spot, hr, x_px, y_px, ra_deg, dec_deg, residual_px).
py::array matchArray(const Solution& solution);

py::array_t<double> matrixArray(const Eigen::MatrixXd& matrix);
// A vector handed to numpy without a copy: the array owns it.
py::array_t<std::uint16_t> imageArrayOf(std::vector<std::uint16_t>&& pixels, int width, int height);
// (K, distortion) as numpy arrays: OpenCV's camera matrix and its five coefficients.
py::tuple openCvArrays(const CameraModel& camera);

// A JSON value as the Python value json.loads gives.
py::object pythonOfJson(const nlohmann::json& json);
// The text the CLI writes for a JSON file (writeJsonFile): two-space indentation and a newline.
std::string jsonFileText(const nlohmann::json& json);

// ------------------------------------------------------------------ argument checks (the CLI's ranges)

// --focal-tolerance 1..40 %, as a fraction.
void checkFocalTolerance(double tolerance);
// --threshold 2..100 sigma.
void checkThreshold(double threshold_sigma);
// The catalog argument (None: the bundled catalog, as the CLI's --catalog default).
std::string catalogPathOr(const py::object& catalog);
// A path argument: str or os.PathLike.
std::string pathOf(const py::object& path);

// ------------------------------------------------------------------ the module's parts

void bindErrors(py::module_& module);
void bindCamera(py::module_& module);
void bindFrames(py::module_& module);  // load_image, detect, identify, solve, render, Solution
void bindCalibration(py::module_& module);
void bindSky(py::module_& module);  // Sky: --time, --site and the air

}  // namespace starcal::python
