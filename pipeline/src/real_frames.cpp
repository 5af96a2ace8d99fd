#include "starcal/deep_catalog.hpp"
#include "starcal/real_frames.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>

#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/detect.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/frames.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

constexpr double kMatchCheckRadiusPx = 3.0;
constexpr double kSameSpotPx = 1.5;
constexpr double kMatchCheckArcsec = 30.0;
constexpr const char* kReferenceSuffix = ".reference.json";

double separationArcsec(double ra1, double dec1, double ra2, double dec2) {
  const Eigen::Vector3d a = unitVectorFromRaDec(ra1, dec1), b = unitVectorFromRaDec(ra2, dec2);
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToArcsec;
}

std::vector<std::string> referencesIn(const std::string& dir) {
  if (const auto why = whyUnreachable(dir, "no such folder")) throw InputError(dir + ": " + *why);
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error)) throw InputError(dir + ": not a folder");
  // A folder that can be looked at but not listed (no read permission) is bad input too.
  const std::filesystem::directory_iterator entries(dir, error);
  if (error) throw InputError(dir + ": cannot list the folder (" + errnoInWords(error.value()) + ")");
  std::vector<std::string> found;
  for (const auto& entry : entries) {
    const std::string name = entry.path().filename().string();
    if (name.size() > std::strlen(kReferenceSuffix) &&
        name.compare(name.size() - std::strlen(kReferenceSuffix), std::string::npos, kReferenceSuffix) == 0) {
      found.push_back(entry.path().string());
    }
  }
  std::sort(found.begin(), found.end());
  if (found.empty()) throw InputError(dir + ": holds no <image stem>.reference.json files");
  return found;
}

std::string stemOf(const std::string& reference_path) {
  const std::string name = fileName(reference_path);
  return name.substr(0, name.size() - std::strlen(kReferenceSuffix));
}

// A focal-length guess for a frame that the reference could not solve (a negative frame): the
// camera of another frame of the same size in the folder, as a user would know it.
double focalGuessPx(const ReferenceSolve& reference, const std::vector<ReferenceSolve>& all) {
  if (reference.solved) return reference.focal_px;
  for (const auto& other : all) {
    if (other.solved && other.width_px == reference.width_px && other.height_px == reference.height_px) return other.focal_px;
  }
  return 0.0;
}

// Pattern databases by the nominal field's cache file name (which names the catalog too): frames of
// one camera share them.
class DatabaseShelf {
 public:
  DatabaseShelf(std::string cache_dir, double tolerance) : cache_dir_(std::move(cache_dir)), tolerance_(tolerance) {}
  const FieldDatabases& forCamera(const StarCatalog& catalog, const CameraModel& nominal) {
    const std::string key = PatternDatabase::cacheFileName(catalog, patternOptionsFor(nominal, catalog));
    auto& slot = shelf_[key];
    if (!slot) slot = std::make_unique<FieldDatabases>(catalog, nominal, tolerance_, cache_dir_);
    return *slot;
  }

 private:
  std::string cache_dir_;
  double tolerance_;
  std::map<std::string, std::unique_ptr<FieldDatabases>> shelf_;
};

// A match is checked when the reference measured a star at the same spot (within 1.5 px: then
// it must be the same sky position within 30") or matched the same catalog star (within 30":
// then it must sit at the same spot, within 3 px). Matches the reference did not make stay
// unchecked.
void checkMatches(const Identification& id, const ReferenceSolve& reference, const StarCatalog& catalog, RealFrameCheck& check) {
  for (const auto& match : id.matches) {
    const CatalogStar& star = catalog.stars()[catalog.indexOf(match.catalog_id)];
    const ReferenceStar* at_spot = nullptr;
    const ReferenceStar* same_star = nullptr;
    double nearest_px = kSameSpotPx;
    for (const auto& ref : reference.stars) {
      const double d = std::hypot(ref.x_px - match.x_px, ref.y_px - match.y_px);
      if (d < nearest_px) {
        nearest_px = d;
        at_spot = &ref;
      }
      if (separationArcsec(star.ra_deg, star.dec_deg, ref.ra_deg, ref.dec_deg) <= kMatchCheckArcsec) same_star = &ref;
    }
    if (at_spot) {
      ++check.checked;
      check.wrong += separationArcsec(star.ra_deg, star.dec_deg, at_spot->ra_deg, at_spot->dec_deg) > kMatchCheckArcsec;
    } else if (same_star) {
      ++check.checked;
      check.wrong += std::hypot(same_star->x_px - match.x_px, same_star->y_px - match.y_px) > kMatchCheckRadiusPx;
    }
  }
}

std::string describeCalibration(const CalibrationResult& result) {
  std::string text;
  for (CameraParameter p : result.parameters) {
    if (!text.empty()) text += ",";
    text += parameterName(p);
  }
  if (!result.note.empty()) text += " (" + result.note + ")";
  return text;
}

struct FrameInput {
  std::string image_path;
  ReferenceSolve reference;
  Sensor camera;  // what a user would say: the pixel count and a focal-length guess
};

// The frame's sidecars as `run` writes them (same names, same provenance fields).
void writeSidecars(const std::string& dir, const std::string& image_path, FrameStages::Solution solution) {
  createDirectories(dir);
  const std::string stem = joinPath(dir, frameNameOf(image_path));
  solution.spots.image = fileName(image_path);
  writeJsonFile(stem + ".spots.json", toJson(solution.spots));
  solution.identification.spots_file = fileName(stem) + ".spots.json";
  writeIdentificationFiles(stem, solution.identification, true);
}

RealFrameCheck checkFrame(const FrameInput& input, const StarCatalog& catalog, DatabaseShelf& shelf,
                          const RealEvalOptions& options, Identification* identification) {
  RealFrameCheck check;
  check.image = input.reference.image;
  check.reference_solved = input.reference.solved;
  check.reference_rms_px = input.reference.rms_residual_px;
  const LoadedImage image = loadImage(input.image_path);
  if (image.image.width != input.reference.width_px || image.image.height != input.reference.height_px) {
    throw InputError(input.image_path + ": image size differs from its reference's width_px/height_px");
  }
  // The per-frame path of every command (run --from-images, detect + identify).
  const FrameStages stages = FrameStages::forSensor(input.camera, catalog, shelf.forCamera(catalog, input.camera.nominal),
                                                    CentroidMethod::kGaussianFit, options.focal_tolerance);
  const auto start = std::chrono::steady_clock::now();
  const FrameStages::Solution result = stages.solve(image);
  check.detect_identify_ms = msSince(start);
  const Identification& id = result.identification;
  *identification = id;
  if (!options.sidecar_dir.empty()) writeSidecars(options.sidecar_dir, input.image_path, result);
  check.spots = static_cast<int>(result.spots.spots.size());
  check.solved = id.solved;
  check.reason = id.reason;
  if (!id.solved) return check;
  check.matches = static_cast<int>(id.matches.size());
  check.residual_rms_px = id.residual_rms_px;
  check.principal_point_fitted = id.principal_point_fitted;
  check.false_match_probability = id.false_match_probability;
  if (!input.reference.solved) return check;
  checkMatches(id, input.reference, catalog, check);
  check.centre_error_px = separationArcsec(id.centre_ra_deg, id.centre_dec_deg, input.reference.centre_ra_deg,
                                           input.reference.centre_dec_deg) /
                          (kRadToArcsec / input.reference.focal_px);
  try {
    const CalibrationResult calibration = calibrateWithPolicy(calibrationFrames({id}, catalog), input.camera.nominal);
    check.focal_error_percent = 100.0 * (calibration.camera.focal_mm / calibration.camera.pitch_mm / input.reference.focal_px - 1.0);
    check.calibration = describeCalibration(calibration);
  } catch (const NoSolutionError& error) {
    check.calibration = std::string("not determined: ") + error.what();
    check.focal_error_percent = std::nan("");
  }
  return check;
}

std::string formatRange(const FieldRange& range) {
  char text[64];
  std::snprintf(text, sizeof text, "%g:%g deg", range.min_deg, range.max_deg);
  return text;
}

// A comparison that could not be made is null, never a 0 that reads as perfect.
nlohmann::json numberOrNull(double value) { return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(); }

RealGroupCheck checkGroup(const std::vector<std::string>& stems, const std::map<std::string, FrameInput>& inputs,
                          const std::map<std::string, Identification>& ids, const CatalogShelf& catalogs) {
  RealGroupCheck group;
  group.images = stems;
  std::vector<Identification> members;
  double focal_sum = 0.0;
  for (const auto& stem : stems) {
    const auto input = inputs.find(stem);
    if (input == inputs.end()) throw InputError("--group: no frame named " + stem + " with a reference");
    focal_sum += input->second.reference.focal_px;
    const auto id = ids.find(stem);
    if (id != ids.end() && id->second.solved) members.push_back(id->second);
  }
  group.reference_mean_focal_px = focal_sum / stems.size();
  if (members.size() != stems.size()) {
    group.reason = std::to_string(stems.size() - members.size()) + " of its frames not identified";
    return group;
  }
  const CameraModel& nominal = inputs.at(stems.front()).camera.nominal;
  try {
    const CalibrationResult result = calibrateWithPolicy(calibrationFrames(members, catalogs.forCamera(nominal)), nominal);
    group.calibrated = true;
    group.focal_px = result.camera.focal_mm / result.camera.pitch_mm;
    group.focal_error_percent = 100.0 * (group.focal_px / group.reference_mean_focal_px - 1.0);
    group.focal_standard_error_px = result.standard_errors[0] / result.camera.pitch_mm;
    group.parameters = describeCalibration(result);
  } catch (const NoSolutionError& error) {
    group.reason = error.what();
  }
  return group;
}

}  // namespace

ReferenceSolve loadReferenceSolve(const std::string& path) {
  const Json json = readJsonFile(path);
  const FieldReader top(json, path);
  ReferenceSolve r;
  r.image = top.text("image");
  r.width_px = top.integer("width_px");
  r.height_px = top.integer("height_px");
  r.solved = top.boolean("solved", false);
  if (!r.solved) return r;
  r.centre_ra_deg = top.number("centre_ra_deg");
  r.centre_dec_deg = top.number("centre_dec_deg");
  r.focal_px = top.number("focal_px");
  if (!(r.focal_px > 0.0)) top.fail("focal_px", "must be positive");
  r.rms_residual_px = top.number("rms_residual_px", 0.0);
  const Json& stars = top.array("stars");
  for (std::size_t i = 0; i < stars.size(); ++i) {
    const FieldReader f = top.element(stars[i], "stars", i);
    r.stars.push_back({f.number("x_px"), f.number("y_px"), f.number("ra_deg"), f.number("dec_deg")});
  }
  return r;
}

RealEvaluation evaluateRealFrames(const std::string& dir, const std::string& catalog_choice, const RealEvalOptions& options) {
  std::vector<ReferenceSolve> references;
  std::vector<std::string> stems;
  for (const auto& path : referencesIn(dir)) {
    references.push_back(loadReferenceSolve(path));
    stems.push_back(stemOf(path));
  }
  RealEvaluation evaluation;
  const CatalogShelf catalogs(catalog_choice, options.cache_dir);
  DatabaseShelf shelf(options.cache_dir, options.focal_tolerance);
  std::map<std::string, FrameInput> inputs;
  std::map<std::string, Identification> ids;
  const std::unique_ptr<FieldSearch> search =
      options.field_range ? std::make_unique<FieldSearch>(*options.field_range, catalog_choice, options.cache_dir) : nullptr;
  for (std::size_t i = 0; i < references.size(); ++i) {
    const std::string image_path = joinPath(dir, references[i].image);
    RealFrameCheck check;
    double guess_px = 0.0;
    if (search) {
      // What a user without a focal guess does: the field searched on the frame's spots (found
      // as every command finds them for a camera known by its geometry alone).
      std::string reason;
      const auto found = search->search(SpotFinder::forSensor(nullptr).detect(loadImage(image_path)), &reason);
      if (found) {
        guess_px = 0.5 * references[i].width_px / std::tan(0.5 * found->width_deg * kDegToRad);
        check.searched_field_deg = found->width_deg;
      } else {
        check.reason = "no field of view in " + formatRange(*options.field_range) + " identifies it (last: " + reason + ")";
      }
    } else {
      guess_px = focalGuessPx(references[i], references) * (1.0 + options.focal_error_percent / 100.0);
      if (!(guess_px > 0.0)) continue;  // neither solved nor of a size seen solved: nothing to guess from
    }
    if (guess_px > 0.0) {
      FrameInput input{image_path, references[i],
                       sensorFromFocalLength(references[i].width_px, references[i].height_px, guess_px * kAssumedPitchMm,
                                             kAssumedPitchMm, image_path)};
      const double searched = check.searched_field_deg;
      check = checkFrame(input, catalogs.forCamera(input.camera.nominal), shelf, options, &ids[stems[i]]);
      check.searched_field_deg = searched;
      inputs.emplace(stems[i], std::move(input));
    } else {
      check.image = references[i].image;
      check.reference_solved = references[i].solved;
    }
    if (check.reference_solved) {
      ++evaluation.solvable;
      const bool wrong = check.solved && (check.wrong > 0 || check.centre_error_px > 50.0);
      evaluation.wrong_frames += wrong;
      evaluation.identified += check.solved && !wrong;
    } else {
      ++evaluation.negatives;
      evaluation.refused_negatives += !check.solved;
      evaluation.wrong_frames += check.solved;
    }
    evaluation.frames.push_back(std::move(check));
  }
  for (const auto& group : options.groups) evaluation.groups.push_back(checkGroup(group, inputs, ids, catalogs));
  return evaluation;
}

nlohmann::json RealEvaluation::toJson() const {
  nlohmann::json out;
  out["frames"] = nlohmann::json::array();
  for (const auto& f : frames) {
    nlohmann::json j = {{"image", f.image},
                        {"reference_solved", f.reference_solved},
                        {"solved", f.solved},
                        {"spots", f.spots},
                        {"detect_identify_ms", f.detect_identify_ms}};
    if (std::isfinite(f.searched_field_deg)) j["searched_field_deg"] = f.searched_field_deg;
    if (!f.solved) {
      j["reason"] = f.reason;
    } else {
      j.update({{"matches", f.matches},
                {"matches_checked", f.checked},
                {"matches_wrong", f.wrong},
                {"centre_error_px", numberOrNull(f.centre_error_px)},
                {"residual_rms_px", f.residual_rms_px},
                {"reference_rms_px", f.reference_rms_px},
                {"principal_point_fitted", f.principal_point_fitted},
                {"false_match_probability", f.false_match_probability},
                {"calibration", f.calibration}});
      j["focal_error_percent"] = numberOrNull(f.focal_error_percent);
    }
    out["frames"].push_back(j);
  }
  out["groups"] = nlohmann::json::array();
  for (const auto& g : groups) {
    nlohmann::json j = {{"images", g.images}, {"calibrated", g.calibrated}, {"reference_mean_focal_px", g.reference_mean_focal_px}};
    if (g.calibrated) {
      j.update({{"focal_px", g.focal_px},
                {"focal_standard_error_px", g.focal_standard_error_px},
                {"focal_error_percent", g.focal_error_percent},
                {"parameters", g.parameters}});
    } else {
      j["reason"] = g.reason;
    }
    out["groups"].push_back(j);
  }
  out["totals"] = {{"solvable", solvable},
                   {"identified", identified},
                   {"frames_wrong", wrong_frames},
                   {"negatives", negatives},
                   {"negatives_refused", refused_negatives}};
  return out;
}

std::string RealEvaluation::text() const {
  std::string out = "image                           result      matches (checked/wrong)  centre err  focal err  rms px (ref)   P(chance)\n";
  char line[512];
  for (const auto& f : frames) {
    if (!f.solved) {
      std::snprintf(line, sizeof line, "%-31s %-11s %s\n", f.image.c_str(), f.reference_solved ? "NOT SOLVED" : "refused",
                    f.reason.c_str());
    } else if (!f.reference_solved) {
      std::snprintf(line, sizeof line, "%-31s %-11s %d matches on a frame the reference could not solve\n", f.image.c_str(),
                    "WRONG?", f.matches);
    } else {
      std::snprintf(line, sizeof line, "%-31s %-11s %4d (%3d/%d)%14.2f px %+9.3f %%  %5.2f (%4.2f)  %9.1e\n", f.image.c_str(),
                    f.wrong > 0 ? "WRONG" : "solved", f.matches, f.checked, f.wrong, f.centre_error_px, f.focal_error_percent,
                    f.residual_rms_px, f.reference_rms_px, f.false_match_probability);
    }
    out += line;
    if (std::isfinite(f.searched_field_deg)) {
      std::snprintf(line, sizeof line, "%-31s field searched: %.3f deg across the width\n", "", f.searched_field_deg);
      out += line;
    }
  }
  for (const auto& g : groups) {
    std::string names;
    for (const auto& image : g.images) names += (names.empty() ? "" : " + ") + image;
    if (g.calibrated) {
      std::snprintf(line, sizeof line, "together: %s: focal %.1f +- %.1f px vs reference mean %.1f px (%+.3f %%) [%s]\n",
                    names.c_str(), g.focal_px, g.focal_standard_error_px, g.reference_mean_focal_px, g.focal_error_percent,
                    g.parameters.c_str());
    } else {
      std::snprintf(line, sizeof line, "together: %s: not calibrated: %s\n", names.c_str(), g.reason.c_str());
    }
    out += line;
  }
  std::snprintf(line, sizeof line, "identified %d of %d solvable frames; %d frames wrong; %d of %d negative frames refused\n",
                identified, solvable, wrong_frames, refused_negatives, negatives);
  return out + line;
}

}  // namespace starcal
