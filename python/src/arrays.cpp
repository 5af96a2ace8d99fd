// numpy arrays <-> the library's frames, spots and matches, and the argument checks that mirror the
// CLI's option ranges.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>

#include "bindings.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/frames.hpp"

namespace starcal::python {
namespace {

// The largest side any reader accepts (core's size limits; validateCamera's 50000 px).
constexpr py::ssize_t kMaxSidePx = 50000;

std::string typeName(const py::handle& value) { return py::str(value.get_type().attr("__name__")).cast<std::string>(); }

std::string shapeText(const py::array& array) { return py::str(array.attr("shape")).cast<std::string>(); }

std::string numberText(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

bool isPath(const py::handle& value) {
  return py::isinstance<py::str>(value) || py::isinstance<py::bytes>(value) || py::hasattr(value, "__fspath__");
}

// ---------------------------------------------------------------- images in

PixelType pixelTypeOf(const py::array& array, const std::string& what) {
  // array_t's check compares dtypes as numpy does (byte order included), whatever the strides.
  if (py::isinstance<py::array_t<std::uint8_t>>(array)) return PixelType::kUint8;
  if (py::isinstance<py::array_t<std::uint16_t>>(array)) return PixelType::kUint16;
  if (py::isinstance<py::array_t<float>>(array)) return PixelType::kFloat32;
  throw InputError(what + ": dtype " + py::str(array.dtype()).cast<std::string>() +
                   " is not read; give uint8, uint16 or float32 in native byte order (e.g. image.astype(numpy.float32))");
}

PixelSource pixelSourceOf(const py::array& array, const std::string& what) {
  if (array.ndim() != 2) {
    throw InputError(what + ": has " + std::to_string(array.ndim()) + " dimensions (shape " + shapeText(array) +
                     "); starcal reads one channel, a 2-D array (height, width): convert colour to grey first");
  }
  PixelSource source;
  source.type = pixelTypeOf(array, what);
  source.height = array.shape(0);
  source.width = array.shape(1);
  if (source.width == 0 || source.height == 0) throw InputError(what + ": image has no pixels (shape " + shapeText(array) + ")");
  if (source.width > kMaxSidePx || source.height > kMaxSidePx || source.width * source.height > kMaxImagePixels) {
    throw InputError(what + ": image of " + std::to_string(source.width) + "x" + std::to_string(source.height) +
                     " pixels is larger than starcal accepts (" + std::to_string(kMaxSidePx) + " px a side, " +
                     std::to_string(kMaxImagePixels / 1000000) + " Mpx)");
  }
  source.origin = static_cast<const char*>(array.data());
  source.row_stride = array.strides(0);
  source.column_stride = array.strides(1);
  return source;
}

// The top of the data's type, as loadImage records it for a file of that type: 8/16-bit counts
// clip at 255/65535 and are never believed to be quieter than a count; float data have no top.
double defaultMaxValue(PixelType type) {
  switch (type) {
    case PixelType::kUint8: return 255.0;
    case PixelType::kUint16: return 65535.0;
    case PixelType::kFloat32: return 0.0;
  }
  return 0.0;
}

double checkedMaxValue(double max_value) {
  if (!(std::isfinite(max_value) && max_value >= 0.0)) {
    throw InputError("max_value: " + numberText(max_value) +
                     " must be a finite number >= 0 (the largest value the data's type holds; 0: none, as float data)");
  }
  return max_value;
}

// The pixels row-major and contiguous, read through the array's strides (any sign, any alignment:
// memcpy reads a pixel wherever it lies).
template <class Pixel>
std::vector<Pixel> gatheredPixels(const PixelSource& source) {
  std::vector<Pixel> pixels(static_cast<std::size_t>(source.width * source.height));
  const bool rows_contiguous = source.column_stride == static_cast<py::ssize_t>(sizeof(Pixel));
  for (py::ssize_t y = 0; y < source.height; ++y) {
    const char* row = source.origin + y * source.row_stride;
    Pixel* out = pixels.data() + y * source.width;
    if (rows_contiguous) {
      std::memcpy(out, row, static_cast<std::size_t>(source.width) * sizeof(Pixel));
      continue;
    }
    for (py::ssize_t x = 0; x < source.width; ++x) std::memcpy(out + x, row + x * source.column_stride, sizeof(Pixel));
  }
  return pixels;
}

// The LoadedImage that loadImage makes of a one-channel file of the array's type: integer counts
// with the float frame beside them, or float values (refused when not finite, as a file is).
LoadedImage loadedOfPixels(const PixelSource& source, double max_value, const std::string& what) {
  LoadedImage loaded;
  loaded.channels = 1;
  loaded.max_value = max_value;
  const int width = static_cast<int>(source.width), height = static_cast<int>(source.height);
  loaded.image.width = width;
  loaded.image.height = height;
  if (source.type == PixelType::kFloat32) {
    loaded.bits = 32;
    loaded.image.pixels = gatheredPixels<float>(source);
    for (float v : loaded.image.pixels) {
      if (!std::isfinite(v)) throw InputError(what + ": image holds NaN or infinite pixel values");
    }
    // Only float data (no type top): a float array with one is the luminance of an integer colour
    // file, which loadImage leaves without counts.
    if (max_value == 0.0) loaded.counts = countsIfWhole(loaded.image);
    return loaded;
  }
  if (source.type == PixelType::kUint8) {
    loaded.bits = 8;
    const std::vector<std::uint8_t> bytes = gatheredPixels<std::uint8_t>(source);
    loaded.counts = Image16{width, height, std::vector<std::uint16_t>(bytes.begin(), bytes.end())};
  } else {
    loaded.bits = 16;
    loaded.counts = Image16{width, height, gatheredPixels<std::uint16_t>(source)};
  }
  // The float frame follows from the counts (saturationLevelOf reads it).
  loaded.image.pixels.assign(loaded.counts.pixels.begin(), loaded.counts.pixels.end());
  return loaded;
}

template <class T>
py::array_t<T> ownedArray(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<T>(std::move(values));
  const py::capsule owner(owned, [](void* pointer) { delete static_cast<std::vector<T>*>(pointer); });
  return py::array_t<T>(std::move(shape), owned->data(), owner);
}

// ---------------------------------------------------------------- structured arrays

struct SpotRecord {
  double x_px, y_px, flux, peak, snr;
  std::int32_t npix;
  std::uint8_t flags;
};
struct MatchRecord {
  std::int32_t spot;
  char catalog[4];  // "HR", "HIP", "STL", NUL-padded
  std::int64_t catalog_id;
  double x_px, y_px, ra_deg, dec_deg, residual_px;
};

struct FieldLayout {
  const char* name;
  const char* format;
  std::size_t offset;
};

// Made when asked for, not at import: creating a dtype imports numpy, which takes longer than the
// rest of `import starcal`.
py::dtype recordDtype(std::initializer_list<FieldLayout> fields, std::size_t itemsize) {
  py::list names, formats, offsets;
  for (const FieldLayout& field : fields) {
    names.append(field.name);
    formats.append(field.format);
    offsets.append(field.offset);
  }
  return py::dtype(names, formats, offsets, static_cast<py::ssize_t>(itemsize));
}

py::dtype spotDtype() {
  return recordDtype({{"x_px", "f8", offsetof(SpotRecord, x_px)},
                      {"y_px", "f8", offsetof(SpotRecord, y_px)},
                      {"flux", "f8", offsetof(SpotRecord, flux)},
                      {"peak", "f8", offsetof(SpotRecord, peak)},
                      {"snr", "f8", offsetof(SpotRecord, snr)},
                      {"npix", "i4", offsetof(SpotRecord, npix)},
                      {"flags", "u1", offsetof(SpotRecord, flags)}},
                     sizeof(SpotRecord));
}

py::dtype matchDtype() {
  return recordDtype({{"spot", "i4", offsetof(MatchRecord, spot)},
                      {"catalog", "S4", offsetof(MatchRecord, catalog)},
                      {"catalog_id", "i8", offsetof(MatchRecord, catalog_id)},
                      {"x_px", "f8", offsetof(MatchRecord, x_px)},
                      {"y_px", "f8", offsetof(MatchRecord, y_px)},
                      {"ra_deg", "f8", offsetof(MatchRecord, ra_deg)},
                      {"dec_deg", "f8", offsetof(MatchRecord, dec_deg)},
                      {"residual_px", "f8", offsetof(MatchRecord, residual_px)}},
                     sizeof(MatchRecord));
}

// The records of a new structured array, zeroed first so that its padding bytes are too (tobytes()
// and hashes of equal arrays are then equal); fields are written one by one, never the padding.
template <class Record>
Record* zeroedRecordsOf(py::array& array) {
  std::memset(array.mutable_data(), 0, static_cast<std::size_t>(array.nbytes()));
  return static_cast<Record*>(array.mutable_data());
}

std::uint8_t flagsOf(const Spot& spot) {
  return static_cast<std::uint8_t>((spot.saturated ? kSpotSaturated : 0) | (spot.blended ? kSpotBlended : 0) |
                                   (spot.cluttered ? kSpotCluttered : 0));
}

// One field of a structured array as contiguous values of type T (numpy converts), or nothing
// when the array has no such field.
template <class T>
std::optional<std::vector<T>> fieldValues(const py::array& records, const char* field) {
  if (!records.dtype().attr("names").contains(field)) return std::nullopt;
  const py::object column = records[py::str(field)];
  const auto values = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(column);
  if (!values) throw InputError(std::string("spots: field '") + field + "' is not numeric");
  return std::vector<T>(values.data(), values.data() + values.size());
}

void requireFinite(double value, std::size_t index, const char* field) {
  if (!std::isfinite(value)) throw InputError("spots[" + std::to_string(index) + "]: " + field + " must be finite");
}

}  // namespace

// ---------------------------------------------------------------- images

ImageArgument imageArgument(const py::object& image, std::optional<double> max_value, std::optional<std::string> name) {
  ImageArgument argument;
  if (isPath(image)) {
    if (max_value) throw InputError("max_value: an image file's type gives it; pass max_value only with an array");
    argument.path = pathOf(image);
    // As `starcal detect` records the image: the path as given.
    argument.name = name.value_or(*argument.path);
    argument.what = *argument.path;
    return argument;
  }
  argument.name = name.value_or("");
  argument.what = argument.name.empty() ? "image array" : argument.name;
  if (!py::isinstance<py::array>(image)) {
    throw py::type_error(argument.what + ": expected a 2-D numpy array (uint8, uint16 or float32) or a path, got " + typeName(image));
  }
  argument.pixels = pixelSourceOf(py::reinterpret_borrow<py::array>(image), argument.what);
  argument.max_value = max_value ? checkedMaxValue(*max_value) : defaultMaxValue(argument.pixels.type);
  argument.array = image;
  return argument;
}

LoadedImage loadImageArgument(const ImageArgument& argument) {
  if (argument.path) return loadFrame(*argument.path);  // as the commands load a frame: a thumbnail is refused by name
  return loadedOfPixels(argument.pixels, argument.max_value, argument.what);
}

py::array arrayOfLoadedImage(LoadedImage loaded) {
  const py::ssize_t width = loaded.image.width, height = loaded.image.height;
  const bool integer_file = loaded.max_value > 0.0 && !loaded.counts.pixels.empty();
  if (integer_file && loaded.bits <= 8) {
    std::vector<std::uint8_t> bytes(loaded.counts.pixels.begin(), loaded.counts.pixels.end());
    return ownedArray(std::move(bytes), {height, width});
  }
  if (integer_file) return ownedArray(std::move(loaded.counts.pixels), {height, width});
  return ownedArray(std::move(loaded.image.pixels), {height, width});
}

py::array_t<std::uint16_t> imageArrayOf(std::vector<std::uint16_t>&& pixels, int width, int height) {
  return ownedArray(std::move(pixels), {height, width});
}

// ---------------------------------------------------------------- spots and matches

py::array spotArray(const SpotList& spots) {
  py::array records(spotDtype(), static_cast<py::ssize_t>(spots.spots.size()));
  SpotRecord* out = zeroedRecordsOf<SpotRecord>(records);
  for (const Spot& spot : spots.spots) {
    out->x_px = spot.x_px;
    out->y_px = spot.y_px;
    out->flux = spot.flux;
    out->peak = spot.peak;
    out->snr = spot.snr;
    out->npix = spot.npix;
    out->flags = flagsOf(spot);
    ++out;
  }
  return records;
}

SpotList spotListOfArray(const py::object& spots, const Sensor& sensor, const std::string& name) {
  if (!py::isinstance<py::array>(spots)) throw py::type_error("spots: expected the structured array starcal.detect returns, got " + typeName(spots));
  const auto records = py::reinterpret_borrow<py::array>(spots);
  if (!records.dtype().has_fields() || !records.dtype().attr("names").contains("x_px") ||
      !records.dtype().attr("names").contains("y_px")) {
    throw InputError("spots: a structured array with fields x_px and y_px (and flux, peak, snr, npix, flags) is needed, as "
                     "starcal.detect returns; this one has dtype " + py::str(records.dtype()).cast<std::string>());
  }
  if (records.ndim() != 1) throw InputError("spots: must be 1-D, one record per spot (shape " + shapeText(records) + ")");
  const std::size_t count = static_cast<std::size_t>(records.size());
  const auto column = [&](const char* field) { return fieldValues<double>(records, field).value_or(std::vector<double>(count, 0.0)); };
  const std::vector<double> x = column("x_px"), y = column("y_px"), flux = column("flux"), peak = column("peak"), snr = column("snr");
  const std::vector<std::int64_t> npix = fieldValues<std::int64_t>(records, "npix").value_or(std::vector<std::int64_t>(count, 0));
  const std::vector<std::int64_t> flags = fieldValues<std::int64_t>(records, "flags").value_or(std::vector<std::int64_t>(count, 0));

  SpotList list;
  list.image = name;
  list.width_px = sensor.nominal.width_px;
  list.height_px = sensor.nominal.height_px;
  for (std::size_t i = 0; i < count; ++i) {
    const std::pair<double, const char*> numbers[] = {{x[i], "x_px"}, {y[i], "y_px"}, {flux[i], "flux"}, {peak[i], "peak"}, {snr[i], "snr"}};
    for (const auto& [value, field] : numbers) requireFinite(value, i, field);
    // The check spotListFromJson makes of a .spots.json: a spot is on the camera's image.
    if (x[i] < -0.5 || y[i] < -0.5 || x[i] > list.width_px - 0.5 || y[i] > list.height_px - 0.5) {
      throw InputError("spots[" + std::to_string(i) + "]: x_px (with y_px) lies outside the " + std::to_string(list.width_px) + "x" +
                       std::to_string(list.height_px) + " image");
    }
    Spot spot;
    spot.x_px = x[i];
    spot.y_px = y[i];
    spot.flux = flux[i];
    spot.peak = peak[i];
    spot.snr = snr[i];
    spot.npix = static_cast<int>(std::clamp<std::int64_t>(npix[i], 0, 1 << 30));
    spot.saturated = flags[i] & kSpotSaturated;
    spot.blended = flags[i] & kSpotBlended;
    spot.cluttered = flags[i] & kSpotCluttered;
    list.spots.push_back(spot);
  }
  return list;
}

py::array matchArray(const Solution& solution) {
  const Identification& id = solution.identification;
  py::array records(matchDtype(), static_cast<py::ssize_t>(id.matches.size()));
  MatchRecord* out = zeroedRecordsOf<MatchRecord>(records);
  const StarCatalog& catalog = solution.catalog->stars;
  const Eigen::Matrix3d camera_from_inertial = cameraFromInertial(id.attitude);
  const double unknown = std::nan("");
  for (const StarMatch& match : id.matches) {
    out->spot = match.spot;
    const std::string code = catalogueCode(match.catalog_id.catalogue);
    std::memcpy(out->catalog, code.data(), std::min(code.size(), sizeof out->catalog));
    out->catalog_id = match.catalog_id.number;
    out->x_px = match.x_px;
    out->y_px = match.y_px;
    out->ra_deg = out->dec_deg = out->residual_px = unknown;
    if (const int index = catalog.indexOf(match.catalog_id); index >= 0) {
      const CatalogStar& star = catalog.stars()[index];
      out->ra_deg = star.ra_deg;
      out->dec_deg = star.dec_deg;
      // Where the frame's own fitted camera and attitude put the star: the identifier's residual.
      if (const auto predicted = pixelFromBearing(id.camera_estimate, camera_from_inertial * star.unit)) {
        out->residual_px = (*predicted - Eigen::Vector2d(match.x_px, match.y_px)).norm();
      }
    }
    ++out;
  }
  return records;
}

// ---------------------------------------------------------------- small values

py::array_t<double> matrixArray(const Eigen::MatrixXd& matrix) {
  py::array_t<double> array({static_cast<py::ssize_t>(matrix.rows()), static_cast<py::ssize_t>(matrix.cols())});
  auto out = array.mutable_unchecked<2>();
  for (Eigen::Index r = 0; r < matrix.rows(); ++r) {
    for (Eigen::Index c = 0; c < matrix.cols(); ++c) out(r, c) = matrix(r, c);
  }
  return array;
}

py::tuple openCvArrays(const CameraModel& camera) {
  const OpenCvCamera opencv = toOpenCv(camera);
  Eigen::MatrixXd camera_matrix(3, 3);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) camera_matrix(r, c) = opencv.camera_matrix(r, c);
  }
  py::array_t<double> distortion(static_cast<py::ssize_t>(opencv.distortion.total()));
  for (py::ssize_t i = 0; i < distortion.size(); ++i) distortion.mutable_at(i) = opencv.distortion.at<double>(0, static_cast<int>(i));
  return py::make_tuple(matrixArray(camera_matrix), distortion);
}

py::object pythonOfJson(const nlohmann::json& json) { return py::module_::import("json").attr("loads")(json.dump()); }

std::string jsonFileText(const nlohmann::json& json) { return json.dump(2) + "\n"; }

// ---------------------------------------------------------------- argument checks

void checkFocalTolerance(double tolerance) {
  if (!(tolerance >= kNarrowestFocalTolerance && tolerance <= kWidestFocalTolerance)) {
    throw InputError("tolerance: " + numberText(tolerance) + " must lie in [" + numberText(kNarrowestFocalTolerance) + ", " +
                     numberText(kWidestFocalTolerance) + "], a fraction of the focal length (the CLI's --focal-tolerance " +
                     numberText(100.0 * kNarrowestFocalTolerance) + ".." + numberText(100.0 * kWidestFocalTolerance) + " %)");
  }
}

void checkThreshold(double threshold_sigma) {
  if (!(threshold_sigma >= kLowestDetectionThresholdSigma && threshold_sigma <= kHighestDetectionThresholdSigma)) {
    throw InputError("threshold_sigma: " + numberText(threshold_sigma) + " must lie in [" + numberText(kLowestDetectionThresholdSigma) +
                     ", " + numberText(kHighestDetectionThresholdSigma) + "] (the CLI's --threshold)");
  }
}

std::string catalogPathOr(const py::object& catalog) { return catalog.is_none() ? std::string(kAutomaticCatalog) : pathOf(catalog); }

std::string pathOf(const py::object& path) {
  if (!isPath(path)) throw py::type_error("expected a path (str or os.PathLike), got " + typeName(path));
  // The file system's own bytes, whatever the name's encoding.
  const py::bytes encoded = py::module_::import("os").attr("fsencode")(path);
  return static_cast<std::string>(encoded);
}

}  // namespace starcal::python
