// Each subcommand: its flags, mapped onto a library call, and what it prints.
#include "commands.hpp"

#include <cstdio>
#include <iterator>

#include "cli_common.hpp"
#include "run_command.hpp"
#include "starcal/cache_folder.hpp"
#include "starcal/console.hpp"
#include "starcal/requests.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/experiment.hpp"
#include "starcal/field_search.hpp"
#include "starcal/files.hpp"
#include "starcal/inspect.hpp"
#include "starcal/jobs.hpp"
#include "starcal/json_io.hpp"
#include "starcal/real_frames.hpp"
#include "starcal/report.hpp"
#include "starcal/run_folder.hpp"

namespace starcal::cli {
namespace {

int exitCodeOf(const BatchOutcome& batch) { return batch.failed() ? static_cast<int>(ExitCode::kBadInput) : 0; }

// After a batch: exit 130 when it was interrupted, else nothing.
std::optional<int> interruptedBatch(const char* command, const BatchOutcome& batch, int total) {
  return interruptedExit(command, total - batch.interrupted() - batch.failed(), total);
}

}  // namespace

struct RenderCommand {
  RenderRequest request;
  SkyFlags sky;
  RenderedFlags rendered;
  std::string pointing;
  bool no_hot_pixels = false, quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("render", "Render distorted star frames with their truth sidecars");
    app->add_option("--sensor", request.sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", request.catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--pointing", pointing, "Fixed boresight RA,DEC,ROLL in degrees")->check(pointingValidator());
    app->add_option("--frames", request.frames, "Frames at the fixed pointing (independent noise)")->check(CLI::Range(1, kMostFramesPerCommand));
    app->add_option("--random", request.random, "Frames at uniform random attitudes")->check(CLI::Range(1, kMostFramesPerCommand));
    app->add_option("--seed", request.seed, "Random seed")->check(seedValidator())->capture_default_str();
    app->add_option("--out", request.out, "Output folder")->capture_default_str();
    app->add_option("--format", request.format, "Image format")->check(CLI::IsMember(std::vector<std::string>(std::begin(kRenderFormats), std::end(kRenderFormats))))->capture_default_str();
    app->add_flag("--no-hot-pixels", no_hot_pixels, "Leave out the sensor's hot pixels");
    sky.add(*app, request.sky, true);
    rendered.add(*app, request.conditions, true);
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() {
    if (!pointing.empty()) request.pointing = pointingFromText(pointing, "--pointing");
    sky.apply(request.sky);
    rendered.apply(request.conditions);
    request.hot_pixels = !no_hot_pixels;
    request.validate();
    const int total = framesRequested(request);
    ProgressLine progress("render", total, quiet);
    const BatchOutcome batch = renderRequested(request, batchHooks(progress));
    progress.finish();
    if (const auto code = interruptedBatch("render", batch, total)) return *code;
    if (!quiet) std::printf("rendered %d frames into %s\n", total - batch.failed(), request.out.c_str());
    return exitCodeOf(batch);
  }
};

struct DetectCommand {
  DetectRequest request;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("detect", "Find star spots and their sub-pixel centroids in images");
    app->add_option("images", request.images, "Image files (PNG, TIFF, FITS, JPEG; 8/16-bit or float)")->required();
    app->add_option("--out", request.out, "Output folder for <image>.spots.json")->capture_default_str();
    addCameraOptions(*app, request.camera, "Sensor JSON (its detector section, if any, gives gain, saturation, PSF width; checks the image size)");
    addMethodOption(*app, request.method);
    app->add_option("--threshold", request.threshold_sigma, "Detection threshold in noise sigmas")
        ->check(CLI::Range(kLowestDetectionThresholdSigma, kHighestDetectionThresholdSigma))->capture_default_str();
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    const int total = static_cast<int>(request.images.size());
    ProgressLine progress("detect", total, quiet);
    const BatchOutcome batch = detectRequested(request, batchHooks(progress));
    progress.finish();
    if (const auto code = interruptedBatch("detect", batch, total)) return *code;
    if (!quiet) std::printf("detected spots in %d of %d images\n", total - batch.failed(), total);
    return exitCodeOf(batch);
  }
};

struct IdentifyCommand {
  IdentifyRequest request;
  SkyFlags sky;
  std::string hint;
  double hint_deg = kSequenceHintDeg;
  double focal_tolerance_percent = 100.0 * request.focal_tolerance;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("identify", "Identify detected spots with catalog stars (lost in space)");
    app->add_option("spots", request.spot_files, "Spot files from 'starcal detect'")->required();
    addCameraOptions(*app, request.camera, "Sensor JSON (only its nominal camera is used; default he2016)");
    app->add_option("--catalog", request.catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--out", request.out, "Output folder for <frame>.id.json")->capture_default_str();
    app->add_option("--focal-tolerance", focal_tolerance_percent, "How far (%) the nominal focal length may be off")
        ->check(CLI::Range(100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance))->capture_default_str();
    app->add_option("--epoch", request.epoch_year, kEpochHelp)->check(CLI::Range(kEarliestEpochYear, kLatestEpochYear));
    sky.add(*app, request.sky, false);
    auto* hinted = app->add_option("--attitude-hint", hint, "Tracking: where the frames look, RA,DEC,ROLL (deg); lost in space when it is stale")
                       ->check(pointingValidator());
    app->add_option("--hint-deg", hint_deg, "How far off the hint may be (deg)")->needs(hinted)->capture_default_str();
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() {
    request.focal_tolerance = focal_tolerance_percent / 100.0;
    sky.apply(request.sky);
    if (!hint.empty()) request.hint = AttitudeHint{pointingFromText(hint, "--attitude-hint"), hint_deg};
    request.validate();
    const SearchedField camera = cameraOfSpotFiles(request.camera, request.spot_files, request.catalog);
    if (camera.range) std::fprintf(stderr, "starcal: %s\n", describeSearch(camera).c_str());
    const int total = static_cast<int>(request.spot_files.size());
    ProgressLine progress("identify", total, quiet);
    const IdentifiedFiles result = identifyRequested(request, camera.sensor, batchHooks(progress));
    progress.finish();
    if (const auto code = interruptedBatch("identify", result.batch, total)) return *code;
    if (!quiet) {
      for (const auto& [file, id] : result.solved_frames) std::printf("%s: %s\n", file.c_str(), describeSolvedFrame(id).c_str());
      for (const auto& [file, reason] : result.not_identified) std::printf("%s: not identified: %s\n", file.c_str(), reason.c_str());
      std::printf("identified %d of %d frames\n", result.solved, total);
    }
    return exitCodeOf(result.batch);
  }
};

struct CalibrateCommand {
  CalibrateRequest request;
  std::string model = toString(request.options.model), select = toString(request.options.selection), hold, free;
  std::string sky_model = toString(request.options.sky_model);
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    CalibrationOptions& options = request.options;
    app = parent.add_subcommand("calibrate", "Calibrate f, principal point (and distortion) from identified stars");
    app->add_option("ids", request.id_files, "Identification files from 'starcal identify', or folders of them")->required();
    addCameraOptions(*app, request.camera, "Sensor JSON (its nominal camera is the starting point; default: the camera the files were identified with)");
    app->add_option("--catalog", request.catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--model", model, "paper: f, cx, cy (eqs. 1-6); joint: also distortion, in the camera's model; radial: q1 (q2, q3); brown_conrady: k1, p1, p2; fisheye: k1 on theta (a fisheye camera)")
        ->check(CLI::IsMember(std::vector<std::string>(std::begin(kCalibrationModelNames), std::end(kCalibrationModelNames))))->capture_default_str();
    app->add_option("--select", select, "Stars by incidence angle vs beta_max")
        ->check(CLI::IsMember({"case1", "case2", "case3", "all"}))->capture_default_str();
    app->add_option("--epsilon", options.epsilon_mm, "Tolerated equivalent focal error for beta_max (mm)")->check(positiveNumberValidator("--epsilon", "mm"))->capture_default_str();
    app->add_option("--gamma", options.gamma_deg, "Case-2 band half-width (deg)")->check(positiveNumberValidator("--gamma", "deg"))->capture_default_str();
    app->add_option("--distortion-terms", options.distortion_terms, "Joint model: radial terms q1..qN")->check(CLI::Range(1, kMostDistortionTerms))->capture_default_str();
    app->add_option("--out", request.out, "Calibrated camera JSON; an OpenCV YAML is written beside it")->capture_default_str();
    app->add_flag("--allow-mixed", request.allow_mixed, "Calibrate identifications of different cameras or runs together");
    app->add_option("--hold", hold, "Parameters kept at their nominal values, comma-separated (cx, cy, q1..q3; k1..k6, p1, p2, s1..s4)")
        ->check(adjustableParametersValidator());
    app->add_option("--free", free, "Parameters fitted whatever the data determine, comma-separated (as --hold)")
        ->check(adjustableParametersValidator());
    addSkyModelOption(*app, sky_model);
  }

  int run() {
    CalibrationOptions& options = request.options;
    chooseModelByName(options, model);
    options.sky_model = skyModelFromString(sky_model);
    options.selection = starSelectionFromString(select);
    options.held = parameterSetFromNames(splitCommaList(hold));
    options.kept_free = parameterSetFromNames(splitCommaList(free));
    std::printf("%s", calibrationText(calibrateRequested(request)).c_str());
    return 0;
  }
};

struct EvalDetectCommand {
  EvalDetectRequest request;
  RenderedFlags rendered;
  bool no_hot_pixels = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-detect", "Render frames in memory, detect, and compare with the truth");
    app->add_option("--sensor", request.sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", request.catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--random", request.frames, "Frames at uniform random attitudes")->check(CLI::Range(1, kMostFramesPerCommand))->capture_default_str();
    app->add_option("--seed", request.seed, "Random seed")->check(seedValidator())->capture_default_str();
    addMethodOption(*app, request.method);
    app->add_option("--out", request.out, "Write the report as JSON to this file");
    app->add_flag("--no-hot-pixels", no_hot_pixels, "Render without hot pixels");
    rendered.add(*app, request.conditions, false);
  }

  int run() {
    request.hot_pixels = !no_hot_pixels;
    rendered.apply(request.conditions);
    const DetectionCampaign campaign = evalDetectRequested(request);
    std::printf("%s", toText(campaign.evaluation).c_str());
    std::printf("detect time per frame (two frames at a time on 2 cores): median %.3f ms\n", campaign.detect_ms_median);
    if (!request.out.empty()) writeJsonFile(request.out, toJson(campaign));
    return 0;
  }
};

struct EvalIdentifyCommand {
  EvalIdentifyRequest request;
  RenderedFlags rendered;
  std::string field_range;
  double focal_error_percent = 100.0 * request.focal_error;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    SpotPerturbation& perturbation = request.perturbation;
    app = parent.add_subcommand("eval-identify", "Render, detect and identify frames in memory; compare with the truth");
    app->add_option("--sensor", request.sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", request.catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--random", request.frames, "Frames at uniform random attitudes")->check(CLI::Range(1, kMostFramesPerCommand))->capture_default_str();
    app->add_option("--seed", request.seed, "Random seed")->check(seedValidator())->capture_default_str();
    app->add_option("--focal-error", focal_error_percent, "Make the nominal focal length wrong by this many %")
        ->check(CLI::Range(-100.0 * kLargestSimulatedFocalError, 100.0 * kLargestSimulatedFocalError));
    app->add_option("--false-spots", perturbation.false_spots, "Add this many false spots per frame")->check(CLI::Range(0, kMostFalseSpots));
    app->add_option("--drop-fraction", perturbation.drop_fraction, "Remove this fraction of the spots per frame")->check(CLI::Range(0.0, kLargestDropFraction));
    app->add_flag("--mirror", perturbation.mirror, "Mirror every frame left-right (each is identified as a mirror image, parity -1)");
    rendered.add(*app, request.conditions, true);
    app->add_option("--sequence-frames", request.sequence_frames, "--interval-ms: frames of each sequence, each from a random attitude")
        ->check(CLI::Range(1, kMostSequenceFrames))->capture_default_str();
    auto* track = app->add_flag("--track", request.track, "Identify each frame of a sequence near the solution before it "
                                                          "(tracking), lost in space when that fails");
    app->add_option("--hint-deg", request.hint_deg, "--track: how far a frame may be from the hint (deg)")->needs(track)->capture_default_str();
    app->add_option("--fov-deg", field_range, "No camera given: identify each frame by searching its field in MIN:MAX (deg across the width)")
        ->check(fieldRangeValidator());
    app->add_option("--out", request.out, "Write the report as JSON to this file");
  }

  int run() {
    request.focal_error = focal_error_percent / 100.0;
    if (!field_range.empty()) request.field_range = fieldRangeFromString(field_range);
    rendered.apply(request.conditions);
    const IdentificationCampaign campaign = evalIdentifyRequested(request);
    std::printf("pattern database: %zu patterns, %.1f MB, built in %.0f ms\n", campaign.database_patterns,
                campaign.database_megabytes, campaign.database_build_ms);
    std::printf("%s", conditionsText(campaign).c_str());
    std::printf("%s", toText(campaign.evaluation).c_str());
    if (!request.out.empty()) writeJsonFile(request.out, toJson(campaign));
    return 0;
  }
};

struct ExperimentCommand {
  ExperimentRequest request;
  SkyFlags sky;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("experiment", "Reproduce a paper's experiment end to end (he2016: Table 2; decentering: the same camera with a decentred lens; "
                                "ground: the same camera through the atmosphere, corrected and not)");
    app->add_option("name", request.name, "Experiment name")->check(CLI::IsMember(std::vector<std::string>(std::begin(kExperiments), std::end(kExperiments))))->required();
    app->add_option("--sensor", request.sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", request.catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--frames", request.frames, "Frames per run")->check(CLI::Range(2, kMostExperimentFrames))->capture_default_str();
    app->add_option("--seeds", request.seeds, "Repetitions of Variant B with seeds seed, seed+1, ...")->check(CLI::Range(1, kMostExperimentSeeds))->capture_default_str();
    app->add_option("--seed", request.seed, "First seed")->check(seedValidator())->capture_default_str();
    app->add_option("--deep-magnitude", request.deep_magnitude,
                    "Faintest star of the paper's computation with the deep catalog (default: the shallowest that "
                    "gives every case " + std::to_string(kStarsPerCaseWanted) + " stars at the paper's pointing)")
        ->check(CLI::Range(kShallowestDeepMagnitude, kDeepCatalogDepth));
    app->add_option("--out", request.out, "Output folder, default experiment-NAME (table.md, table.json; he2016 also paper.md, paper.json, bands.svg, bands-joint.svg, report.html)");
    sky.add(*app, request.sky, false);
  }

  int run() {
    sky.apply(request.sky);
    const auto progress = [](const std::string& line) { std::fprintf(stderr, "experiment: %s\n", line.c_str()); };
    std::printf("%s", runExperimentRequested(request, progress).c_str());
    return 0;
  }
};

struct InspectCommand {
  InspectRequest request;
  std::string out;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    request.catalog = kAutomaticCatalog;
    app = parent.add_subcommand("inspect", "Display view of a frame with spots, identified stars and truth drawn on it");
    app->add_option("frame", request.frame, "Image file (any format OpenImageIO reads)")->required();
    app->add_option("--spots", request.spots, "Spot file (default: <frame>.spots.json beside the frame, if present)");
    app->add_option("--id", request.id, "Identification file (default: <frame>.id.json beside the frame, if present)");
    app->add_option("--truth", request.truth, "Truth sidecar (default: <frame>.truth.json beside the frame, if present)");
    app->add_option("--catalog", request.catalog, "Star catalog for the identified stars' names (auto: the one the identification names; bsc, deep or a CSV file)")->capture_default_str();
    app->add_flag("--distortion-arrows", request.distortion_arrows, "Draw the true (or identified) distortion as arrows, x10");
    app->add_option("--scale", request.scale, "Output scale")->check(CLI::Range(0.1, 4.0))->capture_default_str();
    app->add_option("--out", out, "Output PNG")->required();
  }

  int run() const {
    const Inspection inspection = inspectFrame(request);
    if (!inspection.has_overlay) {
      std::fprintf(stderr, "starcal: note: no .spots.json, .id.json or .truth.json beside %s; the view shows the image only "
                   "(give --spots, --id or --truth)\n", request.frame.c_str());
    }
    writeInspection(out, inspection.view);
    std::printf("wrote %s: %s\n", out.c_str(), inspection.legend.c_str());
    return 0;
  }
};

struct EvalRealCommand {
  std::string dir, catalog = kAutomaticCatalog, out, field_range;
  RealEvalOptions options;
  double focal_tolerance_percent = 100.0 * options.focal_tolerance;
  std::vector<std::string> groups;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    options.cache_dir = defaultPatternCacheDir();
    app = parent.add_subcommand("eval-real", "Detect, identify and calibrate real frames; compare with <stem>.reference.json beside each");
    app->add_option("dir", dir, "Folder of images with <stem>.reference.json solves beside them")->required();
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    auto* error = app->add_option("--focal-error", options.focal_error_percent, "Focal-length guess: the reference's, wrong by this many %")
                      ->check(CLI::Range(-50.0, 50.0))
                      ->capture_default_str();
    app->add_option("--fov-deg", field_range, "No focal guess: search each frame's field of view in MIN:MAX (deg across the width)")
        ->check(fieldRangeValidator())
        ->excludes(error);
    app->add_option("--focal-tolerance", focal_tolerance_percent, "How far (%) starcal is told the guess may be off")
        ->check(CLI::Range(100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance))->capture_default_str();
    app->add_option("--group", groups, "Image stems of one camera to calibrate together, comma-separated (repeatable)");
    app->add_option("--cache-dir", options.cache_dir, "Pattern-database cache folder ('' for none)")->capture_default_str();
    app->add_option("--out", out, "Write the evaluation as JSON to this file");
    app->add_option("--sidecars", options.sidecar_dir, "Write each frame's <stem>.spots.json and <stem>.id.json into this folder");
  }

  int run() {
    requireFileOut(out);
    options.focal_tolerance = focal_tolerance_percent / 100.0;
    if (!field_range.empty()) options.field_range = fieldRangeFromString(field_range);
    for (const auto& group : groups) options.groups.push_back(splitCommaList(group));
    const RealEvaluation evaluation = evaluateRealFrames(dir, catalog, options);
    std::printf("%s", evaluation.text().c_str());
    if (!out.empty()) writeJsonFile(out, evaluation.toJson());
    return 0;
  }
};

// starcal cache list|clear: what the cache folder holds of starcal's, and emptying it.
struct CacheCommand {
  std::string action, cache_dir = defaultPatternCacheDir();
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("cache", "List or clear the cached pattern databases and deep catalog");
    app->add_option("action", action, "list or clear")->required()->check(CLI::IsMember({"list", "clear"}));
    app->add_option("--cache-dir", cache_dir, "The cache folder")->capture_default_str();
  }

  int run() const {
    requireCacheFolder(cache_dir);
    if (action == "clear") {
      std::printf("removed %d files from %s\n", clearCache(cache_dir), cache_dir.c_str());
      return 0;
    }
    std::printf("%s", cacheReport(cache_dir).c_str());
    return 0;
  }
};

// Every subcommand, in the order a user needs them (`starcal --help` lists them so): the whole
// job, its stages, campaigns, rendering and the paper, then the evaluations.
struct Commands {
  RunCommand run;
  DetectCommand detect;
  IdentifyCommand identify;
  CalibrateCommand calibrate;
  InspectCommand inspect;
  MergeCommand merge;
  RenderCommand render;
  ExperimentCommand experiment;
  EvalDetectCommand eval_detect;
  EvalIdentifyCommand eval_identify;
  EvalRealCommand eval_real;
  CacheCommand cache;

  template <typename Visit>
  void forEach(Visit visit) {
    visit(run), visit(detect), visit(identify), visit(calibrate), visit(inspect), visit(merge), visit(render);
    visit(experiment), visit(eval_detect), visit(eval_identify), visit(eval_real), visit(cache);
  }
};

std::shared_ptr<Commands> registerCommands(CLI::App& app) {
  auto commands = std::make_shared<Commands>();
  commands->forEach([&app](auto& command) { command.add(app); });
  return commands;
}

namespace {

int runParsed(Commands& commands) {
  std::optional<int> code;
  commands.forEach([&code](auto& command) {
    if (!code && command.app->parsed()) code = command.run();
  });
  if (!code) throw InputError("no subcommand given");
  return *code;
}

// What a user does about an output the system refused: the remedy, then the same line again. A
// run keeps the frames it wrote, so with --resume (never --force, which would remove them) it
// does only the rest.
std::string whatToDoAbout(const OutputError& error, const Commands& commands) {
  std::string again = "rerun the same line";
  if (commands.run.app->parsed()) again += commands.run.options.force ? " with --resume in place of --force" : " with --resume";
  return error.remedy() + " and " + again;
}

}  // namespace

int runSelected(const CLI::App& /*app*/, Commands& commands) {
  try {
    return runParsed(commands);
  } catch (const OutputError& error) {
    // One line, however many frames were in hand: the file refused, why, and what to do.
    std::fprintf(stderr, "starcal: error: %s: %s\n", error.what(), whatToDoAbout(error, commands).c_str());
    return static_cast<int>(ExitCode::kOutputFailed);
  }
}

}  // namespace starcal::cli
