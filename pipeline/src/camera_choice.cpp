#include "starcal/camera_choice.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "starcal/catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/frames.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/run.hpp"
#include "starcal/typed_values.hpp"

namespace starcal {

std::string defaultSensorPath() { return assetPath("sensors/he2016.json"); }

namespace {

// A camera given, not searched.
SearchedField knownCamera(Sensor sensor) {
  SearchedField known;
  known.sensor = std::move(sensor);
  return known;
}

std::string formatted(const char* format, double a, double b = 0.0) {
  char text[96];
  std::snprintf(text, sizeof text, format, a, b);
  return text;
}


}  // namespace

void CameraChoice::setFieldOfView(const std::string& text) {
  fov_range = fieldRangeFromString(text);
  if (fov_range) return;
  char* end = nullptr;
  const double width = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !(width >= kNarrowestGivenFieldDeg && width <= kWidestFieldOfViewDeg)) {
    throw InputError("--fov-deg: '" + text + "' is neither a field of view W nor a range MIN:MAX, in " +
                     formatted("[%g, %g]", kNarrowestGivenFieldDeg, kWidestFieldOfViewDeg) + " deg");
  }
  fov_deg = width;
}

void CameraChoice::validate() const {
  const bool by_field = fov_deg > 0.0 || fov_range.has_value();
  if (by_field && (!sensor.empty() || focal_mm > 0.0)) {
    throw UsageError("--fov-deg gives the camera by its field: give it without --sensor or --focal-mm");
  }
  if (focal_mm > 0.0 && !sensor.empty()) throw UsageError("--focal-mm gives the camera: give it without --sensor");
  if ((focal_mm > 0.0) != (pitch_mm > 0.0)) throw UsageError("--focal-mm and --pitch-mm are given together");
  if (fov_deg > 0.0) requireWithin(fov_deg, kNarrowestGivenFieldDeg, kWidestFieldOfViewDeg, "--fov-deg", "deg");
  if (focal_mm > 0.0) requireWithin(focal_mm, kShortestFocalMm, kLongestFocalMm, "--focal-mm", "mm");
  if (pitch_mm > 0.0) requireWithin(pitch_mm, kSmallestPitchMm, kLargestPitchMm, "--pitch-mm", "mm");
}

Sensor CameraChoice::resolve(int width_px, int height_px, const std::string& fallback, const std::string& what) const {
  if (fov_range) {
    throw UsageError("--fov-deg MIN:MAX searches the field for identify and run --from-images; give this command the camera "
                     "(--fov-deg W, --focal-mm F --pitch-mm P or --sensor FILE)");
  }
  if (fov_deg > 0.0) return sensorFromFieldOfView(width_px, height_px, fov_deg, what);
  if (focal_mm > 0.0) return sensorFromFocalLength(width_px, height_px, focal_mm, pitch_mm, what);
  if (!sensor.empty()) return loadSensor(sensor);
  Sensor preset = loadSensor(fallback);
  if (width_px > 0 && (width_px != preset.nominal.width_px || height_px != preset.nominal.height_px)) {
    throw UsageError(what + ": the data are " + std::to_string(width_px) + "x" + std::to_string(height_px) +
                     " px, not the default camera's (" + fileName(fallback) + ", " + std::to_string(preset.nominal.width_px) + "x" +
                     std::to_string(preset.nominal.height_px) + "): give the camera with --sensor FILE, --fov-deg W, or "
                     "--focal-mm F --pitch-mm P");
  }
  return preset;
}

const FieldSearch& FieldSearches::of(const FieldRange& range, const std::string& catalog) {
  auto& slot = searches_[formatted("%.17g:%.17g/", range.min_deg, range.max_deg) + catalog];
  if (!slot) slot = std::make_unique<FieldSearch>(range, catalog, defaultPatternCacheDir());
  return *slot;
}

SearchedField CameraChoice::search(const std::vector<SpotList>& frames, const std::vector<std::string>& names,
                                   const std::string& catalog, FieldSearches* searches) const {
  FieldSearches own;
  const FieldSearch& field_search = (searches ? *searches : own).of(*fov_range, catalog);
  std::string reason;
  if (const auto searched = searchCamera(field_search, frames, "--fov-deg", &reason)) {
    return {searched->sensor, *fov_range, false, searched->found.width_deg, names[searched->frame], searched->found.levels_searched};
  }
  throw NoSolutionError("--fov-deg " + formatted("%g:%g", fov_range->min_deg, fov_range->max_deg) +
                        ": no field of view in the range identifies any of the first " +
                        std::to_string(std::min<std::size_t>(frames.size(), kFieldSearchFrames)) + " frames (the last: " + reason + ")");
}

std::string CameraChoice::label(const std::string& fallback, const SearchedField& found) const {
  char text[96];
  if (found.range) {
    std::snprintf(text, sizeof text, "%s %g:%g (searched: %.3f)", found.default_range ? "no camera given: fields" : "--fov-deg",
                  found.range->min_deg, found.range->max_deg, found.width_deg);
    return text;
  }
  if (fov_deg > 0.0) return formatted("--fov-deg %g", fov_deg);
  if (focal_mm > 0.0) return formatted("--focal-mm %g --pitch-mm %g", focal_mm, pitch_mm);
  return fileName(sensor.empty() ? fallback : sensor);
}

std::string describeSearch(const SearchedField& found) {
  if (!found.range) return "";
  return formatted("field of view %.3f deg across the width", found.width_deg) + ", searched in " +
         formatted("%g:%g", found.range->min_deg, found.range->max_deg) + (found.default_range ? " (no camera given)" : "") +
         " on " + found.frame + " (" + std::to_string(found.levels_searched) + " database levels at once)";
}

SearchedField cameraOfSpotFiles(const CameraChoice& camera, const std::vector<std::string>& spot_files, const std::string& catalog) {
  if (!camera.searchesField()) {
    const SpotList first = loadSpots(spot_files.front());
    return knownCamera(camera.resolve(first.width_px, first.height_px, defaultSensorPath(), spot_files.front()));
  }
  std::vector<SpotList> frames;
  std::vector<std::string> names;
  for (const auto& file : spot_files) {
    if (frames.size() >= static_cast<std::size_t>(kFieldSearchFrames)) break;
    frames.push_back(loadSpots(file));
    names.push_back(file);
  }
  return camera.search(frames, names, catalog);
}

namespace {

// The field searched on the first images that read, their spots found as for any camera known
// by its geometry alone; a bad image is skipped here and reported later like any bad frame.
SearchedField searchOnImages(const CameraChoice& camera, const std::vector<std::string>& images, const std::string& catalog,
                             FieldSearches* searches) {
  std::vector<SpotList> frames;
  std::vector<std::string> names;
  for (const std::string& path : images) {
    if (frames.size() >= static_cast<std::size_t>(kFieldSearchFrames)) break;
    try {
      frames.push_back(SpotFinder::forSensor(nullptr).detect(loadFrame(path)));
      names.push_back(path);
    } catch (const InputError&) {
    }
  }
  if (frames.empty()) throw InputError(parentDirectory(images.front()) + ": holds no readable image");
  return camera.search(frames, names, catalog, searches);
}

}  // namespace

SearchedField cameraOfRun(const CameraChoice& camera, const std::string& from_images, const std::vector<std::string>& images,
                          const std::string& catalog, FieldSearches* searches) {
  if (from_images.empty()) {
    if (camera.givesGeometry() || camera.searchesField()) {
      throw UsageError("--fov-deg and --focal-mm describe a real camera for --from-images; rendering needs a --sensor file");
    }
    return knownCamera(camera.resolve(0, 0, defaultSensorPath(), ""));
  }
  if (!camera.givesCamera() && !camera.searchesField()) {
    // Photographs of an unknown camera: its field is searched over every field identification supports.
    CameraChoice searched = camera;
    searched.fov_range = kDefaultSearchedFields;
    SearchedField found = searchOnImages(searched, images, catalog, searches);
    found.default_range = true;
    return found;
  }
  if (camera.searchesField()) return searchOnImages(camera, images, catalog, searches);
  if (images.empty()) throw InputError(from_images + ": holds no readable image");
  const FirstFrame first = firstFrameOf(images);  // not a bad file or a thumbnail that sorts first
  return knownCamera(camera.resolve(first.image.image.width, first.image.image.height, defaultSensorPath(), first.path));
}

}  // namespace starcal
