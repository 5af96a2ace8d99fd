// One frame from Python: load_image, detect, identify, solve (detect + identify), render, and the
// Solution they give. Each composes the library's calls as the CLI command of the same name does.
#include <cmath>
#include <cstdio>

#include "bindings.hpp"
#include "starcal/error.hpp"
#include "starcal/field_search.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"
#include "starcal/sky.hpp"
#include "starcal/wcs.hpp"

namespace starcal::python {
namespace {

// ---------------------------------------------------------------- the stages

// As `starcal detect` (detectImages): the detection of the camera given, or of none; an image of
// another size than the camera's is refused.
SpotList detectFrame(const ImageArgument& argument, const Sensor* sensor, CentroidMethod method, double threshold_sigma) {
  const LoadedImage loaded = loadImageArgument(argument);
  if (sensor) checkSizeBelongsToSensor(loaded.image.width, loaded.image.height, *sensor, argument.what, "image");
  SpotList spots = SpotFinder::forSensor(sensor, method, threshold_sigma).detect(loaded);
  spots.image = argument.name;
  return spots;
}

// As `run --from-images` (processFrame): an image of another size than the camera's is refused
// (loadFrameFor), then the frame goes through FrameStages::solve.
// attitude_hint= as identify --attitude-hint takes it: a solved Solution's attitude, or
// (ra_deg, dec_deg, roll_deg); None: lost in space.
void checkHintUncertainty(double uncertainty_deg) {
  if (uncertainty_deg < 0.01 || uncertainty_deg > kLargestHintUncertaintyDeg) {
    throw UsageError("hint_uncertainty_deg: " + std::to_string(uncertainty_deg) + " is outside 0.01 to " +
                     std::to_string(static_cast<int>(kLargestHintUncertaintyDeg)));
  }
}

std::optional<AttitudeHint> hintOf(const py::object& attitude_hint, double uncertainty_deg) {
  if (attitude_hint.is_none()) return std::nullopt;
  checkHintUncertainty(uncertainty_deg);
  if (py::isinstance<Solution>(attitude_hint)) {
    const Identification& id = attitude_hint.cast<const Solution&>().identification;
    if (!id.solved) throw UsageError("attitude_hint: the Solution given was not solved: it has no attitude");
    return AttitudeHint{id.attitude, uncertainty_deg, id.camera_estimate};
  }
  const auto [ra, dec, roll] = attitude_hint.cast<std::tuple<double, double, double>>();
  return AttitudeHint{checkedPointing(ra, dec, roll, "attitude_hint"), uncertainty_deg};
}

// The stages of `identifier` under `sky` (its place and time, as run's --site and --time) and a
// tracking hint.
FrameStages stagesUnder(const Identifier& identifier, CentroidMethod method, double threshold_sigma, const SkyOptions* sky,
                        const std::optional<AttitudeHint>& hint) {
  FrameStages stages = identifier.stages(method, threshold_sigma);
  if (sky) {
    stages.sky = sky->where;
    stages.time_utc = sky->time_utc;
  }
  stages.hint = hint;
  return stages;
}

void solveFrame(const ImageArgument& argument, const Camera& camera, const std::string& catalog_path, double tolerance,
                CentroidMethod method, double threshold_sigma, const SkyOptions* sky, const std::optional<AttitudeHint>& hint,
                Solution& solution) {
  const LoadedImage loaded = loadImageArgument(argument);
  checkSizeBelongsToSensor(loaded.image.width, loaded.image.height, camera.sensor(), argument.what, "image");
  const auto identifier = camera.identifier(catalog_path, tolerance);
  FrameStages::Solution solved = stagesUnder(*identifier, method, threshold_sigma, sky, hint).solve(loaded);
  // The image's name, recorded as the CLI records it in both (identification copies it from the
  // spots and reads it for nothing else).
  solved.spots.image = argument.name;
  solved.identification.image = argument.name;
  solution.spots = std::move(solved.spots);
  solution.identification = std::move(solved.identification);
  solution.catalog = identifier->catalog;
}

py::array detect(const py::object& image, const Camera* camera, const std::string& method, double threshold_sigma,
                 std::optional<double> max_value, std::optional<std::string> name) {
  const CentroidMethod centroid = centroidMethodFromString(method);
  checkThreshold(threshold_sigma);
  const ImageArgument argument = imageArgument(image, max_value, std::move(name));
  SpotList spots;
  {
    const py::gil_scoped_release released;
    spots = detectFrame(argument, camera ? &camera->sensor() : nullptr, centroid, threshold_sigma);
  }
  return spotArray(spots);
}

SolutionPtr identify(const py::object& spots, const Camera& camera, double tolerance, std::optional<std::string> name,
                     const py::object& catalog, const SkyOptions* sky, const py::object& attitude_hint,
                     double hint_uncertainty_deg) {
  checkFocalTolerance(tolerance);
  const std::optional<AttitudeHint> hint = hintOf(attitude_hint, hint_uncertainty_deg);
  const std::string catalog_path = catalogPathOr(catalog);
  auto solution = std::make_shared<Solution>();
  solution->spots = spotListOfArray(spots, camera.sensor(), name.value_or(""));
  {
    const py::gil_scoped_release released;
    const auto identifier = camera.identifier(catalog_path, tolerance);
    // As `starcal identify` (identifySpotFiles): the camera's stages; the centroid method is
    // detection's alone.
    solution->identification = stagesUnder(*identifier, CentroidMethod::kGaussianFit, DetectOptions{}.threshold_sigma, sky, hint)
                                   .identifyStars(solution->spots);
    solution->catalog = identifier->catalog;
  }
  return solution;
}

SolutionPtr solve(const py::object& image, const Camera& camera, double tolerance, const std::string& method,
                  double threshold_sigma, std::optional<double> max_value, std::optional<std::string> name,
                  const py::object& catalog, const SkyOptions* sky, const py::object& attitude_hint, double hint_uncertainty_deg) {
  checkFocalTolerance(tolerance);
  checkThreshold(threshold_sigma);
  const std::optional<AttitudeHint> hint = hintOf(attitude_hint, hint_uncertainty_deg);
  const CentroidMethod centroid = centroidMethodFromString(method);
  const std::string catalog_path = catalogPathOr(catalog);
  const ImageArgument argument = imageArgument(image, max_value, std::move(name));
  auto solution = std::make_shared<Solution>();
  {
    const py::gil_scoped_release released;
    solveFrame(argument, camera, catalog_path, tolerance, centroid, threshold_sigma, sky, hint, *solution);
  }
  return solution;
}

// As `run --from-images DIR --track`: the frames in the order given, each solved through the hint
// of the sequence so far (TrackedSequence), lost in space when it is stale.
std::vector<SolutionPtr> track(const py::iterable& images, const Camera& camera, double tolerance, const std::string& method,
                               double threshold_sigma, const py::object& catalog, const SkyOptions* sky, double hint_uncertainty_deg) {
  checkFocalTolerance(tolerance);
  checkThreshold(threshold_sigma);
  checkHintUncertainty(hint_uncertainty_deg);
  const CentroidMethod centroid = centroidMethodFromString(method);
  const std::string catalog_path = catalogPathOr(catalog);
  TrackedSequence sequence(hint_uncertainty_deg);
  std::vector<SolutionPtr> solutions;
  for (const py::handle item : images) {
    const ImageArgument argument = imageArgument(py::reinterpret_borrow<py::object>(item), std::nullopt, std::nullopt);
    auto solution = std::make_shared<Solution>();
    {
      const py::gil_scoped_release released;
      solveFrame(argument, camera, catalog_path, tolerance, centroid, threshold_sigma, sky, sequence.next(), *solution);
      sequence.record(solution->identification);
    }
    solutions.push_back(std::move(solution));
  }
  return solutions;
}

// starcal.FieldSearch: the multiscale search of a range of fields with its catalogs and level
// databases loaded once, so a loop of searches pays for them once, as one run does.
class PyFieldSearch {
 public:
  PyFieldSearch(std::pair<double, double> fov_range, const py::object& catalog) : text_(rangeText(fov_range)) {
    search_ = std::make_unique<FieldSearch>(*fieldRangeFromString(text_), catalogPathOr(catalog), defaultPatternCacheDir());
  }
  // As `--fov-deg MIN:MAX` (searchCamera, the CLI's search): the frame's spots found as for any
  // camera known by its geometry alone, the field searched on them, and the camera of that field.
  CameraPtr camera(const py::object& image, std::optional<double> max_value, std::optional<std::string> name) const {
    const ImageArgument argument = imageArgument(image, max_value, std::move(name));
    std::optional<SearchedCamera> searched;
    std::string reason;
    {
      const py::gil_scoped_release released;
      const SpotList spots = SpotFinder::forSensor(nullptr).detect(loadImageArgument(argument));
      searched = searchCamera(*search_, {spots}, "search_fov", &reason);
    }
    if (!searched) throw NoSolutionError(argument.what + ": no field of view in " + text_ + " identifies it (" + reason + ")");
    return std::make_shared<Camera>(std::move(searched->sensor));
  }

 private:
  static std::string rangeText(std::pair<double, double> range) {
    char text[80];
    std::snprintf(text, sizeof text, "%.17g:%.17g", range.first, range.second);
    return text;  // read by the CLI's parser, so the CLI's checks and message
  }
  std::string text_;
  std::unique_ptr<FieldSearch> search_;
};

CameraPtr searchFov(const py::object& image, std::pair<double, double> fov_range, std::optional<double> max_value,
                    std::optional<std::string> name, const py::object& catalog) {
  return PyFieldSearch(fov_range, catalog).camera(image, max_value, std::move(name));
}

py::array loadImageArray(const py::object& path) {
  const std::string file = pathOf(path);
  LoadedImage loaded;
  {
    const py::gil_scoped_release released;
    loaded = loadImage(file);
  }
  return arrayOfLoadedImage(std::move(loaded));
}

py::tuple render(const Camera& camera, double ra_deg, double dec_deg, double roll_deg, std::uint64_t seed, bool hot_pixels,
                 const py::object& catalog, const SkyOptions* sky) {
  const Attitude attitude = checkedPointing(ra_deg, dec_deg, roll_deg, "pointing");
  const std::string catalog_path = catalogPathOr(catalog);
  RenderOptions options;
  options.hot_pixels = hot_pixels;
  if (sky) {
    sky->validateForRendering();
    options.sky = sky->everyFrame();
  }
  RenderedFrame frame;
  {
    const py::gil_scoped_release released;
    // Frame 0 of `starcal render --pointing RA,DEC,ROLL --seed SEED` (renderFrames): its seed,
    // and, under a sky, the catalog at its time's epoch.
    const StarCatalog& stars = camera.catalog(catalog_path)->stars;
    frame = options.sky ? renderFrame(camera.sensor(), stars.atEpoch(julianYearOfUtc(*sky->time_utc)), attitude, frameSeed(seed, 0), options)
                        : renderFrame(camera.sensor(), stars, attitude, frameSeed(seed, 0), options);
  }
  frame.truth.sensor = camera.sensor().name;
  const py::object truth = pythonOfJson(toJson(frame.truth));
  return py::make_tuple(imageArrayOf(std::move(frame.adu), frame.width, frame.height), truth);
}

// ---------------------------------------------------------------- the Solution's attributes

// A value that a frame has only when it was identified.
py::object whenSolved(const Solution& solution, const py::object& value) {
  return solution.identification.solved ? value : py::none();
}

std::string describe(const Solution& solution) {
  const Identification& id = solution.identification;
  char text[320];
  if (!id.solved) {
    std::snprintf(text, sizeof text, "<starcal.Solution not solved (%s): %s>", toString(id.failure).c_str(), id.reason.c_str());
  } else {
    std::snprintf(text, sizeof text,
                  "<starcal.Solution solved: centre RA %.4f deg, Dec %+.4f deg, roll %.2f deg, %.3f\"/px, %zu of %d predicted "
                  "stars matched, P(chance) %.1e, residual %.2f px>",
                  id.centre_ra_deg, id.centre_dec_deg, id.attitude.roll_deg, id.pixel_scale_arcsec, id.matches.size(),
                  id.predicted_stars, id.false_match_probability, id.residual_rms_px);
  }
  return text;
}

void bindSolution(py::module_& module) {
  using Self = const Solution&;
  py::class_<Solution, SolutionPtr>(module, "Solution", R"doc(
One frame's identification (what ``starcal identify`` writes as ``<frame>.id.json``), with the spots
it was made from. Sky values are degrees (J2000); the numeric attributes of a frame that was not
identified are None and ``reason`` says why.
)doc")
      .def_property_readonly("solved", [](Self s) { return s.identification.solved; }, "True when the frame was identified.")
      .def_property_readonly("reason", [](Self s) { return s.identification.reason; }, "Why it was not identified (\"\" when solved).")
      .def_property_readonly(
          "failure", [](Self s) { return toString(s.identification.failure); },
          "The kind of that reason (\"none\" when solved; e.g. \"too_few_spots\", \"no_pattern_matched\").")
      .def_property_readonly("image", [](Self s) { return s.identification.image; }, "The image's name as recorded (\"\" for none).")
      .def_property_readonly("width_px", [](Self s) { return s.identification.width_px; }, "Pixels across the frame.")
      .def_property_readonly("height_px", [](Self s) { return s.identification.height_px; }, "Pixels down the frame.")
      .def_property_readonly(
          "centre_ra_deg", [](Self s) { return whenSolved(s, py::float_(s.identification.centre_ra_deg)); },
          "RA of the image centre, pixel ((w-1)/2, (h-1)/2).")
      .def_property_readonly(
          "centre_dec_deg", [](Self s) { return whenSolved(s, py::float_(s.identification.centre_dec_deg)); },
          "Dec of the image centre.")
      .def_property_readonly(
          "roll_deg", [](Self s) { return whenSolved(s, py::float_(s.identification.attitude.roll_deg)); },
          "Roll: the angle from local East to the camera's +x axis, towards North (0: North up, East left).")
      .def_property_readonly(
          "boresight_ra_deg", [](Self s) { return whenSolved(s, py::float_(s.identification.attitude.ra_deg)); },
          "RA of the boresight (through the principal point of camera_estimate).")
      .def_property_readonly(
          "boresight_dec_deg", [](Self s) { return whenSolved(s, py::float_(s.identification.attitude.dec_deg)); },
          "Dec of the boresight.")
      .def_property_readonly(
          "pixel_scale_arcsec", [](Self s) { return whenSolved(s, py::float_(s.identification.pixel_scale_arcsec)); },
          "Arcseconds per pixel at the image centre.")
      .def_property_readonly(
          "false_match_probability", [](Self s) { return whenSolved(s, py::float_(s.identification.false_match_probability)); },
          "The probability that this many matches arose by chance at a wrong attitude.")
      .def_property_readonly(
          "residual_rms_px", [](Self s) { return whenSolved(s, py::float_(s.identification.residual_rms_px)); },
          "RMS distance from the matched spots to where the fit puts their stars (px): the RMS of matches['residual_px'].")
      .def_property_readonly(
          "predicted_stars", [](Self s) { return whenSolved(s, py::int_(s.identification.predicted_stars)); },
          "Catalog stars expected on the frame.")
      .def_property_readonly(
          "principal_point_fitted", [](Self s) { return whenSolved(s, py::bool_(s.identification.principal_point_fitted)); },
          "False: the principal point was held at the nominal value (the matches did not pin it to 2 px).")
      .def_property_readonly(
          "focal_scale", [](Self s) { return whenSolved(s, py::float_(s.identification.focal_scale)); },
          "Fitted focal length / nominal focal length.")
      .def_property_readonly(
          "matches", [](Self s) { return matchArray(s); },
          "Structured array, one record per matched star: spot (index into spots), catalog (b'HR' for the "
          "bundled Bright Star Catalogue, b'HIP' or b'STL' for the deep one) and catalog_id (its number, as in the "
          ".id.json), x_px, y_px (the spot), ra_deg, dec_deg (the catalog's "
          "J2000 position), residual_px (spot to where camera_estimate and the attitude put the star).")
      .def_property_readonly(
          "sky",
          [](Self s) -> py::object {
            if (!s.identification.sky) return py::none();
            return pythonOfJson(toJson(*s.identification.sky));
          },
          "The time and place whose observed sky the frame was identified against (a dict, as the .id.json's "
          "\"sky\"), or None: catalog places.")
      .def_property_readonly(
          "mode", [](Self s) -> py::object {
            if (s.identification.mode.empty()) return py::none();
            return py::str(s.identification.mode);
          },
          "\"tracking\" (the attitude hint confirmed) or \"lost_in_space\" (the hint was stale: mode_note says why); None "
          "without a hint.")
      .def_property_readonly("mode_note", [](Self s) { return s.identification.mode_note; }, "How the hint fared, in words.")
      .def_property_readonly(
          "spots", [](Self s) { return spotArray(s.spots); },
          "The spots identified from (structured array, as starcal.detect returns), brightest first.")
      .def_property_readonly(
          "camera_estimate",
          [](Self s) -> py::object {
            // Only a solved frame has one (an unsolved frame's estimate is no camera at all).
            if (!s.identification.solved) return py::none();
            return py::cast(cameraOfModel(s.identification.camera_estimate, "the identification's camera estimate"));
          },
          "The frame's own fitted camera (focal length, principal point, q1) as a Camera.")
      .def_property_readonly(
          "nominal_camera",
          [](Self s) -> py::object {
            if (!s.identification.nominal_camera) return py::none();
            return py::cast(cameraOfModel(*s.identification.nominal_camera, "the identifications' camera"));
          },
          "The camera the identifier was told (what calibrate starts from).")
      .def_property_readonly(
          "identify_ms", [](Self s) { return s.identification.time_ms; }, "Wall-clock milliseconds the identification took.")
      .def_property_readonly(
          "wcs_header",
          [](Self s) {
            const Identification& id = s.identification;
            return whenSolved(s, py::str(id.solved ? tanSipHeader(id.camera_estimate, id.attitude) : std::string()));
          },
          R"doc(The FITS WCS header (TAN-SIP, 80-character cards ending in END, no newlines) that ``starcal identify``
writes as ``<frame>.wcs``: ``astropy.wcs.WCS(astropy.io.fits.Header.fromstring(solution.wcs_header))``.
CRPIX is 1-based (FITS pixel = starcal pixel + 1). None when not solved.)doc")
      .def("to_json", [](Self s) { return jsonFileText(toJson(s.identification)); },
           R"doc(The identification as the text ``starcal identify`` writes in ``<frame>.id.json`` (spots_file is "":
there is no spots file).)doc")
      .def("__repr__", &describe);
}

}  // namespace

void bindFrames(py::module_& module) {
  bindSolution(module);
  module.def("load_image", &loadImageArray, py::arg("path"), R"doc(
The pixels of an image file (PNG, JPEG, TIFF; FITS through the image plugin) exactly as the CLI reads
them, row-major (height, width): an 8- or 16-bit grey file as uint8/uint16 counts, a colour file as
float32 Rec. 709 luminance in the file's counts (0..255 for 8-bit), a float file as float32.
detect/solve of the array give the CLI's spots, except for a colour file, whose array no longer
says it came from 8-bit data: pass ``max_value=255`` (``2**bits - 1``) with it, or pass the path.
Raises ValueError for a missing, unreadable or corrupt file.
)doc");
  module.def("detect", &detect, py::arg("image"), py::arg("camera") = py::none(), py::kw_only(), py::arg("method") = toString(DetectOptions{}.method),
             py::arg("threshold_sigma") = DetectOptions{}.threshold_sigma, py::arg("max_value") = py::none(),
             py::arg("name") = py::none(), R"doc(
Finds the star spots of a frame, as ``starcal detect`` does.

``image``: a 2-D numpy array (uint8, uint16 or float32; any strides: slices, transposes and
reversed views are read in place, without a contiguous copy first) or the path of an image file.
``camera``: optional; checks the image size, and a camera whose sensor describes its detector
detects with its gain, saturation and PSF width (otherwise nothing is assumed about the detector:
saturation is read from the data). ``method``: "gauss", "iwcog" or "cog". ``threshold_sigma``:
detection threshold in noise sigmas (2..100). ``max_value``: the largest value the data's type
holds (default 255 for uint8, 65535 for uint16, none for float32). ``name``: the image's name.

Returns a structured array, brightest first: x_px, y_px (pixel (0, 0) the centre of the top-left
pixel), flux and peak (background-subtracted, ADU), snr, npix, flags (SPOT_SATURATED,
SPOT_BLENDED, SPOT_CLUTTERED). Raises ValueError for an empty, 3-D or wrongly typed array.
The GIL is released while the pixels are read and detected.
)doc");
  module.def("identify", &identify, py::arg("spots"), py::arg("camera"), py::kw_only(), py::arg("tolerance") = kDefaultFocalTolerance,
             py::arg("name") = py::none(), py::arg("catalog") = py::none(), py::arg("sky") = py::none(),
             py::arg("attitude_hint") = py::none(), py::arg("hint_uncertainty_deg") = kSequenceHintDeg, R"doc(
Identifies spots (as detect returns them, brightest first) with catalog stars, lost in space,
knowing only the nominal camera, as ``starcal identify`` does. ``tolerance``: how far the focal
length may be off, a fraction (by default the CLI's --focal-tolerance default, 15 %). ``catalog``:
a star catalog CSV (default the bundled Bright Star Catalogue). The camera keeps the catalog and
pattern database for later calls. Returns a Solution (not solved, with the reason, when the data
do not identify it). ``sky``: a Sky with a time and site, to identify against the frame's observed
sky (as ``--time``/``--site``). ``attitude_hint``: tracking, as ``--attitude-hint``: where the frame
looks (a solved Solution, the frame before, or (ra_deg, dec_deg, roll_deg)), within
``hint_uncertainty_deg``; when the hint is stale the frame is searched lost in space, and
``Solution.mode`` says which. The GIL is released while identifying.
)doc");
  module.def("solve", &solve, py::arg("image"), py::arg("camera"), py::kw_only(), py::arg("tolerance") = kDefaultFocalTolerance,
             py::arg("method") = toString(DetectOptions{}.method), py::arg("threshold_sigma") = DetectOptions{}.threshold_sigma,
             py::arg("max_value") = py::none(), py::arg("name") = py::none(), py::arg("catalog") = py::none(),
             py::arg("sky") = py::none(), py::arg("attitude_hint") = py::none(), py::arg("hint_uncertainty_deg") = kSequenceHintDeg,
             R"doc(
detect then identify, one frame from its pixels to its stars: the per-frame path of
``starcal run --from-images`` and of ``detect`` + ``identify``, with the same results. Arguments as
for detect and identify; an image of another size than the camera's is refused (ValueError).
``sky``: a Sky (as for identify; with no time, the image's own date); ``attitude_hint``,
``hint_uncertainty_deg``: tracking, as for identify. Returns a Solution. The GIL
is released from reading the pixels to the end.
)doc");
  module.def("track", &track, py::arg("images"), py::arg("camera"), py::kw_only(), py::arg("tolerance") = kDefaultFocalTolerance,
             py::arg("method") = toString(DetectOptions{}.method), py::arg("threshold_sigma") = DetectOptions{}.threshold_sigma,
             py::arg("catalog") = py::none(), py::arg("sky") = py::none(), py::arg("hint_uncertainty_deg") = kSequenceHintDeg,
             R"doc(
A star tracker's sequence, as ``starcal run --from-images DIR --track``: ``images`` (an iterable of
arrays or paths, in the order they were taken) solved one after another, each near the solution
of the frame before it (moved on at the rate of the two before it, within
``hint_uncertainty_deg``; a frame not identified leaves the hint coasting at that rate), lost in
space when the hint is stale. Returns a list of Solutions; ``Solution.mode`` says how each was
identified. Other arguments as for solve.
)doc");
  const std::pair<double, double> default_range{kDefaultSearchedFields.min_deg, kDefaultSearchedFields.max_deg};
  module.def("search_fov", &searchFov, py::arg("image"), py::arg("fov_range") = default_range, py::kw_only(),
             py::arg("max_value") = py::none(), py::arg("name") = py::none(), py::arg("catalog") = py::none(), R"doc(
The camera of a frame whose field of view is not known, as ``--fov-deg MIN:MAX``: the frame's
spots are found (with no camera), every shared database level of ``fov_range`` (degrees across
the width) is searched on them at once, and the camera of the field the identification measures
is returned, as ``Camera.from_fov`` of that field: then ``solve(image, camera)`` and
``calibrate`` go on as with a known field, and give what ``run --from-images --fov-deg MIN:MAX``
gives for the same first frame. Each call loads the levels' databases (a first search builds
them, tens of seconds, then they are cached): for many frames use one FieldSearch. Raises
ValueError for a range outside 0.5..170 deg or narrower than identification supports,
NoSolutionError (with the reason) when no field in the range identifies the frame.
)doc");
  py::class_<PyFieldSearch>(module, "FieldSearch", R"doc(
The field search of ``search_fov`` with its catalogs and pattern databases loaded once:
``FieldSearch((1, 60)).camera(image)`` for each frame of unknown field costs the search alone.
)doc")
      .def(py::init<std::pair<double, double>, const py::object&>(), py::arg("fov_range") = default_range, py::kw_only(),
           py::arg("catalog") = py::none())
      .def("camera", &PyFieldSearch::camera, py::arg("image"), py::kw_only(), py::arg("max_value") = py::none(),
           py::arg("name") = py::none(), "The camera of the frame's field, as search_fov gives it.");
  module.def("render", &render, py::arg("camera"), py::arg("ra_deg"), py::arg("dec_deg"), py::arg("roll_deg"),
             py::arg("seed") = 1, py::kw_only(), py::arg("hot_pixels") = true, py::arg("catalog") = py::none(),
             py::arg("sky") = py::none(), R"doc(
Renders a frame through the sensor's true camera onto its noisy detector: the frame
``starcal render --sensor FILE --pointing RA,DEC,ROLL --seed SEED`` writes as frame_0000 (use a
sensor file with photometry and a detector, e.g. Camera.load("assets/sensors/he2016.json")).
Returns (image, truth): a uint16 array of ADC counts (height, width) and the truth sidecar as a
dict (true and nominal camera, attitude, every star on the frame). ``sky``: a Sky with a time and a
place renders its observed sky (the truth keeps each star's catalog place too).
)doc");
}

}  // namespace starcal::python
