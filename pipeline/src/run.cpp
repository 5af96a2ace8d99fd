#include "starcal/run.hpp"

#include <algorithm>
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
#include "starcal/wcs.hpp"

namespace starcal {
namespace {

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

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
};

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
  RenderedFrame frame = renderFrame(c.sensor, c.catalog, attitude, frameSeed(c.options.seed, record.index));
  frame.truth.image = fileName(record.image);
  frame.truth.sensor = c.options.sensor_label;
  if (isSaved(c.options, record.index)) writeImage16(record.image, frame.width, frame.height, frame.adu);
  writeJsonFile(stemIn(c, record) + ".truth.json", toJson(frame.truth), Durability::kLater);
  record.truth = std::move(frame.truth);
  return loadedFromCounts(Image16{frame.width, frame.height, std::move(frame.adu)});
}

void processFrame(const RunContext& c, const std::optional<Attitude>& attitude, FrameRecord& record) {
  if (c.options.resume && resumeFrame(c, record)) return;
  const std::string stem = stemIn(c, record);
  auto start = std::chrono::steady_clock::now();
  const LoadedImage image =
      c.options.simulate() ? renderAndWrite(c, *attitude, record) : loadFrameFor(record.image, c.sensor);
  record.times.render_or_load_ms = msSince(start);
  start = std::chrono::steady_clock::now();
  record.spots = c.stages.detect(image);
  record.spots.image = fileName(record.image);
  writeJsonFile(stem + ".spots.json", toJson(record.spots), Durability::kLater);
  record.times.detect_ms = msSince(start);
  start = std::chrono::steady_clock::now();
  record.id = c.stages.identifyStars(record.spots);
  record.id.spots_file = fileName(stem) + ".spots.json";
  // The WCS first: a present .id.json then means the frame's outputs are complete.
  // A .wcs describes an image file: a rendered frame that is not saved gets none (its fit, a
  // least-squares SIP polynomial, was half of such a frame's cost).
  const bool image_exists = !c.options.simulate() || isSaved(c.options, record.index);
  if (record.id.solved && image_exists) writeWcsFile(stem + ".wcs", record.id.camera_estimate, record.id.attitude, Durability::kLater);
  writeJsonFile(stem + ".id.json", toJson(record.id), Durability::kLater);
  record.times.identify_ms = msSince(start);
  record.processed = true;
}

// The run's catalog as run.json names it: the CSV's file name, or "deep"; its checksum the CSV's,
// or (the deep catalog being read from Stellarium's files) their folder.
std::string catalogName(const std::string& catalog) { return catalogRecordName(catalog); }
std::string catalogChecksum(const std::string& catalog) { return catalogRecordChecksum(catalog); }

// What makes a run the run it is (not resume or force): stored as run.json in its folder, so
// that a later --resume or rerun can tell whether the folder is its own.
nlohmann::json runIdentity(const RunOptions& options) {
  nlohmann::json identity;
  identity["sensor"] = options.sensor_label;
  identity["sensor_contents"] = toJson(options.sensor);
  identity["catalog"] = catalogName(options.catalog);
  // By content too: another catalog under the same name must not share a folder.
  identity["catalog_checksum"] = catalogChecksum(options.catalog);
  identity["centroid_method"] = options.method;
  if (options.epoch_year) identity["epoch_year"] = *options.epoch_year;
  if (options.simulate()) {
    identity["frames"] = options.frames;
    identity["seed"] = options.seed;
    identity["pointing"] = options.pointing ? toJson(*options.pointing) : nlohmann::json();
  } else {
    identity["from_images"] = options.from_images;
    identity["focal_tolerance"] = options.focal_tolerance;
  }
  if (options.simulate()) identity["save_frames"] = toString(options.framesToSave());
  if (options.shard.count > 1) identity["shard"] = options.shard.label();
  return identity;
}

// Every file a run (or a merge, without frames) may write in its folder: its manifest, recorded
// before any is written.
std::vector<std::string> plannedOutputs(const std::vector<FrameRecord>& frames, bool simulate) {
  std::vector<std::string> names = {"run.json", "summary.json", "timings.json", "report.html"};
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
    for (const char* suffix : {".spots.json", ".id.json", ".wcs"}) names.push_back(frame + suffix);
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
// run left are removed. The planned outputs are recorded before run.json is written.
std::shared_ptr<RunFolder> claimRunFolder(const RunOptions& options, const nlohmann::json& identity,
                                          const std::vector<std::string>& planned) {
  requireUsableOut(options);
  auto folder = std::make_shared<RunFolder>(options.out);
  const std::string& dir = options.out;
  const std::string record = joinPath(dir, "run.json");
  const bool empty = folder->contents().empty();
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
    const auto random = randomAttitudes(options.pointing ? 0 : options.frames, options.seed);
    for (int i = options.shard.begin(options.frames); i < options.shard.end(options.frames); ++i) {
      attitudes.push_back(options.pointing ? *options.pointing : random[i]);
      FrameRecord& record = records.emplace_back();
      record.index = i;
      record.image = joinPath(options.out, frameStem(i) + ".png");
    }
    return attitudes;
  }
  const auto images = imagesIn(options.from_images);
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
    }
  }
}

// Rendered runs are checked against their truth: detection, identification, and the residual
// the true camera leaves (the centroid-noise floor).
void evaluateAgainstTruth(const RunResult& result, RunSummary& summary) {
  std::vector<FrameDetection> detections;
  std::vector<FrameIdentification> identifications;
  for (const auto& r : result.frames) {
    if (!r.processed) continue;
    detections.push_back({*r.truth, r.spots});
    identifications.push_back({*r.truth, r.id});
  }
  summary.detection = evaluateDetection(detections);
  summary.identification = evaluateIdentification(identifications);
  summary.residual_rms_true_camera_arcsec = pairAngleRmsArcsec(result.calibration_frames, result.sensor.truth);
  summary.truth_camera = result.sensor.truth;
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

void calibrateAndSummarise(const RunOptions& options, const BatchOutcome& batch, RunResult& result) {
  // The frames' files reach the disk before anything that says the frames are done.
  syncFolder(options.out);
  const auto calibrate_start = std::chrono::steady_clock::now();
  std::vector<Identification> ids;
  for (const auto& r : result.frames) {
    if (r.processed) ids.push_back(r.id);
  }
  result.calibration_frames = calibrationFrames(ids, result.catalog);
  RunSummary& summary = result.summary;
  // With no frame identified there is nothing to calibrate: said once, not per model.
  if (!result.calibration_frames.empty()) {
    summary.calibrations = calibrateTable2Fits(result.calibration_frames, result.sensor.nominal);
  }
  const double calibrate_ms = msSince(calibrate_start);
  summary.sensor = options.sensor_label;
  summary.seed = options.seed;
  summary.centroid_method = options.method;
  summariseFrames(result, batch, summary);
  if (result.simulate) evaluateAgainstTruth(result, summary);
  writeCalibrationFiles(summary, options.out);
  writeJsonFile(joinPath(options.out, "summary.json"), toJson(summary));
  result.timings = timingsOf(result, calibrate_ms);
}

nlohmann::json notesJson(const std::vector<FrameNote>& notes, const char* text_key) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& note : notes) out.push_back({{"image", note.image}, {text_key, note.text}});
  return out;
}

// One folder of `starcal merge`: a complete shard of a run.
struct ShardFolder {
  std::string dir;
  nlohmann::json identity;  // its run.json without "shard"
  Shard shard;
  nlohmann::json summary;  // null while the shard is not complete
};

ShardFolder readShardFolder(const std::string& dir) {
  const std::string record = joinPath(dir, "run.json");
  if (!exists(record)) throw InputError(dir + ": not a run folder (it holds no run.json)");
  ShardFolder folder{dir, readJsonFile(record), {}, {}};
  if (!folder.identity.contains("shard") || !folder.identity["shard"].is_string()) {
    throw InputError(dir + ": not a shard (its run.json records no --shard K/N)");
  }
  folder.shard = shardFromString(folder.identity["shard"].get<std::string>());
  folder.identity.erase("shard");
  const std::string summary = joinPath(dir, "summary.json");
  if (exists(summary)) folder.summary = readJsonFile(summary);
  return folder;
}

// Every shard a campaign still lacks, in shard order, in one message: "shard 2/4 is not complete
// (shard-2: no summary.json; finish it with --resume); shard 4/4 is missing". Empty when none.
std::string unfinishedShards(const std::vector<const ShardFolder*>& by_index) {
  std::string problems;
  const int count = static_cast<int>(by_index.size());
  for (int k = 0; k < count; ++k) {
    const std::string label = "shard " + std::to_string(k + 1) + "/" + std::to_string(count);
    std::string problem;
    if (!by_index[k]) {
      problem = label + " is missing";
    } else if (by_index[k]->summary.is_null()) {
      problem = label + " is not complete (" + by_index[k]->dir + ": no summary.json; finish it with --resume)";
    }
    if (!problem.empty()) problems += (problems.empty() ? "" : "; ") + problem;
  }
  return problems;
}

// The shards 1/N..N/N of one run, in order; refused when they are not.
std::vector<ShardFolder> shardsOfOneRun(const std::vector<std::string>& dirs) {
  std::vector<ShardFolder> shards;
  for (const auto& dir : dirs) shards.push_back(readShardFolder(dir));
  const int count = shards.front().shard.count;
  std::vector<const ShardFolder*> by_index(count, nullptr);
  for (const auto& folder : shards) {
    if (folder.shard.count != count) {
      throw InputError(folder.dir + ": shard " + folder.shard.label() + " is of a run in " + std::to_string(count) +
                       " shards, not " + std::to_string(folder.shard.count));
    }
    if (const std::string difference = firstDifference(shards.front().identity, folder.identity); !difference.empty()) {
      throw InputError(folder.dir + ": not a shard of the same run as " + shards.front().dir + " (" + difference + ")");
    }
    const ShardFolder*& slot = by_index[folder.shard.index - 1];
    if (slot) throw InputError(folder.dir + ": shard " + folder.shard.label() + " is also in " + slot->dir);
    slot = &folder;
  }
  if (const std::string unfinished = unfinishedShards(by_index); !unfinished.empty()) throw InputError(unfinished);
  std::vector<ShardFolder> ordered;
  for (int k = 0; k < count; ++k) ordered.push_back(*by_index[k]);
  return ordered;
}

// The options of the run the shards belong to, from their run.json.
RunOptions optionsOfShards(const ShardFolder& first, const std::string& out, const std::string& catalog, bool force) {
  const nlohmann::json& identity = first.identity;
  RunOptions options;
  options.sensor = sensorFromJson(identity.at("sensor_contents"), joinPath(first.dir, "run.json"));
  options.sensor_label = identity.at("sensor").get<std::string>();
  // "auto": the catalog the shards name.
  const std::string named = identity.at("catalog").get<std::string>();
  options.catalog = catalog != kAutomaticCatalog ? resolvedCatalogChoice(catalog, options.sensor.nominal)
                    : named == kDeepCatalog       ? std::string(kDeepCatalog)
                                                  : defaultCatalogPath();
  if (catalogName(options.catalog) != named ||
      (identity.contains("catalog_checksum") && identity.at("catalog_checksum") != catalogChecksum(options.catalog))) {
    throw InputError(catalog + ": the shards were made with another catalog (" + identity.at("catalog").get<std::string>() +
                     ", checksum " + identity.value("catalog_checksum", "not recorded") + ")");
  }
  options.method = identity.at("centroid_method").get<std::string>();
  if (identity.contains("from_images")) {
    options.from_images = identity.at("from_images").get<std::string>();
    options.focal_tolerance = identity.at("focal_tolerance").get<double>();
  } else {
    options.frames = identity.at("frames").get<int>();
    options.seed = identity.at("seed").get<std::uint64_t>();
    options.save_frames = saveFramesFromString(identity.at("save_frames").get<std::string>());
  }
  options.out = out;
  options.force = force;
  return options;
}

// A shard's frames read back from its folder; a frame it could not process keeps its error.
void readShardFrames(const ShardFolder& folder, const RunOptions& options, const std::vector<std::string>& images,
                     std::vector<FrameRecord>& records, std::vector<std::string>& errors) {
  const int total = options.simulate() ? options.frames : static_cast<int>(images.size());
  for (int i = folder.shard.begin(total); i < folder.shard.end(total); ++i) {
    FrameRecord& record = records.emplace_back();
    record.index = i;
    record.image = options.simulate() ? joinPath(folder.dir, frameStem(i) + ".png") : images[i];
    std::string& error = errors.emplace_back();
    if (loadFrameOutputs(folder.dir, options.simulate(), false, record)) continue;
    for (const auto& failure : folder.summary.value("failures", nlohmann::json::array())) {
      if (failure.value("image", "") == fileName(record.image)) error = failure.value("error", "");
    }
    if (error.empty()) throw InputError(folder.dir + ": " + fileName(record.image) + " is incomplete (finish the shard with --resume)");
  }
}

}  // namespace

const CalibrationResult* RunResult::joint() const {
  for (const auto& outcome : summary.calibrations) {
    if (outcome.recommended() && outcome.result) return &*outcome.result;
  }
  return nullptr;
}

RunResult runPipeline(const RunOptions& options, const BatchHooks& hooks) {
  RunResult result(options.sensor, catalogFor(options.catalog, options.sensor.nominal, options.cache_dir), options.simulate());
  result.started = std::chrono::steady_clock::now();
  const nlohmann::json identity = runIdentity(options);
  const auto attitudes = planFrames(options, result.frames);
  result.folder = claimRunFolder(options, identity, plannedOutputs(result.frames, result.simulate));
  // Rendered frames come from a camera known to a few %; real images from a rough guess.
  const double tolerance = result.simulate ? kRenderedFocalTolerance : options.focal_tolerance;
  const FieldDatabases databases(result.catalog, result.sensor.nominal, tolerance, options.cache_dir);
  FrameStages stages =
      FrameStages::forSensor(result.sensor, result.catalog, databases, centroidMethodFromString(options.method), tolerance);
  stages.epoch_year = options.epoch_year;
  const RunContext context{options, result.sensor, result.catalog, stages};
  const BatchOutcome batch = runBatch(
      static_cast<int>(result.frames.size()), defaultThreadCount(),
      [&](int i) { processFrame(context, attitudes[i], result.frames[i]); }, hooks);
  result.interrupted = batch.interrupted();
  // A stop requested during the frames, even after the last began, ends the run before the
  // calibration: --resume then does only what is left.
  result.stopped = result.interrupted > 0 || (hooks.stop_requested && hooks.stop_requested());
  if (result.stopped) return result;
  calibrateAndSummarise(options, batch, result);
  return result;
}

RunResult mergeShards(const std::vector<std::string>& shard_dirs, const std::string& out, const std::string& catalog, bool force) {
  if (shard_dirs.empty()) throw InputError("merge: no shard folders given");
  const std::vector<ShardFolder> shards = shardsOfOneRun(shard_dirs);
  const RunOptions options = optionsOfShards(shards.front(), out, catalog, force);
  RunResult result(options.sensor, catalogFor(options.catalog, options.sensor.nominal, options.cache_dir), options.simulate());
  result.started = std::chrono::steady_clock::now();
  const std::vector<std::string> images = options.simulate() ? std::vector<std::string>{} : imagesIn(options.from_images);
  BatchOutcome batch;
  for (const auto& folder : shards) readShardFrames(folder, options, images, result.frames, batch.errors);
  batch.not_begun.assign(result.frames.size(), 0);
  result.folder = claimRunFolder(options, shards.front().identity, plannedOutputs({}, options.simulate()));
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
