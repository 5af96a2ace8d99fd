#include "starcal/run.hpp"
#include "starcal/sky.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>

#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/run_folder.hpp"
#include "starcal/run_record.hpp"
#include "starcal/wcs.hpp"

#include "run_steps.hpp"

namespace starcal {
namespace run_steps {

double processCpuSeconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

bool exists(const std::string& path) {
  std::error_code error;
  return std::filesystem::exists(path, error);
}

// What one run needs beside its options: the camera's stages, set up once.
struct RunContext {
  const RunOptions& options;
  const Sensor& sensor;
  const StarCatalog& catalog;
  FrameStages stages;
  TrackedSequence* sequence;  // --track: the frames' hints, in order; null otherwise
};

// A frame's identification, through the sequence's hint when the run tracks.
Identification identifyFrame(const RunContext& c, const SpotList& spots) {
  if (!c.sequence) return c.stages.identifyStars(spots);
  FrameStages hinted = c.stages;
  hinted.hint = c.sequence->next();
  Identification id = hinted.identifyStars(spots);
  c.sequence->record(id);
  return id;
}

std::string stemIn(const RunContext& c, const FrameRecord& record) {
  return joinPath(c.options.out, frameNameOf(record.image));
}

// A frame already complete from an earlier, interrupted run: all its outputs are present and
// readable (they were written atomically, so present means whole).
bool isSaved(const RunOptions& options, int index) {
  switch (options.framesToSave()) {
    case SaveFrames::kAll: return true;
    case SaveFrames::kFirst: return index == options.shard.begin(options.frames);
    case SaveFrames::kNone: return false;
  }
  return true;
}

// Reads a complete frame's sidecars from `dir`: false when one is missing or unreadable.
bool loadFrameOutputs(const std::string& dir, bool rendered, bool image_expected, FrameRecord& record) {
  const std::string stem = joinPath(dir, frameNameOf(record.image));
  if (!exists(stem + ".spots.json") || !exists(stem + ".id.json")) return false;
  if (rendered && ((image_expected && !exists(record.image)) || !exists(stem + ".truth.json"))) return false;
  try {
    if (rendered) record.truth = loadTruth(stem + ".truth.json");
    record.spots = loadSpots(stem + ".spots.json");
    record.id = loadIdentification(stem + ".id.json");
  } catch (const InputError&) {
    return false;
  }
  record.processed = true;
  record.from_earlier_run = true;
  return true;
}

// A frame already complete from an earlier, interrupted run: all its outputs are present and
// readable (they were written atomically, so present means whole); unreadable leftovers are
// redone.
bool resumeFrame(const RunContext& c, FrameRecord& record) {
  return loadFrameOutputs(c.options.out, c.options.simulate(), isSaved(c.options, record.index), record);
}

// Renders frame `index` and writes it with its truth; returns its counts for detection.
LoadedImage renderAndWrite(const RunContext& c, const Attitude& attitude, FrameRecord& record) {
  RenderedFrame frame = c.stages.render(attitude, frameSeed(c.options.seed, record.index),
                                        c.options.conditions.optionsOfFrame({}, record.index));
  frame.truth.image = fileName(record.image);
  frame.truth.sensor = c.options.sensor_label;
  if (isSaved(c.options, record.index)) writeImage16(record.image, frame.width, frame.height, frame.adu);
  writeJsonFile(stemIn(c, record) + ".truth.json", toJson(frame.truth), Durability::kLater);
  record.truth = std::move(frame.truth);
  return loadedFromCounts(Image16{frame.width, frame.height, std::move(frame.adu)});
}

void processFrame(const RunContext& c, const std::optional<Attitude>& attitude, FrameRecord& record) {
  if (c.options.resume && resumeFrame(c, record)) {
    if (c.sequence) c.sequence->record(record.id);
    return;
  }
  const std::string stem = stemIn(c, record);
  StageClock clock;
  const LoadedImage image =
      c.options.simulate() ? renderAndWrite(c, *attitude, record) : loadFrameFor(record.image, c.sensor);
  record.times.render_or_load_ms = clock.lap();
  record.spots = c.stages.detect(image);
  record.spots.image = fileName(record.image);
  writeJsonFile(stem + ".spots.json", toJson(record.spots), Durability::kLater);
  record.times.detect_ms = clock.lap();
  record.id = identifyFrame(c, record.spots);
  record.id.spots_file = fileName(stem) + ".spots.json";
  // A .wcs describes an image file: a rendered frame that is not saved gets none (its fit, a
  // least-squares SIP polynomial, was half of such a frame's cost).
  const bool image_exists = !c.options.simulate() || isSaved(c.options, record.index);
  writeIdentificationFiles(stem, record.id, image_exists, Durability::kLater);
  record.times.identify_ms = clock.lap();
  record.processed = true;
}

// What makes a run the run it is (not resume or force): stored as run.json in its folder, so
// that a later --resume or rerun can tell whether the folder is its own.
nlohmann::json runIdentity(const RunOptions& options) { return toJson(runRecordOf(options)); }

// Every file a run (or a merge, without frames) may write in its folder: its manifest, recorded
// before any is written.
std::vector<std::string> plannedOutputs(const std::vector<FrameRecord>& frames, bool simulate) {
  std::vector<std::string> names = {"run.json", "summary.json", kFrameTableFile, "timings.json", "report.html"};
  for (const CalibrationFit& fit : kTable2Fits) {
    const std::string stem = CalibrationOutcome{fit, std::nullopt, ""}.name();
    names.push_back(stem + ".json");
    names.push_back(stem + ".yaml");
  }
  for (const FrameRecord& record : frames) {
    const std::string frame = frameNameOf(record.image);
    if (simulate) {
      names.push_back(fileName(record.image));
      names.push_back(frame + ".truth.json");
    }
    for (const char* suffix : {".spots.json", ".id.json", ".wcs", ".calibrated.wcs"}) names.push_back(frame + suffix);
  }
  return names;
}

// Refused before anything is done: an --out that is a file, or that is, lies inside or holds the
// --from-images folder (--force there would cost the user's images).
void requireUsableOut(const RunOptions& options) {
  std::error_code error;
  if (std::filesystem::exists(options.out, error) && !std::filesystem::is_directory(options.out, error)) {
    throw InputError(options.out + ": --out is a file, not a folder; choose another --out");
  }
  if (!options.from_images.empty() && foldersOverlap(options.out, options.from_images)) {
    throw InputError(options.out + ": --out must be a folder apart from --from-images " + options.from_images +
                     " (not the same, not inside it, not holding it); choose another --out");
  }
}

// A run folder belongs to one run and one writer. It is locked for the whole run; an empty or
// new folder is claimed; a folder of the same run (its run.json equal) is kept, for --resume or
// a rerun; anything else is refused, unless --force, which first removes the files starcal
// recorded writing there (and refuses when the folder holds anything else). Temporaries a killed
// run left are removed, and a folder holding only a claim a killed run left unfinished (its
// manifest or run.json half written) counts as empty. The planned outputs are recorded before
// run.json is written.
std::shared_ptr<RunFolder> claimRunFolder(const RunOptions& options, const nlohmann::json& identity,
                                          const std::vector<std::string>& planned) {
  requireUsableOut(options);
  auto folder = std::make_shared<RunFolder>(options.out);
  const std::string& dir = options.out;
  const std::string record = joinPath(dir, "run.json");
  const bool empty = folder->clearUnfinishedClaim("run.json");
  if (!empty && options.force) {
    folder->removeRecordedFiles();
  } else if (!empty) {
    std::string difference = "it holds no run.json";
    if (exists(record)) {
      try {
        difference = firstDifference(readJsonFile(record), identity);
      } catch (const InputError&) {
        difference = "its run.json is unreadable";
      }
    }
    if (!difference.empty()) {
      throw InputError(dir + ": " + (options.resume ? "cannot resume: " : "") + "the folder is not this run's (" + difference +
                       "); choose another --out, or add --force to empty it first");
    }
  }
  folder->removeStaleTemporaries();
  folder->record(planned);
  writeJsonFile(record, identity);
  return folder;
}

// The frames of the run, with the attitude of each rendered one.
// The frames of the run (of its shard), with the attitude of each rendered one.
std::vector<std::optional<Attitude>> planFrames(const RunOptions& options, std::vector<FrameRecord>& records) {
  std::vector<std::optional<Attitude>> attitudes;
  if (options.simulate()) {
    const std::optional<Observation> ground = options.sky.where.site ? options.sky.everyFrame() : std::nullopt;
    const int random_count = options.pointing ? 0 : options.frames;
    auto random = ground ? groundTestAttitudes(random_count, options.seed, ObservedSky(*ground), options.sky.altitude_deg)
                         : randomAttitudes(random_count, options.seed);
    // A sequence: from the pointing, or from the first random attitude, turning frame by frame.
    if (const auto& interval = options.conditions.motion.interval_s) {
      random = sequenceAttitudes(options.pointing ? *options.pointing : random.front(),
                                 options.renderedSensor().angular_rate_deg_per_s, *interval, options.frames);
    }
    for (int i = options.shard.begin(options.frames); i < options.shard.end(options.frames); ++i) {
      attitudes.push_back(options.pointing && !options.conditions.motion.interval_s ? *options.pointing : random[i]);
      FrameRecord& record = records.emplace_back();
      record.index = i;
      record.image = joinPath(options.out, frameStem(i) + ".png");
    }
    return attitudes;
  }
  const auto images = runImages(options);
  const int count = static_cast<int>(images.size());
  for (int i = options.shard.begin(count); i < options.shard.end(count); ++i) {
    FrameRecord& record = records.emplace_back();
    record.index = i;
    record.image = images[i];
  }
  attitudes.resize(records.size());
  return attitudes;
}

void writeCalibrationFiles(const RunSummary& summary, const std::string& out) {
  for (const auto& outcome : summary.calibrations) {
    if (!outcome.result) continue;
    const auto truth = summary.truth_camera ? &*summary.truth_camera : nullptr;
    writeJsonFile(joinPath(out, outcome.name() + ".json"), toJson(outcome, truth));
    writeOpenCvYaml(joinPath(out, outcome.name() + ".yaml"), outcome.result->camera);
  }
}

void summariseFrames(const RunResult& result, const BatchOutcome& batch, RunSummary& summary) {
  summary.frames = static_cast<int>(result.frames.size());
  for (std::size_t i = 0; i < result.frames.size(); ++i) {
    const FrameRecord& r = result.frames[i];
    summary.frames_identified += r.processed && r.id.solved;
    if (!r.processed) {
      summary.failures.push_back({fileName(r.image), batch.errors[i]});
    } else if (!r.id.solved) {
      summary.not_identified.push_back({fileName(r.image), r.id.reason, r.id.failure});
    } else if (!result.simulate) {
      summary.pointings.push_back({fileName(r.image), static_cast<int>(r.id.matches.size()), framePointing(r.id)});
    }
  }
}

// The frame table: every frame in order, with its identification against the truth when known.
std::vector<FrameTableRow> frameTable(const RunResult& result, const std::vector<IdentificationOutcome>& truth_checks) {
  std::vector<FrameTableRow> rows;
  std::size_t checked = 0;
  for (const FrameRecord& r : result.frames) {
    FrameTableRow& row = rows.emplace_back();
    row.index = r.index;
    row.image = fileName(r.image);
    row.status = !r.processed ? FrameStatus::kNotProcessed : r.id.solved ? FrameStatus::kIdentified : FrameStatus::kNotIdentified;
    row.matches = r.processed && r.id.solved ? static_cast<int>(r.id.matches.size()) : 0;
    if (r.processed && r.id.solved) row.pointing = framePointing(r.id);
    if (r.processed && checked < truth_checks.size()) row.truth_check = truth_checks[checked++];
    if (r.processed) row.mode = r.id.mode;
  }
  return rows;
}

constexpr double kSecondsPerJulianYear = 365.25 * 86400.0;

// Each frame's attitude (identified frames) and time in seconds (NaN: unknown): a rendered
// sequence's frame k is k intervals in; an image, by its date.
void setTurnsAndRates(const RunResult& result, const RunOptions& options, std::vector<FrameTableRow>& rows) {
  // Only the frames of a sequence are consecutive: a folder's photographs or random attitudes
  // have no turn between them.
  if (!options.track && !options.conditions.motion.sequence()) return;
  std::vector<std::optional<Attitude>> attitudes;
  std::vector<double> times;
  for (const FrameRecord& r : result.frames) {
    attitudes.push_back(r.processed && r.id.solved ? std::optional(r.id.attitude) : std::nullopt);
    if (options.conditions.motion.interval_s) {
      times.push_back(r.index * *options.conditions.motion.interval_s);
    } else {
      times.push_back(r.spots.time_utc.empty() ? std::nan("") : julianYearOfUtc(r.spots.time_utc) * kSecondsPerJulianYear);
    }
  }
  setTurnsAndRates(rows, attitudes, times);
}

// Rendered runs are checked against their truth: detection, identification, and the residual
// the true camera leaves (the centroid-noise floor). Returns each processed frame's check.
std::vector<IdentificationOutcome> evaluateAgainstTruth(const RunResult& result, RunSummary& summary) {
  std::vector<FrameDetection> detections;
  std::vector<IdentificationOutcome> checks;
  for (const auto& r : result.frames) {
    if (!r.processed) continue;
    detections.push_back({*r.truth, r.spots});
    checks.push_back(identificationOutcome({*r.truth, r.id}));
  }
  summary.detection = evaluateDetection(detections);
  summary.identification = evaluateOutcomes(checks);
  summary.residual_rms_true_camera_arcsec = pairAngleRmsArcsec(result.calibration_frames, result.sensor.truth);
  summary.truth_camera = result.sensor.truth;
  return checks;
}

// The calibrations, then summary.json: the summary is the last a complete run writes (after
// frames.csv).
void writeCalibrationsAndSummary(const RunSummary& summary, const std::string& out) {
  writeCalibrationFiles(summary, out);
  writeJsonFile(joinPath(out, "summary.json"), toJson(summary));
}

// A shard's summary records what makes it its folder's (checked by merge --combine).
void writeSummaryFiles(RunResult& result, const RunOptions& options) {
  const std::string table = joinPath(options.out, kFrameTableFile);
  writeFrameTable(table, result.frame_table);
  if (options.shard.count > 1) {
    result.summary.shard = RunSummary::ShardRecord{options.shard.label(), fileChecksum(joinPath(options.out, "run.json")), fileChecksum(table)};
  }
  writeCalibrationsAndSummary(result.summary, options.out);
}

// What summary.json records of the run itself.
void recordRunSettings(const RunOptions& options, RunSummary& summary) {
  summary.sensor = options.sensor_label;
  summary.seed = options.seed;
  summary.centroid_method = options.method;
}

RunTimings timingsOf(const RunResult& result, double calibrate_ms) {
  RunTimings timings;
  for (const auto& r : result.frames) {
    timings.render_or_load_and_write_s += r.times.render_or_load_ms / 1000;
    timings.detect_s += r.times.detect_ms / 1000;
    timings.identify_s += r.times.identify_ms / 1000;
    timings.frames_taken_from_an_earlier_run += r.from_earlier_run;
  }
  timings.calibrate_s = calibrate_ms / 1000;
  timings.threads = defaultThreadCount();
  timings.process_cpu_s = processCpuSeconds();
  timings.wall_s = msSince(result.started) / 1000;
  return timings;
}

// Each solved frame's WCS again, through the run's recommended calibration rather than the
// frame's own fit: its SIP terms fitted to the camera model the calibration chose, and the
// attitude refitted to the frame's matches through that camera. Beside the frame's .wcs, for
// the frames that have one.
void writeCalibratedWcs(const RunResult& result, const RunOptions& options) {
  const CalibrationResult* calibration = result.joint();
  if (!calibration) return;
  // result.calibration_frames holds the solved frames' stars, in the frames' order.
  auto frame = result.calibration_frames.begin();
  for (const FrameRecord& record : result.frames) {
    if (!record.processed || !record.id.solved || frame == result.calibration_frames.end()) continue;
    const CalibrationFrame& stars = *frame++;
    if ((result.simulate && !isSaved(options, record.index)) || stars.stars.size() < 3) continue;
    std::vector<Eigen::Vector3d> camera_vectors, inertial_vectors;
    for (const CalibrationStar& star : stars.stars) {
      camera_vectors.push_back(bearingFromPixel(calibration->camera, {star.x_px, star.y_px}));
      inertial_vectors.push_back(star.reference);
    }
    const Attitude attitude = attitudeFromCameraFromInertial(solveWahba(camera_vectors, inertial_vectors));
    writeWcsFile(joinPath(options.out, frameNameOf(record.image)) + ".calibrated.wcs", calibration->camera, attitude, Durability::kLater);
  }
}

void calibrateAndSummarise(const RunOptions& options, const BatchOutcome& batch, RunResult& result) {
  // The frames' files reach the disk before anything that says the frames are done.
  syncFolder(options.out);
  const auto calibrate_start = std::chrono::steady_clock::now();
  std::vector<Identification> ids;
  for (const auto& r : result.frames) {
    if (r.processed) ids.push_back(r.id);
  }
  result.calibration_frames = calibrationFrames(ids, result.catalog, options.sky.sky_model);
  RunSummary& summary = result.summary;
  // With no frame identified there is nothing to calibrate: said once, not per model.
  if (!result.calibration_frames.empty()) {
    // A shard fits the nominal camera's model: shards that chose differently on their few frames
    // could not be combined (merge --combine adds their normal equations); the campaign's choice
    // is made on all its frames, by merge --refit.
    const std::optional<DistortionModel> lens =
        options.shard.count > 1 ? std::optional(result.sensor.nominal.distortion_model) : std::nullopt;
    summary.calibrations = calibrateTable2Fits(result.calibration_frames, result.sensor.nominal, lens, options.sky.sky_model);
  }
  writeCalibratedWcs(result, options);
  const double calibrate_ms = msSince(calibrate_start);
  recordRunSettings(options, summary);
  summariseFrames(result, batch, summary);
  const std::vector<IdentificationOutcome> checks = result.simulate ? evaluateAgainstTruth(result, summary) : std::vector<IdentificationOutcome>{};
  result.frame_table = frameTable(result, checks);
  setTurnsAndRates(result, options, result.frame_table);
  writeSummaryFiles(result, options);
  result.timings = timingsOf(result, calibrate_ms);
}

nlohmann::json notesJson(const std::vector<FrameNote>& notes, const char* text_key) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& note : notes) {
    nlohmann::json entry = {{"image", note.image}, {text_key, note.text}};
    // The kind travels with the text: a merge of shards counts the reasons as one run does.
    if (note.kind != IdentifyFailure::kNone) entry["failure"] = toString(note.kind);
    out.push_back(std::move(entry));
  }
  return out;
}

}  // namespace run_steps

using namespace run_steps;

const CalibrationResult* RunResult::joint() const {
  for (const auto& outcome : summary.calibrations) {
    if (outcome.recommended() && outcome.result) return &*outcome.result;
  }
  return nullptr;
}

RunResult runPipeline(const RunOptions& options, const BatchHooks& hooks) {
  options.validate();
  if (options.simulate() && options.shard.end(options.frames) - options.shard.begin(options.frames) > kMostFramesInOneRun) {
    throw InputError("--frames " + std::to_string(options.frames) + " in " + std::to_string(options.shard.count) +
                     " shard(s) is more than " + std::to_string(kMostFramesInOneRun) + " frames in one; split it with --shard K/N, N >= " +
                     std::to_string((options.frames + kMostFramesInOneRun - 1) / kMostFramesInOneRun));
  }
  RunResult result(options.renderedSensor(), catalogFor(options.catalog, options.sensor.nominal, options.cache_dir), options.simulate());
  result.started = std::chrono::steady_clock::now();
  const nlohmann::json identity = runIdentity(options);
  const auto attitudes = planFrames(options, result.frames);
  // Rendered frames come from a camera known to a few %; real images from a rough guess.
  const double tolerance = result.simulate ? kRenderedFocalTolerance : options.focal_tolerance;
  requireIdentifiableField(result.sensor.nominal, tolerance);  // before the folder is claimed
  result.folder = claimRunFolder(options, identity, plannedOutputs(result.frames, result.simulate));
  const FieldDatabases databases(result.catalog, result.sensor.nominal, tolerance, options.cache_dir);
  FrameStages stages =
      FrameStages::forSensor(result.sensor, result.catalog, databases, centroidMethodFromString(options.method), tolerance);
  stages.epoch_year = options.epoch_year;
  stages.sky = options.sky.where;
  stages.time_utc = options.sky.time_utc;
  TrackedSequence sequence(options.hint_deg);
  const RunContext context{options, result.sensor, result.catalog, stages, options.track ? &sequence : nullptr};
  const BatchOutcome batch = runBatch(
      static_cast<int>(result.frames.size()), options.track ? 1 : defaultThreadCount(),
      [&](int i) { processFrame(context, attitudes[i], result.frames[i]); }, hooks);
  result.interrupted = batch.interrupted();
  // A stop requested during the frames, even after the last began, ends the run before the
  // calibration: --resume then does only what is left.
  result.stopped = result.interrupted > 0 || (hooks.stop_requested && hooks.stop_requested());
  if (result.stopped) return result;
  calibrateAndSummarise(options, batch, result);
  return result;
}


void stopTheClock(RunResult& result) {
  result.timings.wall_s = msSince(result.started) / 1000;
  result.timings.process_cpu_s = processCpuSeconds();
}

void writeTimings(const RunResult& result, const std::string& out) {
  writeJsonFile(joinPath(out, "timings.json"), toJson(result.timings));
}

void requireOneCameraUnlessSearched(const std::string& folder, const std::vector<ImageGroup>& groups, bool field_searched) {
  if (groups.size() <= 1 || field_searched) return;
  throw UsageError(folder + ": holds frames of " + describeImageGroups(groups) +
                   "; give one folder per camera, or no camera (or --fov-deg MIN:MAX) to search and calibrate each");
}

std::string cameraRunFolder(const std::string& out, const ImageSize& size) { return joinPath(out, sizeLabel(size)); }

std::vector<std::string> runImages(const RunOptions& options) {
  std::vector<std::string> images = imagesIn(options.from_images);
  if (!options.image_size) return images;
  for (ImageGroup& group : imagesBySize(images)) {
    if (group.size == *options.image_size) return std::move(group.images);
  }
  throw InputError(options.from_images + ": holds no " + sizeLabel(*options.image_size) + " image");
}

nlohmann::json toJson(const RunSummary& summary) {
  nlohmann::json j;
  j["frames"] = summary.frames;
  j["frames_failed_to_process"] = summary.failures.size();
  j["failures"] = notesJson(summary.failures, "error");
  j["frames_identified"] = summary.frames_identified;
  j["not_identified"] = notesJson(summary.not_identified, "reason");
  j["sensor"] = summary.sensor;
  if (summary.truth_camera) j["seed"] = summary.seed;  // rendered runs: what made the frames
  j["centroid_method"] = summary.centroid_method;
  j["calibrations"] = nlohmann::json::array();
  const CameraModel* truth = summary.truth_camera ? &*summary.truth_camera : nullptr;
  for (const auto& outcome : summary.calibrations) j["calibrations"].push_back(toJson(outcome, truth));
  if (summary.detection) {
    j["detection"] = toJson(*summary.detection);
    j["identification"] = toJson(*summary.identification, /*with_times=*/false);
    j["residual_rms_true_camera_arcsec"] = summary.residual_rms_true_camera_arcsec;
  }
  if (summary.calibrations_combined_from_shards > 0) j["calibrations_combined_from_shards"] = summary.calibrations_combined_from_shards;
  if (summary.shard) {
    j["shard"] = {{"label", summary.shard->label},
                  {"run_json_checksum", summary.shard->run_json_checksum},
                  {"frames_csv_checksum", summary.shard->frames_csv_checksum}};
  }
  if (!summary.pointings.empty()) {
    nlohmann::json& pointings = j["pointings"] = nlohmann::json::array();
    for (const auto& [image, matched, p] : summary.pointings) {
      pointings.push_back({{"image", image},
                           {"matched_stars", matched},
                           {"predicted_stars", p.predicted_stars},
                           {"centre_ra_deg", p.centre_ra_deg},
                           {"centre_dec_deg", p.centre_dec_deg},
                           {"roll_deg", p.roll_deg},
                           {"pixel_scale_arcsec", p.pixel_scale_arcsec},
                           {"residual_rms_px", p.residual_rms_px}});
    }
  }
  return j;
}

std::string firstDifference(const nlohmann::json& stored, const nlohmann::json& asked) {
  for (const auto& [key, value] : asked.items()) {
    if (!stored.contains(key)) return key + " (not recorded in the folder)";
    if (stored[key] != value) {
      if (key == "sensor_contents") return "the sensor file's contents";
      return key + ": " + stored[key].dump() + " in the folder, " + value.dump() + " asked";
    }
  }
  for (const auto& [key, value] : stored.items()) {
    if (!asked.contains(key)) return key + " (recorded in the folder, not asked)";
  }
  return "";
}

SaveFrames saveFramesFromString(const std::string& name) {
  if (name == "all") return SaveFrames::kAll;
  if (name == "first") return SaveFrames::kFirst;
  if (name == "none") return SaveFrames::kNone;
  throw InputError("--save-frames: '" + name + "' is not all, first or none");
}

std::string toString(SaveFrames save) {
  switch (save) {
    case SaveFrames::kAll: return "all";
    case SaveFrames::kFirst: return "first";
    case SaveFrames::kNone: return "none";
  }
  return "all";
}

Shard shardFromString(const std::string& text) {
  Shard shard;
  char rest = 0;
  if (std::sscanf(text.c_str(), "%d/%d%c", &shard.index, &shard.count, &rest) != 2 || shard.count < 1 || shard.index < 1 ||
      shard.index > shard.count) {
    throw InputError("--shard: '" + text + "' is not K/N with 1 <= K <= N");
  }
  return shard;
}

nlohmann::json toJson(const RunTimings& t) {
  return {{"process_cpu_s", t.process_cpu_s},
          {"stage_seconds",
           {{"render_or_load_and_write", t.render_or_load_and_write_s},
            {"detect", t.detect_s},
            {"identify", t.identify_s},
            {"calibrate", t.calibrate_s}}},
          {"frames_taken_from_an_earlier_run", t.frames_taken_from_an_earlier_run},
          {"threads", t.threads},
          {"wall_s", t.wall_s}};
}

std::string mostCommonReason(const std::vector<FrameNote>& not_identified) {
  std::map<IdentifyFailure, int> counts;
  for (const auto& frame : not_identified) ++counts[frame.kind];
  const auto best = std::max_element(counts.begin(), counts.end(), [](auto& a, auto& b) { return a.second < b.second; });
  if (best == counts.end()) return "none recorded";
  for (const auto& frame : not_identified) {  // the first full reason of that kind, with its details
    if (frame.kind == best->first) return frame.text + (counts.size() > 1 ? " (and others)" : "");
  }
  return toString(best->first);
}

}  // namespace starcal
