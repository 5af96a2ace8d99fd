#include "starcal/json_io.hpp"

#include "starcal/sky.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string_view>
#include <utility>
#include <vector>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/names.hpp"

namespace starcal {

// ---------------------------------------------------------------- FieldReader

FieldReader::FieldReader(const Json& object, std::string file, std::string prefix)
    : object_(object), file_(std::move(file)), prefix_(std::move(prefix)) {
  if (!object_.is_object()) {
    throw InputError(file_ + ": " + (prefix_.empty() ? std::string("top level") : "field '" + prefix_ + "'") +
                     " must be a JSON object");
  }
}

std::string FieldReader::fieldName(const char* key) const {
  return prefix_.empty() ? std::string(key) : prefix_ + "." + key;
}

void FieldReader::fail(const char* key, const std::string& problem) const {
  throw InputError(file_ + ": field '" + fieldName(key) + "' " + problem);
}

const Json* FieldReader::find(const char* key) const {
  const auto it = object_.find(key);
  return it == object_.end() || it->is_null() ? nullptr : &*it;
}

bool FieldReader::has(const char* key) const { return find(key) != nullptr; }

double FieldReader::number(const char* key) const {
  const Json* value = find(key);
  if (!value) fail(key, "is missing");
  if (!value->is_number()) fail(key, "must be a number");
  const double number = value->get<double>();
  if (!std::isfinite(number)) fail(key, "must be finite");
  return number;
}

double FieldReader::number(const char* key, double fallback) const {
  return has(key) ? number(key) : fallback;
}

namespace {

// Integer literals are compared as the integers they are: through a double a 64-bit value would
// be rounded first. A float counts when it is whole (2.0 is 2; every int is exact as a double).
bool isWholeNumberIn(const Json& value, long long low, long long high) {
  if (value.is_number_unsigned()) return high >= 0 && value.get<std::uint64_t>() <= static_cast<std::uint64_t>(high);
  if (value.is_number_integer()) return value.get<std::int64_t>() >= low && value.get<std::int64_t>() <= high;
  if (!value.is_number()) return false;
  const double number = value.get<double>();
  return number == std::floor(number) && number >= static_cast<double>(low) && number <= static_cast<double>(high);
}

}  // namespace

int FieldReader::integer(const char* key) const {
  constexpr int kLowest = std::numeric_limits<int>::min();
  constexpr int kHighest = std::numeric_limits<int>::max();
  const Json* value = find(key);
  if (!value) fail(key, "is missing");
  if (!isWholeNumberIn(*value, kLowest, kHighest)) {
    fail(key, "must be an integer from " + std::to_string(kLowest) + " to " + std::to_string(kHighest));
  }
  return value->get<int>();
}

int FieldReader::integer(const char* key, int fallback) const {
  return has(key) ? integer(key) : fallback;
}

std::uint64_t FieldReader::wholeNumber(const char* key, std::uint64_t fallback) const {
  const Json* value = find(key);
  if (!value) return fallback;
  // Only an integer literal is exact: a float (even 5.0) or a literal of 2^64 or more, which the
  // parser keeps as a double, may already have been rounded.
  const bool exact = value->is_number_unsigned() || (value->is_number_integer() && value->get<std::int64_t>() >= 0);
  if (!exact) fail(key, "must be a whole number from 0 to " + std::to_string(std::numeric_limits<std::uint64_t>::max()));
  return value->get<std::uint64_t>();
}

std::string FieldReader::text(const char* key) const {
  const Json* value = find(key);
  if (!value) fail(key, "is missing");
  if (!value->is_string()) fail(key, "must be a string");
  return value->get<std::string>();
}

std::string FieldReader::text(const char* key, const std::string& fallback) const {
  return has(key) ? text(key) : fallback;
}

bool FieldReader::boolean(const char* key, bool fallback) const {
  const Json* value = find(key);
  if (!value) return fallback;
  if (!value->is_boolean()) fail(key, "must be true or false");
  return value->get<bool>();
}

FieldReader FieldReader::object(const char* key) const {
  const Json* value = find(key);
  if (!value) fail(key, "is missing");
  if (!value->is_object()) fail(key, "must be a JSON object");
  return FieldReader(*value, file_, fieldName(key));
}

const Json& FieldReader::array(const char* key) const {
  const Json* value = find(key);
  if (!value) fail(key, "is missing");
  if (!value->is_array()) fail(key, "must be an array");
  return *value;
}

FieldReader FieldReader::element(const Json& item, const char* array_key, std::size_t index) const {
  const std::string name = fieldName(array_key) + "[" + std::to_string(index) + "]";
  if (!item.is_object()) throw InputError(file_ + ": field '" + name + "' must be a JSON object");
  return FieldReader(item, file_, name);
}

// ---------------------------------------------------------------- files

// Does the text start like an image file (PNG, JPEG, TIFF, FITS)? Then "not valid JSON" would
// not tell the user what went wrong: an image given where a sidecar was wanted.
bool startsLikeAnImage(const std::string& text) {
  for (const std::string_view magic : {std::string_view("\x89PNG", 4), std::string_view("\xFF\xD8\xFF", 3),
                                       std::string_view("II*\0", 4), std::string_view("MM\0*", 4), std::string_view("SIMPLE  =", 9)}) {
    if (std::string_view(text).substr(0, magic.size()) == magic) return true;
  }
  return false;
}

Json readJsonFile(const std::string& path) {
  const std::string text = readTextFile(path);
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw InputError(path + ": file is empty");
  try {
    return Json::parse(text);
  } catch (const Json::parse_error& error) {
    if (startsLikeAnImage(text)) throw InputError(path + ": is an image, not a JSON file (detect it first: starcal detect)");
    throw InputError(path + ": not valid JSON (at byte " + std::to_string(error.byte) + ")");
  } catch (const Json::exception& error) {  // e.g. a number too large for a double
    throw InputError(path + ": not usable JSON (" + std::string(error.what()) + ")");
  }
}

void writeJsonFile(const std::string& path, const Json& value, Durability durability) {
  writeFileAtomically(path, value.dump(2) + "\n", durability);
}

// ---------------------------------------------------------------- camera, attitude

Json toJson(const CameraModel& c) {
  Json j = {{"focal_mm", c.focal_mm}, {"cx_mm", c.cx_mm},       {"cy_mm", c.cy_mm},
            {"pitch_mm", c.pitch_mm}, {"width_px", c.width_px}, {"height_px", c.height_px},
            {"q1", c.q1},             {"q2", c.q2},             {"q3", c.q3}};
  if (!c.pitch_known) j["pitch_known"] = false;  // the pitch is kAssumedPitchMm, nobody's measurement
  if (c.distortion_model != DistortionModel::kRadial) {
    // OpenCV's five always (the fisheye's four), the rational and thin-prism terms when the lens has them.
    j.erase("q1");
    j.erase("q2");
    j.erase("q3");
    Json d = {{"model", distortionModelName(c.distortion_model)}};
    for (CameraParameter p : parametersOfModel(c.distortion_model)) {
      if (groupOf(p) != ParameterGroup::kDistortion) continue;
      const bool basic = c.distortion_model == DistortionModel::kFisheye || p == CameraParameter::kK1 || p == CameraParameter::kK2 || p == CameraParameter::kK3 ||
                         p == CameraParameter::kP1 || p == CameraParameter::kP2;
      if (basic || parameterValue(c, p) != 0.0) d[parameterName(p)] = parameterValue(c, p);
    }
    j["distortion"] = d;
  }
  if (c.parity < 0) j["parity"] = -1;
  return j;
}

void distortionFromJson(const FieldReader& f, CameraModel& c) {
  const std::string name = f.text("model");
  const auto model = distortionModelFromName(name);
  if (!model) f.fail("model", "'" + name + "' is not a distortion model (radial, brown_conrady, fisheye)");
  c.distortion_model = *model;
  for (const CameraParameterInfo& info : kCameraParameters) {
    if (info.group != ParameterGroup::kDistortion || !f.has(info.name)) continue;
    if (slotOf(*model, info.parameter) < 0) f.fail(info.name, std::string("is not a term of the ") + name + " model");
    setParameter(c, info.parameter, f.number(info.name));
  }
}

CameraModel cameraFromJson(const FieldReader& f) {
  CameraModel c;
  c.focal_mm = f.number("focal_mm");
  c.cx_mm = f.number("cx_mm", 0.0);
  c.cy_mm = f.number("cy_mm", 0.0);
  // A camera nobody gave the pitch of: the assumed one, said so.
  c.pitch_known = f.has("pitch_mm") && f.boolean("pitch_known", true);
  c.pitch_mm = c.pitch_known || f.has("pitch_mm") ? f.number("pitch_mm") : kAssumedPitchMm;
  c.width_px = f.integer("width_px");
  c.height_px = f.integer("height_px");
  c.q1 = f.number("q1", 0.0);
  c.q2 = f.number("q2", 0.0);
  c.q3 = f.number("q3", 0.0);
  if (f.has("distortion")) {
    for (const char* key : {"q1", "q2", "q3"}) {
      if (f.has(key)) f.fail(key, "is given twice: here and in 'distortion' (give the distortion once)");
    }
    distortionFromJson(f.object("distortion"), c);
  }
  c.parity = f.integer("parity", 1);
  if (c.parity != 1 && c.parity != -1) f.fail("parity", "must be 1 or -1 (-1: a mirror image)");
  return c;
}

Json toJson(const Attitude& a) {
  const Eigen::Quaterniond q = quaternionFromAttitude(a);
  return {{"ra_deg", a.ra_deg},
          {"dec_deg", a.dec_deg},
          {"roll_deg", a.roll_deg},
          {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
}

Attitude attitudeFromJson(const FieldReader& f) {
  Attitude a;
  a.ra_deg = f.number("ra_deg");
  a.dec_deg = f.number("dec_deg");
  a.roll_deg = f.number("roll_deg");
  if (std::abs(a.dec_deg) > 90.0) f.fail("dec_deg", "must lie in [-90, 90]");
  return a;
}

// ---------------------------------------------------------------- star ids

// A star id as two fields: "catalog_id" (the number) and "catalog" ("HIP", "STL"), the latter
// left out for HR, the bundled catalogue, so that files of HR stars read as they always did.
void addStarId(Json& out, const StarId& id) {
  out["catalog_id"] = id.number;
  if (id.catalogue != Catalogue::kHR) out["catalog"] = catalogueCode(id.catalogue);
}

StarId starIdFrom(const FieldReader& f) {
  StarId id;
  const std::string code = f.text("catalog", "HR");
  const auto catalogue = catalogueFromCode(code);
  if (!catalogue) f.fail("catalog", "must be \"HR\", \"HIP\" or \"STL\", not \"" + code + "\"");
  id.catalogue = *catalogue;
  const std::uint64_t number = f.wholeNumber("catalog_id", 0);
  if (number < 1 || number > static_cast<std::uint64_t>(9 * kStellariumLevelStride)) {
    f.fail("catalog_id", "must be a positive catalogue number");
  }
  id.number = static_cast<std::int64_t>(number);
  return id;
}

// ---------------------------------------------------------------- truth

Json toJson(const FrameTruth& t) {
  Json stars = Json::array();
  for (const auto& s : t.stars) {
    Json star = {{"mag", s.mag},
                     {"x_px", s.x_px},
                     {"y_px", s.y_px},
                     {"x_ideal_px", s.x_ideal_px},
                     {"y_ideal_px", s.y_ideal_px},
                     {"electrons", s.electrons},
                     {"on_detector", s.on_detector}};
    if (s.catalog_x_px) {
      star["catalog_x_px"] = *s.catalog_x_px;
      star["catalog_y_px"] = *s.catalog_y_px;
    }
    addStarId(star, s.catalog_id);
    stars.push_back(std::move(star));
  }
  Json truth = {{"image", t.image},
          {"sensor", t.sensor},
          {"seed", t.seed},
          {"true_camera", toJson(t.true_camera)},
          {"nominal_camera", toJson(t.nominal_camera)},
          {"attitude", toJson(t.attitude)},
          {"psf_sigma_px", t.psf_sigma_px},
          {"background_e_per_px", t.background_e_per_px},
          {"read_noise_e", t.read_noise_e},
          {"gain_e_per_adu", t.gain_e_per_adu},
          {"bias_adu", t.bias_adu},
          {"stars", stars}};
  if (t.sky) truth["sky"] = toJson(*t.sky);
  if (t.motion) {
    const Eigen::Vector3d& w = t.motion->rate_deg_per_s;
    truth["motion"] = {{"rate_deg_per_s", {w.x(), w.y(), w.z()}}, {"exposure_s", t.motion->exposure_s}, {"time_s", t.motion->time_s}};
  }
  if (t.clutter) {
    Json& clutter = truth["clutter"] = {{"cosmic_rays", t.clutter->cosmic_rays}, {"stray_light_fraction", t.clutter->stray_light_fraction}};
    if (t.clutter->hot_pixels) clutter["hot_pixels"] = *t.clutter->hot_pixels;
  }
  return truth;
}

FrameTruth truthFromJson(const Json& json, const std::string& file) {
  const FieldReader top(json, file);
  FrameTruth t;
  t.image = top.text("image");
  t.sensor = top.text("sensor", "");
  t.seed = top.wholeNumber("seed", 0);
  t.true_camera = cameraFromJson(top.object("true_camera"));
  t.nominal_camera = cameraFromJson(top.object("nominal_camera"));
  validateCamera(t.true_camera, file, "true_camera");
  validateCamera(t.nominal_camera, file, "nominal_camera");
  t.attitude = attitudeFromJson(top.object("attitude"));
  t.psf_sigma_px = top.number("psf_sigma_px");
  t.background_e_per_px = top.number("background_e_per_px");
  t.read_noise_e = top.number("read_noise_e");
  t.gain_e_per_adu = top.number("gain_e_per_adu");
  t.bias_adu = top.number("bias_adu", 0.0);
  if (top.has("sky")) t.sky = observationFromJson(top.object("sky"));
  if (top.has("motion")) {
    const FieldReader m = top.object("motion");
    const Json& rate = m.array("rate_deg_per_s");
    if (rate.size() != 3 || !rate[0].is_number() || !rate[1].is_number() || !rate[2].is_number()) {
      m.fail("rate_deg_per_s", "must be an array of 3 numbers");
    }
    t.motion = FrameMotion{{rate[0].get<double>(), rate[1].get<double>(), rate[2].get<double>()},
                           m.number("exposure_s"), m.number("time_s", 0.0)};
  }
  if (top.has("clutter")) {
    const FieldReader c = top.object("clutter");
    Clutter clutter;
    if (c.has("hot_pixels")) clutter.hot_pixels = c.integer("hot_pixels");
    clutter.cosmic_rays = c.integer("cosmic_rays", 0);
    clutter.stray_light_fraction = c.number("stray_light_fraction", 0.0);
    t.clutter = clutter;
  }
  const Json& stars = top.array("stars");
  for (std::size_t i = 0; i < stars.size(); ++i) {
    const FieldReader f = top.element(stars[i], "stars", i);
    TruthStar s;
    s.catalog_id = starIdFrom(f);
    s.mag = f.number("mag");
    s.x_px = f.number("x_px");
    s.y_px = f.number("y_px");
    s.x_ideal_px = f.number("x_ideal_px");
    s.y_ideal_px = f.number("y_ideal_px");
    s.electrons = f.number("electrons");
    s.on_detector = f.boolean("on_detector", true);
    if (f.has("catalog_x_px")) {
      s.catalog_x_px = f.number("catalog_x_px");
      s.catalog_y_px = f.number("catalog_y_px");
    }
    t.stars.push_back(s);
  }
  return t;
}

FrameTruth loadTruth(const std::string& path) { return truthFromJson(readJsonFile(path), path); }

// ---------------------------------------------------------------- spots

Json toJson(const SpotList& list) {
  Json spots = Json::array();
  for (const auto& s : list.spots) {
    spots.push_back({{"x_px", s.x_px},
                     {"y_px", s.y_px},
                     {"flux", s.flux},
                     {"peak", s.peak},
                     {"snr", s.snr},
                     {"npix", s.npix},
                     {"saturated", s.saturated},
                     {"blended", s.blended},
                     {"cluttered", s.cluttered}});
    if (s.length_px > 0.0) {
      spots.back()["length_px"] = s.length_px;
      spots.back()["angle_deg"] = s.angle_deg;
      spots.back()["elongation"] = s.elongation;
    }
  }
  Json out = {{"image", list.image},         {"width_px", list.width_px},
              {"height_px", list.height_px}, {"method", list.method},
              {"background_adu", list.background_adu}, {"noise_adu", list.noise_adu},
              {"spots", spots}};
  if (list.epoch_year) {
    out["epoch_year"] = *list.epoch_year;
    out["epoch_source"] = list.epoch_source;
  }
  if (!list.time_utc.empty()) out["time_utc"] = list.time_utc;
  if (!list.note.empty()) out["note"] = list.note;
  if (list.rejected_spikes > 0 || list.rejected_tracks > 0) {
    out["rejected"] = {{"spikes", list.rejected_spikes}, {"tracks", list.rejected_tracks}};
  }
  return out;
}

SpotList spotListFromJson(const Json& json, const std::string& file) {
  const FieldReader top(json, file);
  SpotList list;
  list.image = top.text("image", "");
  list.width_px = top.integer("width_px");
  list.height_px = top.integer("height_px");
  if (list.width_px < 1 || list.height_px < 1 || list.width_px > 50000 || list.height_px > 50000) {
    top.fail("width_px", "and height_px must be in [1, 50000]");
  }
  list.method = top.text("method", "");
  list.background_adu = top.number("background_adu", 0.0);
  list.noise_adu = top.number("noise_adu", 0.0);
  list.note = top.text("note", "");
  if (top.has("rejected")) {
    const FieldReader rejected = top.object("rejected");
    list.rejected_spikes = rejected.integer("spikes", 0);
    list.rejected_tracks = rejected.integer("tracks", 0);
  }
  if (top.has("epoch_year")) {
    list.epoch_year = top.number("epoch_year");
    if (*list.epoch_year < 1000.0 || *list.epoch_year > 3000.0) top.fail("epoch_year", "must be a year from 1000 to 3000");
    list.epoch_source = top.text("epoch_source", "");
  }
  list.time_utc = top.text("time_utc", "");
  if (!list.time_utc.empty()) {
    try {
      julianYearOfUtc(list.time_utc, "time_utc");
    } catch (const UsageError& error) {
      top.fail("time_utc", error.what());
    }
  }
  const Json& spots = top.array("spots");
  for (std::size_t i = 0; i < spots.size(); ++i) {
    const FieldReader f = top.element(spots[i], "spots", i);
    Spot s;
    s.x_px = f.number("x_px");
    s.y_px = f.number("y_px");
    if (s.x_px < -0.5 || s.y_px < -0.5 || s.x_px > list.width_px - 0.5 || s.y_px > list.height_px - 0.5) {
      f.fail("x_px", "(with y_px) lies outside the " + std::to_string(list.width_px) + "x" +
                         std::to_string(list.height_px) + " image");
    }
    s.flux = f.number("flux", 0.0);
    s.peak = f.number("peak", 0.0);
    s.snr = f.number("snr", 0.0);
    s.npix = f.integer("npix", 0);
    s.saturated = f.boolean("saturated", false);
    s.blended = f.boolean("blended", false);
    s.cluttered = f.boolean("cluttered", false);
    s.length_px = f.number("length_px", 0.0);
    s.angle_deg = f.number("angle_deg", 0.0);
    s.elongation = f.number("elongation", 1.0);
    list.spots.push_back(s);
  }
  return list;
}

SpotList loadSpots(const std::string& path) { return spotListFromJson(readJsonFile(path), path); }

// ---------------------------------------------------------------- identification

Json toJson(const Identification& id) {
  Json matches = Json::array();
  for (const auto& m : id.matches) {
    Json match = {{"spot", m.spot}, {"x_px", m.x_px}, {"y_px", m.y_px}};
    addStarId(match, m.catalog_id);
    matches.push_back(std::move(match));
  }
  Json out = {{"spots_file", id.spots_file},
              {"image", id.image},
              {"width_px", id.width_px},
              {"height_px", id.height_px},
              {"status", id.solved ? "solved" : "failed"},
              {"star_catalog", id.star_catalog},
              {"epoch", {{"year", id.epoch_year}, {"source", id.epoch_source}}},
              {"matches", matches}};
  if (id.nominal_camera) out["nominal_camera"] = toJson(*id.nominal_camera);
  if (id.sky) out["sky"] = toJson(*id.sky);
  if (!id.mode.empty()) {
    out["mode"] = id.mode;
    out["mode_note"] = id.mode_note;
  }
  if (id.solved) {
    out["attitude"] = toJson(id.attitude);
    out["focal_scale"] = id.focal_scale;
    out["camera_estimate"] = toJson(id.camera_estimate);
    out["residual_rms_px"] = id.residual_rms_px;
    out["centre_ra_deg"] = id.centre_ra_deg;
    out["centre_dec_deg"] = id.centre_dec_deg;
    out["pixel_scale_arcsec"] = id.pixel_scale_arcsec;
    out["principal_point"] = id.principal_point_fitted ? "fitted" : "held at nominal";
    out["predicted_stars"] = id.predicted_stars;
    out["false_match_probability"] = id.false_match_probability;
  } else {
    out["reason"] = id.reason;
    out["failure"] = toString(id.failure);
  }
  return out;
}

namespace {
constexpr std::pair<IdentifyFailure, const char*> kFailureNames[] = {{IdentifyFailure::kNone, "none"},
                                                                     {IdentifyFailure::kTooFewSpots, "too_few_spots"},
                                                                     {IdentifyFailure::kFieldTooNarrow, "field_too_narrow"},
                                                                     {IdentifyFailure::kBudgetSpent, "budget_spent"},
                                                                     {IdentifyFailure::kNoPatternMatched, "no_pattern_matched"},
                                                                     {IdentifyFailure::kFocalBeyondTolerance, "focal_beyond_tolerance"}};
}  // namespace

std::string toString(IdentifyFailure failure) {
  for (const auto& [kind, name] : kFailureNames) {
    if (kind == failure) return name;
  }
  return "none";
}

IdentifyFailure identifyFailureFromString(const std::string& text) {
  for (const auto& [kind, name] : kFailureNames) {
    if (text == name) return kind;
  }
  return IdentifyFailure::kNone;
}

Identification identificationFromJson(const Json& json, const std::string& file) {
  const FieldReader top(json, file);
  Identification id;
  id.spots_file = top.text("spots_file", "");
  id.image = top.text("image", "");
  id.width_px = top.integer("width_px");
  id.height_px = top.integer("height_px");
  const std::string status = top.text("status");
  if (status != "solved" && status != "failed") top.fail("status", "must be \"solved\" or \"failed\"");
  id.solved = status == "solved";
  if (top.has("nominal_camera")) id.nominal_camera = cameraFromJson(top.object("nominal_camera"));
  id.star_catalog = top.text("star_catalog", "BSC");
  if (top.has("epoch")) {
    const FieldReader epoch = top.object("epoch");
    id.epoch_year = epoch.number("year");
    id.epoch_source = epoch.text("source");
  }
  if (top.has("sky")) id.sky = observationFromJson(top.object("sky"));
  id.mode = top.text("mode", "");
  id.mode_note = top.text("mode_note", "");
  if (!id.mode.empty() && id.mode != "tracking" && id.mode != "lost_in_space") top.fail("mode", "must be \"tracking\" or \"lost_in_space\"");
  if (id.solved) {
    id.attitude = attitudeFromJson(top.object("attitude"));
    id.focal_scale = top.number("focal_scale", 1.0);
    id.residual_rms_px = top.number("residual_rms_px", 0.0);
    if (top.has("camera_estimate")) id.camera_estimate = cameraFromJson(top.object("camera_estimate"));
    id.centre_ra_deg = top.number("centre_ra_deg", id.attitude.ra_deg);
    id.centre_dec_deg = top.number("centre_dec_deg", id.attitude.dec_deg);
    id.pixel_scale_arcsec = top.number("pixel_scale_arcsec", 0.0);
    id.principal_point_fitted = top.text("principal_point", "fitted") == "fitted";
    id.predicted_stars = top.integer("predicted_stars", 0);
    id.false_match_probability = top.number("false_match_probability", 1.0);
  } else {
    id.reason = top.text("reason", "");
    id.failure = identifyFailureFromString(top.text("failure", "none"));
  }
  const Json& matches = top.array("matches");
  for (std::size_t i = 0; i < matches.size(); ++i) {
    const FieldReader f = top.element(matches[i], "matches", i);
    StarMatch m;
    m.spot = f.integer("spot");
    m.catalog_id = starIdFrom(f);
    m.x_px = f.number("x_px");
    m.y_px = f.number("y_px");
    if (m.x_px < -0.5 || m.y_px < -0.5 || m.x_px > id.width_px - 0.5 || m.y_px > id.height_px - 0.5) {
      f.fail("x_px", "(with y_px) lies outside the image");
    }
    id.matches.push_back(m);
  }
  return id;
}

Identification loadIdentification(const std::string& path) {
  return identificationFromJson(readJsonFile(path), path);
}

}  // namespace starcal
