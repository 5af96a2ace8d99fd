#include "run_pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <random>

#include "cli_common.hpp"
#include "experiment.hpp"
#include "inspect.hpp"
#include "pipeline.hpp"
#include "report.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/render.hpp"
#include "starcal/wcs.hpp"

namespace starcal::cli {
namespace {

struct FrameRecord {
  std::string image;  // path of the frame
  bool ok = false;
  bool interrupted = false;
  std::string error;
  std::optional<FrameTruth> truth;
  SpotList spots;
  Identification id;
  double ms[3] = {0, 0, 0};  // render or load + write, detect, identify
};

struct Context {
  const RunOptions& options;
  Sensor sensor;
  StarCatalog catalog;
  std::unique_ptr<FieldDatabases> databases;
  IdentifyOptions identify;
  DetectOptions detect;
  bool simulate;
};

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::vector<std::string> imagesIn(const std::string& dir) {
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error)) throw InputError(dir + ": not a folder");
  std::vector<std::string> images;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".fits" || ext == ".fit" || ext == ".jpg" || ext == ".jpeg") {
      images.push_back(entry.path().string());
    }
  }
  std::sort(images.begin(), images.end());
  if (images.empty()) throw InputError(dir + ": holds no PNG, TIFF, FITS or JPEG images");
  return images;
}

std::string stemIn(const std::string& out, const std::string& image) { return joinPath(out, fileName(stripExtension(image))); }

bool exists(const std::string& path) {
  std::error_code error;
  return std::filesystem::exists(path, error);
}

// A frame already complete from an earlier, interrupted run: all its outputs are present and
// readable (they were written atomically, so present means whole).
bool resumeFrame(const Context& c, FrameRecord& record) {
  const std::string stem = stemIn(c.options.out, record.image);
  if (!exists(stem + ".spots.json") || !exists(stem + ".id.json")) return false;
  if (c.simulate && (!exists(record.image) || !exists(stem + ".truth.json"))) return false;
  try {
    if (c.simulate) record.truth = loadTruth(stem + ".truth.json");
    record.spots = loadSpots(stem + ".spots.json");
    record.id = loadIdentification(stem + ".id.json");
  } catch (const InputError&) {
    return false;  // unreadable leftovers are redone
  }
  record.ok = true;
  return true;
}

void processFrame(const Context& c, int index, const std::optional<Attitude>& attitude, FrameRecord& record) {
  if (c.options.resume && resumeFrame(c, record)) return;
  auto start = std::chrono::steady_clock::now();
  LoadedImage image;  // a rendered frame goes to detection as its counts, like a 16-bit file
  DetectOptions detect = c.detect;
  const std::string stem = stemIn(c.options.out, record.image);
  if (c.simulate) {
    RenderedFrame frame = renderFrame(c.sensor, c.catalog, *attitude, frameSeed(c.options.seed, index));
    frame.truth.image = fileName(record.image);
    frame.truth.sensor = c.options.camera.label(c.options.default_sensor);
    writeImage16(record.image, frame.width, frame.height, frame.adu);
    writeJsonFile(stem + ".truth.json", toJson(frame.truth));
    image.counts = Image16{frame.width, frame.height, std::move(frame.adu)};
    record.truth = std::move(frame.truth);
  } else {
    image = loadFrameFor(record.image, &c.sensor, &detect.saturation_adu);
  }
  record.ms[0] = msSince(start);
  start = std::chrono::steady_clock::now();
  record.spots = detectSpots(image, detect);
  record.spots.image = fileName(record.image);
  writeJsonFile(stem + ".spots.json", toJson(record.spots));
  record.ms[1] = msSince(start);
  start = std::chrono::steady_clock::now();
  record.id = identifyStars(record.spots, c.sensor.nominal, c.catalog, *c.databases, c.identify);
  record.id.spots_file = fileName(stem) + ".spots.json";
  // The WCS first: a present .id.json then means the frame's outputs are complete.
  if (record.id.solved) writeWcsFile(stem + ".wcs", record.id.camera_estimate, record.id.attitude);
  writeJsonFile(stem + ".id.json", toJson(record.id));
  record.ms[2] = msSince(start);
  record.ok = true;
}

struct Calibrations {
  nlohmann::json summaries = nlohmann::json::array();
  std::optional<CalibrationResult> joint;
};

Calibrations calibrateAll(const Context& c, const std::vector<CalibrationFrame>& frames) {
  Calibrations out;
  for (const CalibrationFit& fit : kTable2Fits) {
    CalibrationOptions options;
    options.model = fit.model;
    options.selection = fit.selection;
    const std::string name = "calibration_" + toString(fit.model) + "_" + toString(fit.selection);
    try {
      // The joint model fits what the data determine (a narrow field may fix the principal point).
      const CalibrationResult result = fit.model == CalibrationModel::kJoint
                                           ? calibrateWhatTheDataDetermine(frames, c.sensor.nominal, options)
                                           : calibrate(frames, c.sensor.nominal, options);
      nlohmann::json j = toJson(result);
      // The joint model fits what the data determine: the one to use. The paper's fits are there
      // to compare with its Table 2.
      j["recommended"] = fit.model == CalibrationModel::kJoint;
      if (c.simulate) {
        j["error_vs_truth"] = {{"f_mm", result.camera.focal_mm - c.sensor.truth.focal_mm},
                               {"cx_mm", result.camera.cx_mm - c.sensor.truth.cx_mm},
                               {"cy_mm", result.camera.cy_mm - c.sensor.truth.cy_mm},
                               {"q1", result.camera.q1 - c.sensor.truth.q1}};
      }
      writeJsonFile(joinPath(c.options.out, name + ".json"), j);
      writeOpenCvYaml(joinPath(c.options.out, name + ".yaml"), result.camera);
      out.summaries.push_back(j);
      if (fit.model == CalibrationModel::kJoint) out.joint = result;
    } catch (const NoSolutionError& error) {
      out.summaries.push_back(
          {{"model", toString(fit.model)}, {"selection", toString(fit.selection)}, {"determined", false}, {"reason", error.what()}});
    }
  }
  return out;
}

void writeReport(const Context& c, const std::vector<FrameRecord>& records, const nlohmann::json& summary,
                 const nlohmann::json& timings, const std::optional<DetectionEvaluation>& detection,
                 const std::optional<IdentifyEvaluation>& identification, const Calibrations& calibrations,
                 const std::vector<CalibrationFrame>& calibration_frames) {
  ReportInput input;
  input.sensor = &c.sensor;
  input.has_truth = detection.has_value();
  input.summary = summary;
  input.timings = timings;
  input.detection = detection ? &*detection : nullptr;
  input.identification = identification ? &*identification : nullptr;
  for (const auto& r : records) {
    if (!r.ok) continue;
    input.matches_per_frame.push_back(static_cast<int>(r.id.matches.size()));
    if (r.ms[2] > 0) input.identify_ms.push_back(r.id.time_ms);  // the identifier, not its file writing
  }
  input.calibrations = calibrations.summaries;
  input.residuals_before = pairAngleErrors(calibration_frames, c.sensor.nominal);
  if (calibrations.joint) {
    input.residuals_after = pairAngleErrors(calibration_frames, calibrations.joint->camera);
    input.joint_camera = &calibrations.joint->camera;
  }
  // The frame view shows an identified frame when there is one.
  auto first = std::find_if(records.begin(), records.end(), [](const FrameRecord& r) { return r.ok && r.id.solved; });
  if (first == records.end()) first = std::find_if(records.begin(), records.end(), [](const FrameRecord& r) { return r.ok; });
  if (first != records.end()) {
    const Image image = loadImage(first->image).image;
    FrameOverlay overlay;
    overlay.spots = &first->spots;
    overlay.identification = &first->id;
    overlay.truth = first->truth ? &*first->truth : nullptr;
    overlay.catalog = &c.catalog;
    input.thumbnail_png = encodePng(inspectionView(image, overlay, 640.0 / std::max(image.width, image.height)));
    input.thumbnail_caption = fileName(first->image) + ": green circles detected spots" +
                              (first->id.solved ? ", yellow labels identified stars (HR and name)" : " (not identified)") +
                              (first->truth ? ", red crosses truth positions." : ".");
  }
  writeFileAtomically(joinPath(c.options.out, "report.html"), reportHtml(input));
}

void printSummary(const Context& c, int count, const nlohmann::json& summary, const nlohmann::json& timings) {
  std::printf("starcal run: %d frames (%s) into %s/\n", count, c.simulate ? "rendered" : "from images", c.options.out.c_str());
  if (summary.contains("detection")) {
    const auto& d = summary["detection"];
    const auto& i = summary["identification"];
    std::printf("centroids: completeness (SNR >= 10) %.2f %%, rms/axis %.4f px (SNR >= 20), %.2f false/frame\n",
                100 * d["completeness_snr_ge_10"].get<double>(), d["centroid_snr_ge_20"]["rms_per_axis_px"].get<double>(),
                d["false_detections_per_frame"].get<double>());
    std::printf("identification: %d/%d solved, %d with a wrong match\n", i["solved_correct_ge_5_matches"].get<int>(), count,
                i["frames_with_any_wrong_match"].get<int>());
  } else {
    std::printf("identification: %d/%d frames solved\n", summary["frames_identified"].get<int>(), count);
  }
  // Every frame that was not identified, by name and reason (summary.json keeps them all).
  constexpr std::size_t kListed = 20;
  const auto& missed = summary["not_identified"];
  for (std::size_t k = 0; k < std::min(kListed, missed.size()); ++k) {
    std::printf("  %s: not identified: %s\n", missed[k]["image"].get<std::string>().c_str(),
                missed[k]["reason"].get<std::string>().c_str());
  }
  if (missed.size() > kListed) std::printf("  ... and %zu more (summary.json lists them)\n", missed.size() - kListed);
  for (const auto& cal : summary["calibrations"]) {
    const std::string model = cal["model"], selection = cal["selection"];
    if (!cal.value("determined", true)) {
      std::printf("  %-5s %-5s: not determined: %s\n", model.c_str(), selection.c_str(), cal["reason"].get<std::string>().c_str());
      continue;
    }
    const auto& cam = cal["camera"];
    std::printf("  %-5s %-5s: f %.5f  cx %+.5f  cy %+.5f mm  q1 %.4e  rms %.2f\" -> %.2f\"", model.c_str(), selection.c_str(),
                cam["focal_mm"].get<double>(), cam["cx_mm"].get<double>(), cam["cy_mm"].get<double>(), cam["q1"].get<double>(),
                cal["residual_rms_before_arcsec"].get<double>(), cal["residual_rms_after_arcsec"].get<double>());
    if (cal.contains("error_vs_truth")) std::printf("  (f error %+.2f um)", cal["error_vs_truth"]["f_mm"].get<double>() * 1e3);
    std::printf("%s\n", cal.value("recommended", false) ? "  <- recommended" : "");
    if (!cal.value("note", std::string()).empty()) std::printf("    note: %s\n", cal["note"].get<std::string>().c_str());
    if (cal.value("recommended", false)) printQuality(cal["quality"], cal["camera"]["pitch_mm"].get<double>(), "    ");
  }
  if (c.simulate) {
    std::printf("  truth: f %.5f  cx %+.5f  cy %+.5f mm  q1 %.4e; centroid-noise floor %.2f\"\n", c.sensor.truth.focal_mm,
                c.sensor.truth.cx_mm, c.sensor.truth.cy_mm, c.sensor.truth.q1,
                summary["residual_rms_true_camera_arcsec"].get<double>());
  }
  const auto& t = timings["stage_seconds"];
  std::printf("report: %s\n", joinPath(c.options.out, "report.html").c_str());
  std::printf("time: render/load+write %.2f s, detect %.2f s, identify %.2f s (per-frame wall clock summed over frames, "
              "%d at a time), calibrate %.2f s; wall %.2f s, CPU %.2f s\n",
              t["render_or_load_and_write"].get<double>(), t["detect"].get<double>(), t["identify"].get<double>(),
              defaultThreadCount(), t["calibrate"].get<double>(), timings["wall_s"].get<double>(),
              timings["process_cpu_s"].get<double>());
}

// What makes a run the run it is (not --quiet, --resume or --force): stored as run.json in its
// folder, so that a later --resume or rerun can tell whether the folder is its own.
nlohmann::json runIdentity(const RunOptions& options, const Sensor& sensor) {
  nlohmann::json identity;
  identity["sensor"] = options.camera.label(options.default_sensor);
  identity["sensor_contents"] = toJson(sensor);
  identity["catalog"] = fileName(options.catalog);
  identity["centroid_method"] = options.method;
  if (options.from_images.empty()) {
    identity["frames"] = options.frames;
    identity["seed"] = options.seed;
    identity["pointing"] = options.pointing ? toJson(*options.pointing) : nlohmann::json();
  } else {
    identity["from_images"] = options.from_images;
    identity["focal_tolerance"] = options.focal_tolerance;
  }
  return identity;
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

// Files a run writes (and their temporaries): what --force may delete, and nothing else.
bool isRunOutput(const std::string& name) {
  static const char* const kSuffixes[] = {".png", ".tif", ".fits", ".json", ".yaml", ".wcs", ".html"};
  const bool own_name = name.rfind("frame_", 0) == 0 || name.rfind("calibration_", 0) == 0 || name == "summary.json" ||
                        name == "timings.json" || name == "run.json" || name == "report.html" || name.rfind(".", 0) == 0 ||
                        name.find(".spots.json") != std::string::npos || name.find(".id.json") != std::string::npos ||
                        name.find(".wcs") != std::string::npos;
  return own_name && std::any_of(std::begin(kSuffixes), std::end(kSuffixes), [&](const char* suffix) {
           const std::string s = suffix;
           return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
         });
}

// A run folder belongs to one run. An empty or new folder is claimed; a folder of the same run
// (its run.json equal) is kept, for --resume or a rerun; anything else is refused, unless
// --force, which empties it first.
void claimRunFolder(const RunOptions& options, const nlohmann::json& identity) {
  const std::string& dir = options.out;
  const std::string record = joinPath(dir, "run.json");
  std::error_code error;
  const bool empty = !std::filesystem::exists(dir, error) || std::filesystem::is_empty(dir, error);
  if (!empty && options.force) {
    // Only a folder of starcal outputs is emptied: --force on the wrong folder must not cost a file.
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (!entry.is_regular_file() || !isRunOutput(entry.path().filename().string())) {
        throw InputError(dir + ": --force empties only folders of starcal outputs, and " + entry.path().filename().string() +
                         " is not one; choose another --out");
      }
    }
    for (const auto& entry : std::filesystem::directory_iterator(dir)) std::filesystem::remove(entry.path());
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
  ensureDirectory(dir);
  writeJsonFile(record, identity);
}

// The reason most frames failed for, grouped by what precedes the details in parentheses.
std::string mostCommonReason(const nlohmann::json& not_identified) {
  std::map<std::string, int> counts;
  for (const auto& frame : not_identified) {
    const std::string reason = frame["reason"].get<std::string>();
    ++counts[reason.substr(0, reason.find(" ("))];
  }
  const auto best = std::max_element(counts.begin(), counts.end(), [](auto& a, auto& b) { return a.second < b.second; });
  if (best == counts.end()) return "none recorded";
  for (const auto& frame : not_identified) {  // the first full reason of that kind, with its details
    const std::string reason = frame["reason"].get<std::string>();
    if (reason.rfind(best->first, 0) == 0) return reason + (counts.size() > 1 ? " (and others)" : "");
  }
  return best->first;
}

// Rendering needs a sensor file (default he2016); real images need the camera said, never assumed.
Sensor runSensor(const RunOptions& options) {
  if (options.from_images.empty()) {
    if (options.camera.givesGeometry()) {
      throw InputError("--fov-deg and --focal-mm describe a real camera for --from-images; rendering needs a --sensor file");
    }
    return options.camera.resolve(0, 0, options.default_sensor, "");
  }
  if (!options.camera.givesCamera()) {
    throw InputError(options.from_images + ": --from-images needs the camera: --sensor FILE, --fov-deg W, or --focal-mm F with --pitch-mm P");
  }
  const std::string first = imagesIn(options.from_images).front();
  const LoadedImage image = loadImage(first);
  return options.camera.resolve(image.image.width, image.image.height, options.default_sensor, first);
}

}  // namespace

int runPipeline(const RunOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  const InterruptGuard interrupt;  // SIGINT/SIGTERM: finish the frames in hand, write nothing half
  Context c{options, runSensor(options), StarCatalog::load(options.catalog), {}, {}, {}, options.from_images.empty()};
  claimRunFolder(options, runIdentity(options, c.sensor));
  // Rendered frames come from a camera known to a few %; real images from a rough guess.
  const double tolerance = c.simulate ? 0.10 : options.focal_tolerance;
  c.databases = std::make_unique<FieldDatabases>(c.catalog, c.sensor.nominal, tolerance, defaultCacheDir());
  c.identify = identifyOptionsFor(c.sensor.nominal, tolerance);
  c.detect = detectOptionsFor(c.sensor, centroidMethodFromString(options.method));

  std::vector<FrameRecord> records;
  std::vector<std::optional<Attitude>> attitudes;
  if (c.simulate) {
    std::mt19937_64 rng(options.seed);
    for (int i = 0; i < options.frames; ++i) {
      attitudes.push_back(options.pointing ? *options.pointing : randomAttitude(rng));
      records.emplace_back().image = joinPath(options.out, frameStem(i) + ".png");
    }
  } else {
    for (const auto& image : imagesIn(options.from_images)) records.emplace_back().image = image;
    attitudes.resize(records.size());
  }
  const int count = static_cast<int>(records.size());
  Progress progress("frames", count, options.quiet);
  parallelFor(count, defaultThreadCount(), [&](int i) {
    FrameRecord& record = records[i];
    if (interrupt.requested()) {
      record.interrupted = true;
      return;
    }
    try {
      processFrame(c, i, attitudes[i], record);
    } catch (const InputError& error) {
      record.error = error.what();
      std::fprintf(stderr, "starcal: error: %s (frame skipped)\n", error.what());
    }
    progress.step();
  });
  progress.finish();
  const int interrupted = static_cast<int>(std::count_if(records.begin(), records.end(), [](auto& r) { return r.interrupted; }));
  if (interrupted > 0) {
    std::fprintf(stderr, "starcal: interrupted; %d of %d frames complete in %s (run again with --resume to finish)\n",
                 count - interrupted, count, options.out.c_str());
    return 130;
  }

  const auto calibrate_start = std::chrono::steady_clock::now();
  std::vector<Identification> ids;
  for (const auto& r : records) {
    if (r.ok) ids.push_back(r.id);
  }
  const auto calibration_frames = calibrationFrames(ids, c.catalog);
  // With no frame identified there is nothing to calibrate: say that once, not per model.
  const Calibrations calibrations = calibration_frames.empty() ? Calibrations{} : calibrateAll(c, calibration_frames);
  const double calibrate_ms = msSince(calibrate_start);

  // summary.json holds only what the data determine, so a resumed run reproduces it exactly;
  // times go to timings.json.
  nlohmann::json summary;
  int solved = 0, failed = 0;
  nlohmann::json failures = nlohmann::json::array();
  nlohmann::json not_identified = nlohmann::json::array();
  for (const auto& r : records) {
    solved += r.ok && r.id.solved;
    if (!r.ok) {
      ++failed;
      failures.push_back({{"image", fileName(r.image)}, {"error", r.error}});
    } else if (!r.id.solved) {
      not_identified.push_back({{"image", fileName(r.image)}, {"reason", r.id.reason}});
    }
  }
  summary["frames"] = count;
  summary["frames_failed_to_process"] = failed;
  summary["failures"] = failures;
  summary["frames_identified"] = solved;
  summary["not_identified"] = not_identified;
  summary["sensor"] = options.camera.label(options.default_sensor);
  summary["seed"] = options.seed;
  summary["centroid_method"] = options.method;
  summary["calibrations"] = calibrations.summaries;
  std::optional<DetectionEvaluation> detection;
  std::optional<IdentifyEvaluation> identification;
  if (c.simulate) {
    std::vector<FrameDetection> detections;
    std::vector<FrameIdentification> identifications;
    for (const auto& r : records) {
      if (!r.ok) continue;
      detections.push_back({*r.truth, r.spots});
      identifications.push_back({*r.truth, r.id});
    }
    detection = evaluateDetection(detections);
    identification = evaluateIdentification(identifications);
    summary["detection"] = detection->report;
    nlohmann::json id_report = identification->report;
    for (const char* timing : {"time_ms_median", "time_ms_p99", "time_ms_max"}) id_report.erase(timing);
    summary["identification"] = id_report;
    summary["residual_rms_true_camera_arcsec"] = pairAngleRmsArcsec(calibration_frames, c.sensor.truth);
  }
  double sums[3] = {0, 0, 0};
  int resumed = 0;
  for (const auto& r : records) {
    for (int s = 0; s < 3; ++s) sums[s] += r.ms[s];
    resumed += r.ok && r.ms[1] == 0.0;
  }
  nlohmann::json timings;
  // Per frame each stage is timed by the wall clock; summed over frames that run two at a time
  // it is not CPU time, which the process measures itself.
  timings["process_cpu_s"] = static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
  timings["stage_seconds"] = {{"render_or_load_and_write", sums[0] / 1000},
                      {"detect", sums[1] / 1000},
                      {"identify", sums[2] / 1000},
                      {"calibrate", calibrate_ms / 1000}};
  timings["frames_taken_from_an_earlier_run"] = resumed;
  timings["threads"] = defaultThreadCount();
  timings["wall_s"] = msSince(wall_start) / 1000;
  writeJsonFile(joinPath(options.out, "summary.json"), summary);
  writeReport(c, records, summary, timings, detection, identification, calibrations, calibration_frames);
  timings["wall_s"] = msSince(wall_start) / 1000;
  timings["process_cpu_s"] = static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
  writeJsonFile(joinPath(options.out, "timings.json"), timings);
  printSummary(c, count, summary, timings);  // --quiet silences progress, never the results
  if (solved == 0 && count > failed) {
    std::fprintf(stderr, "starcal: no solution: no frame was identified (%d frames; most common reason: %s)\n", count - failed,
                 mostCommonReason(not_identified).c_str());
    return static_cast<int>(ExitCode::kNoSolution);
  }
  return failed ? static_cast<int>(ExitCode::kBadInput) : 0;
}

}  // namespace starcal::cli
