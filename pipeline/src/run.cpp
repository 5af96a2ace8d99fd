#include "starcal/run.hpp"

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
  // A .wcs describes an image file: a rendered frame that is not saved gets none (its fit, a
  // least-squares SIP polynomial, was half of such a frame's cost).
  const bool image_exists = !c.options.simulate() || isSaved(c.options, record.index);
  writeIdentificationFiles(stem, record.id, image_exists, Durability::kLater);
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
    if (options.image_size) identity["image_size"] = {options.image_size->width_px, options.image_size->height_px};
  }
  if (options.simulate()) identity["save_frames"] = toString(options.framesToSave());
  if (options.shard.count > 1) identity["shard"] = options.shard.label();
  return identity;
}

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
    const auto random = randomAttitudes(options.pointing ? 0 : options.frames, options.seed);
    for (int i = options.shard.begin(options.frames); i < options.shard.end(options.frames); ++i) {
      attitudes.push_back(options.pointing ? *options.pointing : random[i]);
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
  }
  return rows;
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
  recordRunSettings(options, summary);
  summariseFrames(result, batch, summary);
  const std::vector<IdentificationOutcome> checks = result.simulate ? evaluateAgainstTruth(result, summary) : std::vector<IdentificationOutcome>{};
  result.frame_table = frameTable(result, checks);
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

// One folder of `starcal merge`: a complete shard of a run.
struct ShardFolder {
  std::string dir;
  nlohmann::json identity;  // its run.json without "shard"
  Shard shard;
  bool complete = false;  // its summary.json is written (the last file a run writes)
  std::string summaryPath() const { return joinPath(dir, "summary.json"); }
};

ShardFolder readShardFolder(const std::string& dir) {
  const std::string record = joinPath(dir, "run.json");
  if (!exists(record)) {
    throw InputError(dir + ": not started or killed while starting (it holds no run.json): rerun it (the same line with --resume)");
  }
  ShardFolder folder{dir, readJsonFile(record), {}, {}};
  if (!folder.identity.contains("shard") || !folder.identity["shard"].is_string()) {
    throw InputError(dir + ": not a shard (its run.json records no --shard K/N)");
  }
  folder.shard = shardFromString(folder.identity["shard"].get<std::string>());
  folder.identity.erase("shard");
  folder.complete = exists(folder.summaryPath());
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
    } else if (!by_index[k]->complete) {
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
  options.sensor = sensorFromOwnJson(identity.at("sensor_contents"), joinPath(first.dir, "run.json"));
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
    if (identity.contains("image_size")) {
      const auto& size = identity.at("image_size");
      options.image_size = ImageSize{size.at(0).get<int>(), size.at(1).get<int>()};
    }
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
  const nlohmann::json shard_summary = readJsonFile(folder.summaryPath());
  for (int i = folder.shard.begin(total); i < folder.shard.end(total); ++i) {
    FrameRecord& record = records.emplace_back();
    record.index = i;
    record.image = options.simulate() ? joinPath(folder.dir, frameStem(i) + ".png") : images[i];
    std::string& error = errors.emplace_back();
    if (loadFrameOutputs(folder.dir, options.simulate(), false, record)) continue;
    for (const auto& failure : shard_summary.value("failures", nlohmann::json::array())) {
      if (failure.value("image", "") == fileName(record.image)) error = failure.value("error", "");
    }
    if (error.empty()) throw InputError(folder.dir + ": " + fileName(record.image) + " is incomplete (finish the shard with --resume)");
  }
}

// A shard's frame table appended to `table`; it must list exactly the frames of its range.
void appendShardFrameTable(const ShardFolder& folder, int total_frames, std::vector<FrameTableRow>& table) {
  const std::string path = joinPath(folder.dir, kFrameTableFile);
  if (!exists(path)) {
    throw InputError(folder.dir + ": no " + std::string(kFrameTableFile) +
                     " (the shard was made by an older starcal); merge with --refit, which reads its frames");
  }
  std::vector<FrameTableRow> rows = readFrameTable(path);
  const int begin = folder.shard.begin(total_frames), end = folder.shard.end(total_frames);
  bool listed = static_cast<int>(rows.size()) == end - begin;
  for (std::size_t k = 0; listed && k < rows.size(); ++k) listed = rows[k].index == begin + static_cast<int>(k);
  if (!listed) {
    throw InputError(path + ": does not list the frames " + std::to_string(begin) + " to " + std::to_string(end - 1) + " of shard " +
                     folder.shard.label());
  }
  table.insert(table.end(), std::make_move_iterator(rows.begin()), std::make_move_iterator(rows.end()));
}

std::vector<FrameNote> notesFrom(const nlohmann::json& notes, const char* text_key) {
  std::vector<FrameNote> out;
  for (const auto& note : notes) {
    out.push_back({note.value("image", ""), note.value(text_key, ""), identifyFailureFromString(note.value("failure", "none"))});
  }
  return out;
}

// What `merge` combines of one shard, read from its summary.json (one shard's summary at a
// time: a thousand of them held as JSON would take gigabytes).
struct ShardResults {
  std::vector<FrameNote> failures, not_identified;
  int frames_identified = 0;
  std::vector<std::optional<CalibrationResult>> fits;  // kTable2Fits' order
  std::vector<std::string> reasons;                    // why a fit was not determined
  std::optional<DetectionEvaluation> detection;        // rendered runs
  std::vector<IdentifyEvaluation::Failure> identification_failures;
  double residual_rms_true_camera_arcsec = 0.0;
};

// A shard's summary.json is its folder's own: written for the shard its run.json names, beside
// that run.json and that frames.csv (their checksums recorded when it was written).
void requireOwnSummary(const ShardFolder& folder, const FieldReader& summary) {
  const std::string redo = "; write its own with the shard's run line and --resume";
  if (!summary.has("shard")) {
    summary.fail("shard", "is missing (a shard's summary written by an older starcal); merge with --refit, which reads its frames");
  }
  const FieldReader record = summary.object("shard");
  if (const std::string label = record.text("label"); label != folder.shard.label()) {
    record.fail("label", "is " + label + ", but the folder's run.json is of shard " + folder.shard.label() +
                             ": the summary.json is another shard's" + redo);
  }
  if (record.text("run_json_checksum") != fileChecksum(joinPath(folder.dir, "run.json"))) {
    record.fail("run_json_checksum", "is not the folder's run.json's: the summary.json is of another run's shard" + redo);
  }
  if (record.text("frames_csv_checksum") != fileChecksum(joinPath(folder.dir, kFrameTableFile))) {
    record.fail("frames_csv_checksum", std::string("is not the folder's ") + kFrameTableFile +
                                           "'s: one of the two was changed, or comes from another shard" + redo);
  }
}

// A fit read from a shard, before it is combined: counts within the shard's own, and an
// information matrix that can be trusted (requireCombinable).
void requireCombinableFit(const CalibrationResult& fit, int frames_identified, const std::string& where) {
  if (fit.frames < 1 || fit.frames > frames_identified || fit.stars < 2 || fit.pairs < 1) {
    throw InputError(where + ": frames " + std::to_string(fit.frames) + ", stars " + std::to_string(fit.stars) + ", pairs " +
                     std::to_string(fit.pairs) + " are not counts of a fit on the shard's " + std::to_string(frames_identified) +
                     " identified frames");
  }
  requireCombinable(fit, where);
}

// `identified`: how many frames the shard's frames.csv lists as identified.
ShardResults readShardResults(const ShardFolder& folder, bool rendered, int identified) {
  const std::string file = folder.summaryPath();
  const nlohmann::json summary = readJsonFile(file);
  const FieldReader fields(summary, file);
  requireOwnSummary(folder, fields);
  ShardResults shard;
  shard.failures = notesFrom(summary.value("failures", nlohmann::json::array()), "error");
  shard.not_identified = notesFrom(summary.value("not_identified", nlohmann::json::array()), "reason");
  shard.frames_identified = fields.integer("frames_identified");
  if (shard.frames_identified != identified) {
    fields.fail("frames_identified", "is " + std::to_string(shard.frames_identified) + ", but the shard's " + kFrameTableFile + " lists " +
                                         std::to_string(identified) + " identified frames");
  }
  const nlohmann::json& fits = summary.at("calibrations");
  // A shard that identified no frame fitted nothing (its list is empty).
  if (fits.empty()) {
    shard.fits.resize(std::size(kTable2Fits));
    shard.reasons.assign(std::size(kTable2Fits), "no frame identified");
  } else if (fits.size() != std::size(kTable2Fits)) {
    throw InputError(file + ": holds " + std::to_string(fits.size()) + " calibrations, not " + std::to_string(std::size(kTable2Fits)));
  }
  for (std::size_t k = 0; k < fits.size(); ++k) {
    const bool determined = fits[k].value("determined", true);
    shard.fits.push_back(determined ? std::optional(calibrationResultFromJson(fits[k], file)) : std::nullopt);
    shard.reasons.push_back(determined ? "" : fits[k].value("reason", "not determined"));
    if (determined) requireCombinableFit(*shard.fits.back(), shard.frames_identified, file + ": calibrations[" + std::to_string(k) + "]");
  }
  if (rendered) {
    shard.detection = detectionEvaluationFromJson(summary.at("detection"), file);
    for (const auto& failure : summary.at("identification").value("failures_first_50", nlohmann::json::array())) {
      shard.identification_failures.push_back({failure.value("frame", 0), failure.value("reason", "")});
    }
    shard.residual_rms_true_camera_arcsec = summary.value("residual_rms_true_camera_arcsec", 0.0);
  }
  return shard;
}

// One fit of kTable2Fits across the shards: their results combined, or the first shard's reason.
// Each shard's fit against the other shards' combined (agreementOfParts): shards that disagree
// beyond chance are refused, naming the one furthest off, or with allow_disagreement make the
// calibration weak. Only the recommended (joint) fit is tested: the paper's model leaves the
// distortion out, so its shards differ by more than their statistical errors whatever the camera
// (honest shards of one rendered run measured p = 1e-114), and its fits are the paper's table.
void checkAgreement(const std::vector<CalibrationResult>& parts, const std::vector<const ShardFolder*>& of_part, std::size_t fit_index,
                    bool allow_disagreement, CalibrationResult& combined) {
  const std::vector<PartAgreement> agreements = agreementOfParts(parts);
  std::size_t worst = parts.size(), disagreeing = 0;
  for (std::size_t k = 0; k < parts.size(); ++k) {
    if (!disagreesBeyondChance(agreements[k], parts.size())) continue;
    ++disagreeing;
    if (worst == parts.size() || agreements[k].chi_square / agreements[k].degrees_of_freedom >
                                     agreements[worst].chi_square / agreements[worst].degrees_of_freedom) {
      worst = k;
    }
  }
  if (disagreeing == 0) return;
  const PartAgreement& a = agreements[worst];
  const std::string fit_name = CalibrationOutcome{kTable2Fits[fit_index], std::nullopt, ""}.name();
  char text[640];
  std::snprintf(text, sizeof text,
                "%s: calibrations[%zu] (%s) disagrees with the other shards' combined fit: chi-square %.4g on %d degrees of freedom, "
                "p = %.2g, below %.2g (%g over %zu shards); its %s is %.3g standard errors off (%zu of the %zu shards disagree)",
                of_part[worst]->summaryPath().c_str(), fit_index, fit_name.c_str(), a.chi_square, a.degrees_of_freedom, a.p_value,
                kDisagreementProbability / static_cast<double>(parts.size()), kDisagreementProbability, parts.size(), a.most_off.c_str(),
                a.most_off_standard_errors, disagreeing, parts.size());
  if (!allow_disagreement) {
    throw InputError(std::string(text) + "; the shards are not of one camera, or one was changed: merge with --refit, or " +
                     "--allow-disagreement to combine them anyway (the calibration is then weak)");
  }
  combined.known_problems.push_back(std::string("combined from shards that disagree (--allow-disagreement): ") + text);
}

CalibrationOutcome combinedOutcome(const std::vector<ShardFolder>& shards, std::vector<ShardResults>& results, std::size_t fit_index,
                                   bool allow_disagreement) {
  CalibrationOutcome outcome{kTable2Fits[fit_index], std::nullopt, ""};
  std::vector<CalibrationResult> parts;
  std::vector<const ShardFolder*> of_part;
  std::string first_reason;
  for (std::size_t k = 0; k < results.size(); ++k) {
    std::optional<CalibrationResult>& fit = results[k].fits[fit_index];
    if (fit) {
      parts.push_back(std::move(*fit));
      of_part.push_back(&shards[k]);
      fit.reset();
    } else if (first_reason.empty()) {
      first_reason = shards[k].dir + ": " + results[k].reasons[fit_index];
    }
  }
  if (parts.empty()) {
    outcome.reason = "not determined in any shard (" + first_reason + ")";
    return outcome;
  }
  try {
    outcome.result = combineCalibrations(parts);
    if (outcome.recommended()) checkAgreement(parts, of_part, fit_index, allow_disagreement, *outcome.result);
    if (parts.size() < shards.size()) {
      outcome.result->note += "; determined in " + std::to_string(parts.size()) + " of " + std::to_string(shards.size()) +
                              " shards only (" + first_reason + ")";
    }
  } catch (const NoSolutionError& error) {
    outcome.reason = std::string("the shards' fits cannot be combined (") + error.what() + "); merge with --refit";
  }
  return outcome;
}

// Rendered campaigns: detection and identification from the shards' summaries and frame
// tables (the table's checks moved out of it), the true camera's residual pooled over the pairs.
void combineTruthChecks(std::vector<ShardResults>& results, const std::vector<std::size_t>& table_begins, RunResult& result) {
  RunSummary& summary = result.summary;
  std::vector<DetectionEvaluation> detections;
  std::vector<IdentificationOutcome> checks;
  std::vector<IdentifyEvaluation::Failure> failures;
  double residual_sum = 0.0, pairs_total = 0.0;
  for (std::size_t k = 0; k < results.size(); ++k) {
    detections.push_back(std::move(*results[k].detection));
    const int checked_before = static_cast<int>(checks.size());
    double pairs = 0.0;
    const std::size_t end = k + 1 < table_begins.size() ? table_begins[k + 1] : result.frame_table.size();
    for (std::size_t row = table_begins[k]; row < end; ++row) {
      FrameTableRow& frame = result.frame_table[row];
      if (frame.truth_check) checks.push_back(std::move(*frame.truth_check));
      if (frame.status == FrameStatus::kIdentified) pairs += 0.5 * frame.matches * (frame.matches - 1.0);
    }
    for (const auto& failure : results[k].identification_failures) failures.push_back({checked_before + failure.frame, failure.reason});
    const double rms = results[k].residual_rms_true_camera_arcsec;
    residual_sum += pairs * rms * rms;
    pairs_total += pairs;
  }
  summary.detection = combineDetections(detections);
  summary.identification = evaluateOutcomes(checks);
  failures.resize(std::min(failures.size(), summary.identification->failures.size()));
  summary.identification->failures = std::move(failures);
  summary.residual_rms_true_camera_arcsec = pairs_total > 0.0 ? std::sqrt(residual_sum / pairs_total) : 0.0;
  summary.truth_camera = result.sensor.truth;
}

// merge without the frames: every number from the shards' summaries and frame tables. Every
// shard is read and its fits combined before `out` is claimed: a refused merge writes nothing.
// The merged frame table is written first, and its truth checks then moved into the evaluation.
void combineShards(const std::vector<ShardFolder>& shards, const RunOptions& options, int total, bool allow_disagreement, RunResult& result) {
  RunSummary& summary = result.summary;
  std::vector<ShardResults> results;
  std::vector<std::size_t> table_begins;
  for (const ShardFolder& folder : shards) {
    table_begins.push_back(result.frame_table.size());
    appendShardFrameTable(folder, total, result.frame_table);
    const auto identified = std::count_if(result.frame_table.begin() + static_cast<std::ptrdiff_t>(table_begins.back()), result.frame_table.end(),
                                          [](const FrameTableRow& row) { return row.status == FrameStatus::kIdentified; });
    ShardResults& shard = results.emplace_back(readShardResults(folder, options.simulate(), static_cast<int>(identified)));
    summary.failures.insert(summary.failures.end(), shard.failures.begin(), shard.failures.end());
    summary.not_identified.insert(summary.not_identified.end(), shard.not_identified.begin(), shard.not_identified.end());
    summary.frames_identified += shard.frames_identified;
  }
  summary.frames = static_cast<int>(result.frame_table.size());
  recordRunSettings(options, summary);
  const auto calibrate_start = std::chrono::steady_clock::now();
  // With no frame identified there is nothing to calibrate: said once, not per model (as a run does).
  if (summary.frames_identified > 0) {
    for (std::size_t fit = 0; fit < std::size(kTable2Fits); ++fit) summary.calibrations.push_back(combinedOutcome(shards, results, fit, allow_disagreement));
  }
  summary.calibrations_combined_from_shards = static_cast<int>(shards.size());
  result.timings.calibrate_s = msSince(calibrate_start) / 1000;
  result.folder = claimRunFolder(options, shards.front().identity, plannedOutputs({}, options.simulate()));
  writeFrameTable(joinPath(options.out, kFrameTableFile), result.frame_table);
  if (result.simulate) combineTruthChecks(results, table_begins, result);
  result.frame_table.clear();  // written; its checks are moved out
  writeCalibrationsAndSummary(summary, options.out);
  result.timings.threads = 1;
  result.timings.process_cpu_s = processCpuSeconds();
  result.timings.wall_s = msSince(result.started) / 1000;
}

}  // namespace

const CalibrationResult* RunResult::joint() const {
  for (const auto& outcome : summary.calibrations) {
    if (outcome.recommended() && outcome.result) return &*outcome.result;
  }
  return nullptr;
}

RunResult runPipeline(const RunOptions& options, const BatchHooks& hooks) {
  if (options.simulate() && options.shard.end(options.frames) - options.shard.begin(options.frames) > kMostFramesInOneRun) {
    throw InputError("--frames " + std::to_string(options.frames) + " in " + std::to_string(options.shard.count) +
                     " shard(s) is more than " + std::to_string(kMostFramesInOneRun) + " frames in one; split it with --shard K/N, N >= " +
                     std::to_string((options.frames + kMostFramesInOneRun - 1) / kMostFramesInOneRun));
  }
  RunResult result(options.sensor, catalogFor(options.catalog, options.sensor.nominal, options.cache_dir), options.simulate());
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

RunResult mergeShards(const std::vector<std::string>& shard_dirs, const std::string& out, const std::string& catalog, bool force,
                      MergeCalibration calibration, bool allow_disagreement) {
  if (shard_dirs.empty()) throw InputError("merge: no shard folders given");
  const std::vector<ShardFolder> shards = shardsOfOneRun(shard_dirs);
  const RunOptions options = optionsOfShards(shards.front(), out, catalog, force);
  RunResult result(options.sensor, catalogFor(options.catalog, options.sensor.nominal, options.cache_dir), options.simulate());
  result.started = std::chrono::steady_clock::now();
  const std::vector<std::string> images = options.simulate() ? std::vector<std::string>{} : runImages(options);
  const int total = options.simulate() ? options.frames : static_cast<int>(images.size());
  const bool refit = calibration == MergeCalibration::kRefit || (calibration == MergeCalibration::kAutomatic && total <= kRefitFramesAtMost);
  if (!refit) {
    combineShards(shards, options, total, allow_disagreement, result);
    return result;
  }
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

void requireOneCameraUnlessSearched(const std::string& folder, const std::vector<ImageGroup>& groups, bool field_searched) {
  if (groups.size() <= 1 || field_searched) return;
  throw UsageError(folder + ": holds frames of " + describeImageGroups(groups) +
                   "; give one folder per camera, or --fov-deg MIN:MAX to search and calibrate each");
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
