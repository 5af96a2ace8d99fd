// `starcal merge`: the shards of one run read, checked and joined, then fitted again or their
// fits combined (merge --combine). The steps it shares with `run` are in run_steps.hpp.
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
#include "starcal/run_record.hpp"
#include "starcal/wcs.hpp"

#include "run_steps.hpp"

namespace starcal {
namespace {

using namespace run_steps;


// One folder of `starcal merge`: a complete shard of a run.
struct ShardFolder {
  std::string dir;
  RunRecord record;  // its run.json without the shard
  Shard shard;
  bool complete = false;  // its summary.json is written (the last file a run writes)
  std::string summaryPath() const { return joinPath(dir, "summary.json"); }
};

ShardFolder readShardFolder(const std::string& dir) {
  const std::string record = joinPath(dir, "run.json");
  if (!exists(record)) {
    throw InputError(dir + ": not started or killed while starting (it holds no run.json): rerun it (the same line with --resume)");
  }
  ShardFolder folder{dir, loadRunRecord(record), {}, {}};
  if (!folder.record.shard) throw InputError(dir + ": not a shard (its run.json records no --shard K/N)");
  folder.shard = *folder.record.shard;
  folder.record.shard.reset();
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
    if (const std::string difference = firstDifference(toJson(shards.front().record), toJson(folder.record)); !difference.empty()) {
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
  const RunRecord& record = first.record;
  RunOptions options;
  options.sensor = sensorFromOwnJson(record.sensor_contents, joinPath(first.dir, "run.json"));
  options.sensor_label = record.sensor_label;
  // "auto": the catalog the shards name.
  const std::string& named = record.catalog;
  options.catalog = catalog != kAutomaticCatalog ? resolvedCatalogChoice(catalog, options.sensor.nominal)
                    : named == kDeepCatalog       ? std::string(kDeepCatalog)
                                                  : defaultCatalogPath();
  if (catalogRecordName(options.catalog) != named ||
      (record.catalog_checksum && *record.catalog_checksum != catalogRecordChecksum(options.catalog))) {
    throw InputError(catalog + ": the shards were made with another catalog (" + named + ", checksum " +
                     record.catalog_checksum.value_or("not recorded") + ")");
  }
  options.method = record.centroid_method;
  if (!record.rendered()) {
    options.from_images = record.from_images;
    options.focal_tolerance = record.focal_tolerance;
    options.image_size = record.image_size;
  } else {
    options.frames = record.frames;
    options.seed = record.seed;
    options.save_frames = record.save_frames;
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
  result.folder = claimRunFolder(options, toJson(shards.front().record), plannedOutputs({}, options.simulate()));
  writeFrameTable(joinPath(options.out, kFrameTableFile), result.frame_table);
  if (result.simulate) combineTruthChecks(results, table_begins, result);
  result.frame_table.clear();  // written; its checks are moved out
  writeCalibrationsAndSummary(summary, options.out);
  result.timings.threads = 1;
  result.timings.process_cpu_s = processCpuSeconds();
  result.timings.wall_s = msSince(result.started) / 1000;
}

}  // namespace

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
  result.folder = claimRunFolder(options, toJson(shards.front().record), plannedOutputs({}, options.simulate()));
  calibrateAndSummarise(options, batch, result);
  return result;
}

}  // namespace starcal
