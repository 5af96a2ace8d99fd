#include "starcal/field_search.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "starcal/camera.hpp"
#include "starcal/error.hpp"
#include "starcal/frames.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

double focalPxForField(double width_deg, int width_px) { return 0.5 * width_px / std::tan(0.5 * width_deg * kDegToRad); }
double fieldForFocalPx(double focal_px, int width_px) { return 2.0 * std::atan(0.5 * width_px / focal_px) * kRadToDeg; }

}  // namespace

std::optional<FieldRange> fieldRangeFromString(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) return std::nullopt;
  FieldRange range;
  char* end = nullptr;
  range.min_deg = std::strtod(text.c_str(), &end);
  const bool min_ok = end == text.c_str() + colon;
  range.max_deg = std::strtod(text.c_str() + colon + 1, &end);
  const bool max_ok = colon + 1 < text.size() && *end == '\0';
  if (!min_ok || !max_ok || !(range.min_deg >= 0.5) || !(range.max_deg <= kWidestFieldOfViewDeg) || !(range.min_deg < range.max_deg)) {
    char limit[32];
    std::snprintf(limit, sizeof limit, "%g", kWidestFieldOfViewDeg);
    throw InputError("--fov-deg: '" + text + "' is neither a field of view W nor a range MIN:MAX with 0.5 <= MIN < MAX <= " + limit + " (deg)");
  }
  return range;
}

std::vector<double> fieldLadder(const FieldRange& range, int width_px) {
  // In focal length per pixel width: the rungs are every other shared database level, each
  // accepting its focal length +-tolerance, so that the levels between are its tolerance's ends
  // (and their databases every search's and camera's). From the rung whose tolerance holds the
  // widest field to the first whose tolerance reaches the narrowest.
  static_assert(1.0 + kFieldSearchTolerance == kDatabaseLevelStep, "a rung's tolerance ends are the levels beside it");
  const double shortest = focalPxForField(range.max_deg, width_px) / width_px;
  const double longest = focalPxForField(range.min_deg, width_px) / width_px;
  std::vector<double> fields;
  for (int level = 2 * static_cast<int>(std::lround(0.5 * databaseLevelOf(shortest)));; level += 2) {
    const double focal_widths = databaseLevelFocalWidths(level);
    // No rung narrower than identification supports, even at its tolerance's widest.
    if (fieldForFocalPx(focal_widths * width_px / (1.0 + kFieldSearchTolerance), width_px) < kNarrowestIdentifiedFieldDeg) break;
    // The widest rung's level may lie beyond the widest camera; its tolerance still reaches MAX.
    fields.push_back(std::min(fieldForFocalPx(focal_widths * width_px, width_px), kWidestFieldOfViewDeg));
    if (focal_widths * (1.0 + kFieldSearchTolerance) >= longest) break;
  }
  if (fields.empty()) {
    char text[200];
    std::snprintf(text, sizeof text, "--fov-deg %g:%g: the whole range is narrower than identification supports (%g deg and wider)",
                  range.min_deg, range.max_deg, kNarrowestIdentifiedFieldDeg);
    throw InputError(text);
  }
  return fields;
}

FieldSearch::FieldSearch(FieldRange range, std::string catalog_choice, std::string cache_dir)
    : range_(range), cache_dir_(cache_dir), catalogs_(std::move(catalog_choice), std::move(cache_dir)) {}

const FieldDatabases& FieldSearch::databasesFor(const StarCatalog& catalog, const CameraModel& nominal) const {
  const std::string key = PatternDatabase::cacheFileName(catalog, patternOptionsFor(nominal, catalog)) + "/" +
                          std::to_string(nominal.focal_mm / nominal.pitch_mm);
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = databases_[key];
  if (!slot) slot = std::make_unique<FieldDatabases>(catalog, nominal, kFieldSearchTolerance, cache_dir_);
  return *slot;
}

// Every rung in the told parity first, and only then every rung as a mirror image: a frame that
// is what it was said to be costs no mirrored search on the rungs it fails.
std::optional<FoundField> FieldSearch::search(const SpotList& spots, std::string* reason) const {
  std::string told_reason;
  if (auto found = searchRungs(spots, ParitySearch::kToldOnly, &told_reason)) return found;
  if (reason) *reason = told_reason;  // the reason a user can act on, not the mirror image's
  auto found = searchRungs(spots, ParitySearch::kMirroredOnly, nullptr);
  if (found) found->rungs_tried += static_cast<int>(fieldLadder(range_, spots.width_px).size());
  return found;
}

std::optional<FoundField> FieldSearch::searchRungs(const SpotList& spots, ParitySearch parity, std::string* reason) const {
  FoundField found;
  for (double rung : fieldLadder(range_, spots.width_px)) {
    ++found.rungs_tried;
    const Sensor sensor = sensorFromFieldOfView(spots.width_px, spots.height_px, rung, "--fov-deg");
    const StarCatalog& catalog = catalogs_.forCamera(sensor.nominal);
    FrameStages stages = FrameStages::forSensor(sensor, catalog, databasesFor(catalog, sensor.nominal),
                                                CentroidMethod::kGaussianFit, kFieldSearchTolerance);
    stages.identify_options.explain_beyond_tolerance = false;  // the next rung tries that focal length
    stages.identify_options.parity_search = parity;
    const Identification id = stages.identifyStars(spots);
    if (reason) *reason = id.reason;
    if (!id.solved) continue;
    found.rung_deg = rung;
    found.width_deg = fieldForFocalPx(sensor.nominal.focal_mm / sensor.nominal.pitch_mm * id.focal_scale, spots.width_px);
    return found;
  }
  return std::nullopt;
}

std::optional<SearchedCamera> searchCamera(const FieldSearch& search, const std::vector<SpotList>& frames,
                                           const std::string& what, std::string* reason) {
  if (reason) *reason = "no frame";
  for (std::size_t k = 0; k < frames.size() && k < static_cast<std::size_t>(kFieldSearchFrames); ++k) {
    if (const auto found = search.search(frames[k], reason)) {
      return SearchedCamera{sensorFromFieldOfView(frames[k].width_px, frames[k].height_px, found->width_deg, what), *found,
                            static_cast<int>(k)};
    }
  }
  return std::nullopt;
}

}  // namespace starcal
