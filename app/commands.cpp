// Each subcommand: its flags, mapped onto a library call, and what it prints.
#include "commands.hpp"

#include <cstdio>

#include "cli_common.hpp"
#include "run_command.hpp"
#include "starcal/cache_folder.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/experiment.hpp"
#include "starcal/files.hpp"
#include "starcal/inspect.hpp"
#include "starcal/jobs.hpp"
#include "starcal/json_io.hpp"
#include "starcal/real_frames.hpp"
#include "starcal/report.hpp"
#include "starcal/run_folder.hpp"

namespace starcal::cli {
namespace {

const std::string kDefaultSensor = assetPath("sensors/he2016.json");

CLI::Option* addMethod(CLI::App* app, std::string& method) {
  return app->add_option("--method", method, "Centroid method")->check(CLI::IsMember({"cog", "iwcog", "gauss"}))->capture_default_str();
}

int exitCodeOf(const BatchOutcome& batch) { return batch.failed() ? static_cast<int>(ExitCode::kBadInput) : 0; }

}  // namespace

struct RenderCommand {
  std::string sensor = kDefaultSensor, catalog = kAutomaticCatalog, pointing, out = "frames", format = "png";
  int frames = 1, random = 0;
  std::uint64_t seed = 1;
  bool no_hot_pixels = false, quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("render", "Render distorted star frames with their truth sidecars");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--pointing", pointing, "Fixed boresight RA,DEC,ROLL in degrees")->check(pointingValidator());
    app->add_option("--frames", frames, "Frames at the fixed pointing (independent noise)")->check(CLI::Range(1, 100000));
    app->add_option("--random", random, "Frames at uniform random attitudes")->check(CLI::Range(1, 100000));
    app->add_option("--seed", seed, "Random seed")->check(seedValidator())->capture_default_str();
    app->add_option("--out", out, "Output folder")->capture_default_str();
    app->add_option("--format", format, "Image format")->check(CLI::IsMember({"png", "tif", "fits"}))->capture_default_str();
    app->add_flag("--no-hot-pixels", no_hot_pixels, "Leave out the sensor's hot pixels");
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    if (pointing.empty() == (random == 0)) throw InputError("render: give exactly one of --pointing or --random");
    RenderJob job;
    job.attitudes = random > 0 ? randomAttitudes(random, seed) : std::vector<Attitude>(frames, parsePointing(pointing));
    job.seed = seed;
    job.out = out;
    job.extension = "." + format;
    job.options.hot_pixels = !no_hot_pixels;
    job.sensor_label = fileName(sensor);
    Progress progress("render", static_cast<int>(job.attitudes.size()), quiet);
    const Sensor rendered = loadSensor(sensor);
    const BatchOutcome batch =
        renderFrames(rendered, catalogFor(catalog, rendered.nominal, defaultPatternCacheDir()), job, batchHooks(progress));
    progress.finish();
    const int total = static_cast<int>(job.attitudes.size());
    if (const auto code = interruptedExit("render", total - batch.interrupted() - batch.failed(), total)) return *code;
    if (!quiet) std::printf("rendered %zu frames into %s\n", job.attitudes.size() - batch.failed(), out.c_str());
    return exitCodeOf(batch);
  }
};

struct DetectCommand {
  std::vector<std::string> images;
  std::string out = ".", method = "gauss";
  CameraFlags camera;
  double threshold = 5.0;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("detect", "Find star spots and their sub-pixel centroids in images");
    app->add_option("images", images, "Image files (PNG, TIFF, FITS, JPEG; 8/16-bit or float)")->required();
    app->add_option("--out", out, "Output folder for <image>.spots.json")->capture_default_str();
    camera.add(*app, "Sensor JSON (its detector section, if any, gives gain, saturation, PSF width; checks the image size)");
    addMethod(app, method);
    app->add_option("--threshold", threshold, "Detection threshold in noise sigmas")->check(CLI::Range(kLowestDetectionThresholdSigma, kHighestDetectionThresholdSigma))->capture_default_str();
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    // Detection needs no camera; one given checks the images' size, and a sensor's detector
    // section (rendered frames) gives its gain, saturation and PSF width.
    std::optional<Sensor> sensor;
    // A field range is no camera yet: spots are found as for a camera known by its geometry.
    if (camera.givesCamera() && !camera.searchesField()) {
      const FirstFrame first = firstFrameOf(images);
      sensor = camera.resolve(first.image.image.width, first.image.image.height, kDefaultSensor, first.path);
    }
    Progress progress("detect", static_cast<int>(images.size()), quiet);
    const BatchOutcome batch = detectImages(images, out, sensor, centroidMethodFromString(method), threshold, batchHooks(progress));
    progress.finish();
    const int total = static_cast<int>(images.size());
    if (const auto code = interruptedExit("detect", total - batch.interrupted() - batch.failed(), total)) return *code;
    if (!quiet) std::printf("detected spots in %zu of %zu images\n", images.size() - batch.failed(), images.size());
    return exitCodeOf(batch);
  }
};

struct IdentifyCommand {
  std::vector<std::string> spot_files;
  double focal_tolerance_percent = 100.0 * IdentifyJob{}.focal_tolerance;
  CameraFlags camera;
  std::string catalog = kAutomaticCatalog, out = ".";
  std::optional<double> epoch;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("identify", "Identify detected spots with catalog stars (lost in space)");
    app->add_option("spots", spot_files, "Spot files from 'starcal detect'")->required();
    camera.add(*app, "Sensor JSON (only its nominal camera is used; default he2016)");
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--out", out, "Output folder for <frame>.id.json")->capture_default_str();
    app->add_option("--focal-tolerance", focal_tolerance_percent, "How far (%) the nominal focal length may be off")
        ->check(CLI::Range(100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance))->capture_default_str();
    app->add_option("--epoch", epoch, kEpochHelp)->check(CLI::Range(1900.0, 2200.0));
    app->add_flag("--quiet", quiet, "No progress output");
  }

  // --fov-deg MIN:MAX: the field searched on the first spot files that read.
  Sensor searchedSensor() const {
    std::vector<SpotList> frames;
    std::vector<std::string> names;
    for (const auto& file : spot_files) {
      if (frames.size() >= static_cast<std::size_t>(kFieldSearchFrames)) break;
      frames.push_back(loadSpots(file));
      names.push_back(file);
    }
    return camera.resolveBySearch(frames, names, catalog);
  }

  int run() const {
    const SpotList first = loadSpots(spot_files.front());
    const Sensor sensor = camera.searchesField() ? searchedSensor()
                                                 : camera.resolve(first.width_px, first.height_px, kDefaultSensor, spot_files.front());
    Progress progress("identify", static_cast<int>(spot_files.size()), quiet);
    const IdentifiedFiles result = identifySpotFiles(spot_files, sensor, catalogFor(catalog, sensor.nominal, defaultPatternCacheDir()),
                                                     {out, focal_tolerance_percent / 100.0, defaultPatternCacheDir(), epoch}, batchHooks(progress));
    progress.finish();
    const int total = static_cast<int>(spot_files.size());
    if (const auto code = interruptedExit("identify", total - result.batch.interrupted() - result.batch.failed(), total)) {
      return *code;
    }
    if (!quiet) {
      for (const auto& [file, id] : result.solved_frames) std::printf("%s: %s\n", file.c_str(), describeSolvedFrame(id).c_str());
      for (const auto& [file, reason] : result.not_identified) std::printf("%s: not identified: %s\n", file.c_str(), reason.c_str());
      std::printf("identified %d of %zu frames\n", result.solved, spot_files.size());
    }
    return exitCodeOf(result.batch);
  }
};

struct CalibrateCommand {
  std::vector<std::string> id_files;
  CameraFlags camera;
  std::string catalog = kAutomaticCatalog, model = "joint", select = "all", out = "calibration.json", hold, free;
  double epsilon = CalibrationOptions{}.epsilon_mm, gamma = CalibrationOptions{}.gamma_deg;
  int distortion_terms = CalibrationOptions{}.distortion_terms;
  bool allow_mixed = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("calibrate", "Calibrate f, principal point (and distortion) from identified stars");
    app->add_option("ids", id_files, "Identification files from 'starcal identify', or folders of them")->required();
    camera.add(*app, "Sensor JSON (its nominal camera is the starting point; default: the camera the files were identified with)");
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--model", model, "paper: f, cx, cy (eqs. 1-6); joint: also q1 (q2, q3)")
        ->check(CLI::IsMember({"paper", "joint"}))->capture_default_str();
    app->add_option("--select", select, "Stars by incidence angle vs beta_max")
        ->check(CLI::IsMember({"case1", "case2", "case3", "all"}))->capture_default_str();
    app->add_option("--epsilon", epsilon, "Tolerated equivalent focal error for beta_max (mm)")->check(positiveNumberValidator("mm"))->capture_default_str();
    app->add_option("--gamma", gamma, "Case-2 band half-width (deg)")->check(positiveNumberValidator("deg"))->capture_default_str();
    app->add_option("--distortion-terms", distortion_terms, "Joint model: radial terms q1..qN")->check(CLI::Range(1, kMostDistortionTerms))->capture_default_str();
    app->add_option("--out", out, "Calibrated camera JSON; an OpenCV YAML is written beside it")->capture_default_str();
    app->add_flag("--allow-mixed", allow_mixed, "Calibrate identifications of different cameras or runs together");
    app->add_option("--hold", hold, "Parameters kept at their nominal values, comma-separated (cx, cy, q1, q2, q3)")
        ->check(parameterListValidator(/*focal_allowed=*/false));
    app->add_option("--free", free, "Parameters fitted whatever the data determine, comma-separated (cx, cy, q1, q2, q3)")
        ->check(parameterListValidator(/*focal_allowed=*/false));
  }

  int run() const {
    requireFileOut(out);
    const std::vector<std::string> files = identificationFiles(id_files);
    const Identification first = loadIdentification(files.front());
    const std::optional<Sensor> identified_with = sensorOfIdentification(first);
    const Sensor sensor = camera.givesCamera() || camera.searchesField() || !identified_with
                              ? camera.resolve(first.width_px, first.height_px, kDefaultSensor, files.front())
                              : *identified_with;
    CalibrateJob job;
    job.allow_mixed = allow_mixed;
    job.catalog_path = resolvedCatalogChoice(catalog, std::vector<Identification>{first});
    CalibrationOptions& options = job.options;
    options.model = calibrationModelFromString(model);
    options.selection = starSelectionFromString(select);
    options.epsilon_mm = epsilon;
    options.gamma_deg = gamma;
    options.distortion_terms = distortion_terms;
    options.held = parameterSetFromList(hold);
    options.kept_free = parameterSetFromList(free);
    if (options.held.bits & options.kept_free.bits) throw UsageError("--hold and --free name the same parameter");
    const CalibrationResult result = calibrateIdentificationFiles(files, sensor, catalogFor(job.catalog_path, sensor.nominal, defaultPatternCacheDir()), job);
    {
      // One writer at a time in the folder (the lock a run holds): a run writing there, or another
      // calibrate of the same --out, is refused, so the JSON and the YAML are of one calibration.
      // Taken after the reading, which refuses a folder some writer holds, this one included.
      const RunFolder writing(parentDirectory(out));
      writeJsonFile(out, toJson(result));
      writeOpenCvYaml(stripExtension(out) + ".yaml", result.camera);
    }
    const CameraModel& c = result.camera;
    std::printf("%s model, %s stars: %d frames, %d stars, %d pairs; %s; residual rms %.2f\" -> %.2f\"\n", model.c_str(),
                select.c_str(), result.frames, result.stars, result.pairs, describeInPixels(c).c_str(), result.rms_before_arcsec,
                result.rms_after_arcsec);
    if (!result.note.empty()) std::printf("note: %s\n", result.note.c_str());
    printQuality(assessCalibration(result), result.camera, "");
    return 0;
  }
};

struct EvalDetectCommand {
  std::string sensor = kDefaultSensor, catalog = kAutomaticCatalog, method = "gauss", out;
  int random = 200;
  std::uint64_t seed = 1;
  bool no_hot_pixels = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-detect", "Render frames in memory, detect, and compare with the truth");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--random", random, "Frames at uniform random attitudes")->check(CLI::Range(1, 100000))->capture_default_str();
    app->add_option("--seed", seed, "Random seed")->check(seedValidator())->capture_default_str();
    addMethod(app, method);
    app->add_option("--out", out, "Write the report as JSON to this file");
    app->add_flag("--no-hot-pixels", no_hot_pixels, "Render without hot pixels");
  }

  int run() const {
    requireFileOut(out);
    RenderOptions render;
    render.hot_pixels = !no_hot_pixels;
    const Sensor rendered = loadSensor(sensor);
    const DetectionCampaign campaign =
        evaluateDetectionCampaign(rendered, catalogFor(catalog, rendered.nominal, defaultPatternCacheDir()), random, seed,
                                  centroidMethodFromString(method), render);
    std::printf("%s", toText(campaign.evaluation).c_str());
    std::printf("detect time per frame (two frames at a time on 2 cores): median %.3f ms\n", campaign.detect_ms_median);
    if (!out.empty()) writeJsonFile(out, toJson(campaign));
    return 0;
  }
};

struct EvalIdentifyCommand {
  std::string sensor = kDefaultSensor, catalog = kAutomaticCatalog, out;
  int random = 1000, false_spots = 0;
  std::uint64_t seed = 1;
  double focal_error_percent = 0.0, drop_fraction = 0.0;
  bool mirror = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-identify", "Render, detect and identify frames in memory; compare with the truth");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--random", random, "Frames at uniform random attitudes")->check(CLI::Range(1, 100000))->capture_default_str();
    app->add_option("--seed", seed, "Random seed")->check(seedValidator())->capture_default_str();
    app->add_option("--focal-error", focal_error_percent, "Make the nominal focal length wrong by this many %")
        ->check(CLI::Range(-20.0, 20.0));
    app->add_option("--false-spots", false_spots, "Add this many false spots per frame")->check(CLI::Range(0, 1000));
    app->add_option("--drop-fraction", drop_fraction, "Remove this fraction of the spots per frame")->check(CLI::Range(0.0, 0.9));
    app->add_flag("--mirror", mirror, "Mirror every frame left-right (nothing should be solved)");
    app->add_option("--out", out, "Write the report as JSON to this file");
  }

  int run() const {
    requireFileOut(out);
    const Sensor rendered = loadSensor(sensor);
    const IdentificationCampaign campaign = evaluateIdentificationCampaign(
        rendered, catalogFor(catalog, rendered.nominal, defaultPatternCacheDir()), random, seed, focal_error_percent / 100.0,
        {drop_fraction, false_spots, mirror});
    std::printf("pattern database: %zu patterns, %.1f MB, built in %.0f ms\n", campaign.database_patterns,
                campaign.database_megabytes, campaign.database_build_ms);
    std::printf("%s", toText(campaign.evaluation).c_str());
    if (!out.empty()) writeJsonFile(out, toJson(campaign));
    return 0;
  }
};

struct ExperimentCommand {
  std::string name, sensor = kDefaultSensor, catalog = kAutomaticCatalog, out = "experiment-he2016";
  int frames = 100, seeds = 5;
  std::uint64_t seed = 1;
  std::optional<double> deep_magnitude;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("experiment", "Reproduce a paper's experiment end to end (he2016: Table 2)");
    app->add_option("name", name, "Experiment name")->check(CLI::IsMember({"he2016"}))->required();
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    app->add_option("--frames", frames, "Frames per run")->check(CLI::Range(2, 10000))->capture_default_str();
    app->add_option("--seeds", seeds, "Repetitions of Variant B with seeds seed, seed+1, ...")->check(CLI::Range(1, 100))->capture_default_str();
    app->add_option("--seed", seed, "First seed")->check(seedValidator())->capture_default_str();
    app->add_option("--deep-magnitude", deep_magnitude,
                    "Faintest star of the paper's computation with the deep catalog (default: the shallowest that "
                    "gives every case " + std::to_string(kStarsPerCaseWanted) + " stars at the paper's pointing)")
        ->check(CLI::Range(6.0, kDeepCatalogDepth));
    app->add_option("--out", out, "Output folder (table.md, table.json; paper.md, paper.json, bands.svg, bands-joint.svg, report.html)")
        ->capture_default_str();
  }

  int run() const {
    const Sensor sensor_model = loadSensor(sensor);
    createDirectories(out);
    const StarCatalog sky = catalogFor(catalog, sensor_model.nominal, defaultPatternCacheDir());
    const auto progress = [](const std::string& line) { std::fprintf(stderr, "experiment: %s\n", line.c_str()); };
    const auto rows = runHe2016Experiment(sensor_model, sky, frames, seeds, seed, progress);
    const std::string markdown = he2016TableMarkdown(rows, sensor_model);
    writeFileAtomically(joinPath(out, "table.md"), markdown);
    writeJsonFile(joinPath(out, "table.json"), toJson(rows));
    std::printf("%s", markdown.c_str());
    const PaperComputationOptions paper_options{frames, seeds, seed, deep_magnitude};
    const auto paper = runHe2016PaperComputation(sensor_model, sky, catalogFor(kDeepCatalog, sensor_model.nominal, defaultPatternCacheDir()),
                                                 paper_options, progress);
    const std::string paper_markdown = he2016PaperMarkdown(paper, sensor_model);
    const std::string curve = he2016BandCurveSvg(paper), joint_curve = he2016JointBandCurveSvg(paper);
    writeFileAtomically(joinPath(out, "paper.md"), paper_markdown);
    writeJsonFile(joinPath(out, "paper.json"), toJson(paper));
    writeFileAtomically(joinPath(out, "bands.svg"), curve);
    writeFileAtomically(joinPath(out, "bands-joint.svg"), joint_curve);
    writeFileAtomically(joinPath(out, "report.html"), he2016ExperimentHtml(paper_markdown, curve + joint_curve));
    std::printf("\n%s", paper_markdown.c_str());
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
  std::string dir, catalog = kAutomaticCatalog, cache_dir = defaultPatternCacheDir(), out, sidecars, field_range;
  double focal_error_percent = RealEvalOptions{}.focal_error_percent;
  double focal_tolerance_percent = 100.0 * RealEvalOptions{}.focal_tolerance;
  std::vector<std::string> groups;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-real", "Detect, identify and calibrate real frames; compare with <stem>.reference.json beside each");
    app->add_option("dir", dir, "Folder of images with <stem>.reference.json solves beside them")->required();
    app->add_option("--catalog", catalog, kCatalogHelp)->capture_default_str();
    auto* error = app->add_option("--focal-error", focal_error_percent, "Focal-length guess: the reference's, wrong by this many %")
                      ->check(CLI::Range(-50.0, 50.0))
                      ->capture_default_str();
    app->add_option("--fov-deg", field_range, "No focal guess: search each frame's field of view in MIN:MAX (deg across the width)")
        ->check(fieldRangeValidator())
        ->excludes(error);
    app->add_option("--focal-tolerance", focal_tolerance_percent, "How far (%) starcal is told the guess may be off")
        ->check(CLI::Range(100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance))->capture_default_str();
    app->add_option("--group", groups, "Image stems of one camera to calibrate together, comma-separated (repeatable)");
    app->add_option("--cache-dir", cache_dir, "Pattern-database cache folder ('' for none)")->capture_default_str();
    app->add_option("--out", out, "Write the evaluation as JSON to this file");
    app->add_option("--sidecars", sidecars, "Write each frame's <stem>.spots.json and <stem>.id.json into this folder");
  }

  int run() const {
    requireFileOut(out);
    RealEvalOptions options;
    options.sidecar_dir = sidecars;
    options.focal_error_percent = focal_error_percent;
    options.focal_tolerance = focal_tolerance_percent / 100.0;
    options.cache_dir = cache_dir;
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
    if (cache_dir.empty()) throw InputError("no cache folder: set STARCAL_CACHE_DIR or HOME, or give --cache-dir");
    if (action == "clear") {
      std::printf("removed %d files from %s\n", clearCache(cache_dir), cache_dir.c_str());
      return 0;
    }
    std::uint64_t total = 0;
    for (const auto& entry : cacheEntries(cache_dir)) {
      std::printf("%8.1f MB  %6.1f days old  %s\n", entry.bytes / 1e6, entry.age_days, entry.path.c_str());
      total += entry.bytes;
    }
    std::printf("%.1f MB in %s (limit %.0f MB: the oldest files go beyond it; STARCAL_CACHE_LIMIT_MB sets it)\n", total / 1e6,
                cache_dir.c_str(), cacheLimitBytes() / 1e6);
    return 0;
  }
};

struct Commands {
  CacheCommand cache;
  RenderCommand render;
  DetectCommand detect;
  EvalDetectCommand eval_detect;
  IdentifyCommand identify;
  EvalIdentifyCommand eval_identify;
  CalibrateCommand calibrate;
  ExperimentCommand experiment;
  RunCommand run;
  MergeCommand merge;
  InspectCommand inspect;
  EvalRealCommand eval_real;
};

std::shared_ptr<Commands> registerCommands(CLI::App& app) {
  auto commands = std::make_shared<Commands>();
  // In the order a user needs them (`starcal --help` lists them so): the whole job, its stages,
  // campaigns, rendering and the paper, then the evaluations.
  commands->run.add(app);
  commands->detect.add(app);
  commands->identify.add(app);
  commands->calibrate.add(app);
  commands->inspect.add(app);
  commands->merge.add(app);
  commands->render.add(app);
  commands->experiment.add(app);
  commands->eval_detect.add(app);
  commands->eval_identify.add(app);
  commands->eval_real.add(app);
  commands->cache.add(app);
  return commands;
}

namespace {

int runParsed(Commands& commands) {
  if (commands.render.app->parsed()) return commands.render.run();
  if (commands.detect.app->parsed()) return commands.detect.run();
  if (commands.eval_detect.app->parsed()) return commands.eval_detect.run();
  if (commands.identify.app->parsed()) return commands.identify.run();
  if (commands.eval_identify.app->parsed()) return commands.eval_identify.run();
  if (commands.calibrate.app->parsed()) return commands.calibrate.run();
  if (commands.experiment.app->parsed()) return commands.experiment.run();
  if (commands.run.app->parsed()) return commands.run.run();
  if (commands.merge.app->parsed()) return commands.merge.run();
  if (commands.inspect.app->parsed()) return commands.inspect.run();
  if (commands.eval_real.app->parsed()) return commands.eval_real.run();
  if (commands.cache.app->parsed()) return commands.cache.run();
  throw InputError("no subcommand given");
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
