#include "commands.hpp"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <chrono>
#include <cstdio>
#include <optional>
#include <random>
#include <tuple>

#include "cli_common.hpp"
#include "experiment.hpp"
#include "inspect.hpp"
#include "run_pipeline.hpp"
#include "pipeline.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/real_frames.hpp"
#include "starcal/wcs.hpp"

namespace starcal::cli {

struct RenderCommand {
  std::string sensor = assetPath("sensors/he2016.json");
  std::string catalog = defaultCatalogPath();
  std::string pointing;
  int frames = 1;
  int random = 0;
  std::uint64_t seed = 1;
  std::string out = "frames";
  std::string format = "png";
  bool no_hot_pixels = false;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("render", "Render distorted star frames with their truth sidecars");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--pointing", pointing, "Fixed boresight RA,DEC,ROLL in degrees")->check(pointingValidator());
    app->add_option("--frames", frames, "Frames at the fixed pointing (independent noise)")
        ->check(CLI::Range(1, 100000));
    app->add_option("--random", random, "Frames at uniform random attitudes")->check(CLI::Range(1, 100000));
    app->add_option("--seed", seed, "Random seed")->check(seedValidator())->capture_default_str();
    app->add_option("--out", out, "Output folder")->capture_default_str();
    app->add_option("--format", format, "Image format")->check(CLI::IsMember({"png", "tif", "fits"}))->capture_default_str();
    app->add_flag("--no-hot-pixels", no_hot_pixels, "Leave out the sensor's hot pixels");
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    if (pointing.empty() == (random == 0)) throw InputError("render: give exactly one of --pointing or --random");
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    RenderJob job;
    job.base_seed = seed;
    job.out_dir = out;
    job.extension = "." + format;
    job.options.hot_pixels = !no_hot_pixels;
    job.quiet = quiet;
    if (random > 0) {
      std::mt19937_64 rng(seed);
      for (int i = 0; i < random; ++i) job.attitudes.push_back(randomAttitude(rng));
    } else {
      job.attitudes.assign(frames, parsePointing(pointing));
    }
    const auto files = renderToDirectory(sensor_model, sensor, stars, job);
    if (!quiet) std::printf("rendered %zu frames into %s\n", files.size(), out.c_str());
    return 0;
  }
};

struct DetectCommand {
  std::vector<std::string> images;
  std::string out = ".";
  std::string sensor;
  std::string method = "gauss";
  double threshold = 5.0;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("detect", "Find star spots and their sub-pixel centroids in images");
    app->add_option("images", images, "Image files (PNG, TIFF, FITS, JPEG; 8/16-bit or float)")->required();
    app->add_option("--out", out, "Output folder for <image>.spots.json")->capture_default_str();
    app->add_option("--sensor", sensor, "Sensor JSON (gain, saturation, PSF width; checks the image size)");
    app->add_option("--method", method, "Centroid method")->check(CLI::IsMember({"cog", "iwcog", "gauss"}))->capture_default_str();
    app->add_option("--threshold", threshold, "Detection threshold in noise sigmas")->check(CLI::Range(2.0, 100.0))->capture_default_str();
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    ensureDirectory(out);
    std::optional<Sensor> sensor_model;
    if (!sensor.empty()) sensor_model = loadSensor(sensor);
    DetectOptions base;
    base.method = centroidMethodFromString(method);
    if (sensor_model) base = detectOptionsFor(*sensor_model, base.method);
    base.threshold_sigma = threshold;
    Progress progress("detect", static_cast<int>(images.size()), quiet);
    std::atomic<int> failures{0};
    parallelFor(static_cast<int>(images.size()), defaultThreadCount(), [&](int i) {
      try {
        DetectOptions options = base;
        const LoadedImage image = loadFrameFor(images[i], sensor_model ? &*sensor_model : nullptr, &options.saturation_adu);
        SpotList spots = detectSpots(image, options);
        spots.image = images[i];
        writeJsonFile(sidecarPath(out, images[i], ".spots.json"), toJson(spots));
      } catch (const InputError& error) {
        std::fprintf(stderr, "starcal: error: %s (frame skipped)\n", error.what());
        ++failures;
      }
      progress.step();
    });
    progress.finish();
    if (!quiet) std::printf("detected spots in %zu of %zu images\n", images.size() - failures, images.size());
    return failures ? static_cast<int>(ExitCode::kBadInput) : 0;
  }
};

struct EvalDetectCommand {
  std::string sensor = assetPath("sensors/he2016.json");
  std::string catalog = defaultCatalogPath();
  int random = 200;
  std::uint64_t seed = 1;
  std::string method = "gauss";
  std::string out;
  bool no_hot_pixels = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-detect", "Render frames in memory, detect, and compare with the truth");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--random", random, "Frames at uniform random attitudes")->check(CLI::Range(1, 100000))->capture_default_str();
    app->add_option("--seed", seed, "Random seed")->check(seedValidator())->capture_default_str();
    app->add_option("--method", method, "Centroid method")->check(CLI::IsMember({"cog", "iwcog", "gauss"}))->capture_default_str();
    app->add_option("--out", out, "Write the report as JSON to this file");
    app->add_flag("--no-hot-pixels", no_hot_pixels, "Render without hot pixels");
  }

  int run() const {
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    const DetectOptions options = detectOptionsFor(sensor_model, centroidMethodFromString(method));
    std::mt19937_64 rng(seed);
    std::vector<Attitude> attitudes;
    for (int i = 0; i < random; ++i) attitudes.push_back(randomAttitude(rng));
    std::vector<FrameDetection> frames(random);
    std::vector<double> detect_ms(random);
    RenderOptions render_options;
    render_options.hot_pixels = !no_hot_pixels;
    parallelFor(random, defaultThreadCount(), [&](int i) {
      RenderedFrame frame = renderFrame(sensor_model, stars, attitudes[i], frameSeed(seed, i), render_options);
      const Image16 image = countsFromFrame(frame);
      const auto start = std::chrono::steady_clock::now();
      frames[i].spots = detectSpots(image, options);
      detect_ms[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      frames[i].truth = std::move(frame.truth);
    });
    DetectionEvaluation evaluation = evaluateDetection(frames);
    std::sort(detect_ms.begin(), detect_ms.end());
    evaluation.report["method"] = method;
    evaluation.report["seed"] = seed;
    evaluation.report["detect_ms_median"] = detect_ms[detect_ms.size() / 2];
    std::printf("%s", evaluation.text.c_str());
    std::printf("detect time per frame (two frames at a time on 2 cores): median %.3f ms\n", detect_ms[detect_ms.size() / 2]);
    if (!out.empty()) writeJsonFile(out, evaluation.report);
    return 0;
  }
};

struct IdentifyCommand {
  std::vector<std::string> spot_files;
  double focal_tolerance_percent = 15.0;
  CameraFlags camera;
  std::string catalog = defaultCatalogPath();
  std::string out = ".";
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("identify", "Identify detected spots with catalog stars (lost in space)");
    app->add_option("spots", spot_files, "Spot files from 'starcal detect'")->required();
    camera.add(*app, "Sensor JSON (only its nominal camera is used; default he2016)");
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--out", out, "Output folder for <frame>.id.json")->capture_default_str();
    app->add_option("--focal-tolerance", focal_tolerance_percent, "How far (%) the nominal focal length may be off")
        ->check(CLI::Range(1.0, 40.0))->capture_default_str();
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    ensureDirectory(out);
    const SpotList first = loadSpots(spot_files.front());
    const Sensor sensor_model = camera.resolve(first.width_px, first.height_px, assetPath("sensors/he2016.json"), spot_files.front());
    const StarCatalog stars = StarCatalog::load(catalog);
    const double tolerance = focal_tolerance_percent / 100.0;
    const FieldDatabases databases(stars, sensor_model.nominal, tolerance, defaultCacheDir());
    const IdentifyOptions options = identifyOptionsFor(sensor_model.nominal, tolerance);
    Progress progress("identify", static_cast<int>(spot_files.size()), quiet);
    std::atomic<int> solved{0}, failures{0};
    parallelFor(static_cast<int>(spot_files.size()), defaultThreadCount(), [&](int i) {
      try {
        const SpotList spots = loadSpots(spot_files[i]);
        checkSpotsBelongToSensor(spots, sensor_model, spot_files[i]);
        Identification id = identifyStars(spots, sensor_model.nominal, stars, databases, options);
        id.spots_file = spot_files[i];
        solved += id.solved;
        std::string name = fileName(spot_files[i]);
        const std::string suffix = ".spots.json";
        if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
          name.resize(name.size() - suffix.size());
        } else {
          name = fileName(stripExtension(spot_files[i]));
        }
        // The WCS first: a present .id.json then means the frame's outputs are complete.
        if (id.solved) writeWcsFile(joinPath(out, name + ".wcs"), id.camera_estimate, id.attitude);
        writeJsonFile(joinPath(out, name + ".id.json"), toJson(id));
        if (!id.solved && !quiet) std::printf("%s: not identified: %s\n", spot_files[i].c_str(), id.reason.c_str());
      } catch (const InputError& error) {
        std::fprintf(stderr, "starcal: error: %s (frame skipped)\n", error.what());
        ++failures;
      }
      progress.step();
    });
    progress.finish();
    if (!quiet) std::printf("identified %d of %zu frames\n", solved.load(), spot_files.size());
    return failures ? static_cast<int>(ExitCode::kBadInput) : 0;
  }
};

struct EvalIdentifyCommand {
  std::string sensor = assetPath("sensors/he2016.json");
  std::string catalog = defaultCatalogPath();
  int random = 1000;
  std::uint64_t seed = 1;
  double focal_error_percent = 0.0;
  int false_spots = 0;
  double drop_fraction = 0.0;
  bool mirror = false;
  std::string out;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-identify", "Render, detect and identify frames in memory; compare with the truth");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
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
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    const DetectOptions detect_options = detectOptionsFor(sensor_model, CentroidMethod::kGaussianFit);
    CameraModel believed = sensor_model.nominal;
    believed.focal_mm *= 1.0 + focal_error_percent / 100.0;
    // What a user knows: the believed camera, to 10 %. The first database is timed (no cache).
    const FieldDatabases databases(stars, believed, 0.10, "");
    const IdentifyOptions identify_options = identifyOptionsFor(believed, 0.10);
    const auto build_start = std::chrono::steady_clock::now();
    const PatternDatabase& database = databases.at(0);
    const double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - build_start).count();
    std::mt19937_64 rng(seed);
    std::vector<Attitude> attitudes;
    for (int i = 0; i < random; ++i) attitudes.push_back(randomAttitude(rng));
    std::vector<FrameIdentification> frames(random);
    parallelFor(random, defaultThreadCount(), [&](int i) {
      RenderedFrame frame = renderFrame(sensor_model, stars, attitudes[i], frameSeed(seed, i));
      SpotList spots = detectSpots(countsFromFrame(frame), detect_options);
      perturbSpots(spots, {drop_fraction, false_spots, mirror}, frameSeed(seed ^ 0x5bd1e995ULL, i));
      frames[i].identification = identifyStars(spots, believed, stars, databases, identify_options);
      frames[i].truth = std::move(frame.truth);
    });
    IdentifyEvaluation evaluation = evaluateIdentification(frames);
    evaluation.report["seed"] = seed;
    evaluation.report["focal_error_percent"] = focal_error_percent;
    evaluation.report["false_spots_per_frame"] = false_spots;
    evaluation.report["drop_fraction"] = drop_fraction;
    evaluation.report["mirrored"] = mirror;
    evaluation.report["database_patterns"] = database.size();
    evaluation.report["database_megabytes"] = database.memoryBytes() / 1e6;
    evaluation.report["database_build_ms"] = build_ms;
    std::printf("pattern database: %zu patterns, %.1f MB, built in %.0f ms\n", database.size(),
                database.memoryBytes() / 1e6, build_ms);
    std::printf("%s", evaluation.text.c_str());
    if (!out.empty()) writeJsonFile(out, evaluation.report);
    return 0;
  }
};

struct CalibrateCommand {
  std::vector<std::string> id_files;
  CameraFlags camera;
  std::string catalog = defaultCatalogPath();
  std::string model = "joint";
  std::string select = "all";
  double epsilon = 0.05;
  double gamma = 1.0;
  int distortion_terms = 1;
  std::string out = "calibration.json";
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("calibrate", "Calibrate f, principal point (and distortion) from identified stars");
    app->add_option("ids", id_files, "Identification files from 'starcal identify'")->required();
    camera.add(*app, "Sensor JSON (its nominal camera is the starting point; default he2016)");
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--model", model, "paper: f, cx, cy (eqs. 1-6); joint: also q1 (q2, q3)")
        ->check(CLI::IsMember({"paper", "joint"}))->capture_default_str();
    app->add_option("--select", select, "Stars by incidence angle vs beta_max")
        ->check(CLI::IsMember({"case1", "case2", "case3", "all"}))->capture_default_str();
    app->add_option("--epsilon", epsilon, "Tolerated equivalent focal error for beta_max (mm)")->check(CLI::PositiveNumber)->capture_default_str();
    app->add_option("--gamma", gamma, "Case-2 band half-width (deg)")->check(CLI::PositiveNumber)->capture_default_str();
    app->add_option("--distortion-terms", distortion_terms, "Joint model: radial terms q1..qN")->check(CLI::Range(1, 3))->capture_default_str();
    app->add_option("--out", out, "Calibrated camera JSON; an OpenCV YAML is written beside it")->capture_default_str();
  }

  int run() const {
    std::vector<Identification> loaded;
    for (const auto& file : id_files) loaded.push_back(loadIdentification(file));
    const Sensor sensor_model =
        camera.resolve(loaded.front().width_px, loaded.front().height_px, assetPath("sensors/he2016.json"), id_files.front());
    const StarCatalog stars = StarCatalog::load(catalog);
    std::vector<Identification> ids;
    for (std::size_t k = 0; k < id_files.size(); ++k) {
      const std::string& file = id_files[k];
      Identification id = std::move(loaded[k]);
      if (id.width_px != sensor_model.nominal.width_px || id.height_px != sensor_model.nominal.height_px) {
        throw InputError(file + ": identification is for a " + std::to_string(id.width_px) + "x" +
                         std::to_string(id.height_px) + " image, not this sensor");
      }
      ids.push_back(std::move(id));
    }
    CalibrationOptions options;
    options.model = calibrationModelFromString(model);
    options.selection = starSelectionFromString(select);
    options.epsilon_mm = epsilon;
    options.gamma_deg = gamma;
    options.distortion_terms = distortion_terms;
    CalibrationResult result;
    try {
      result = calibrate(calibrationFrames(ids, stars), sensor_model.nominal, options);
    } catch (const NoSolutionError& error) {
      const std::string inputs = id_files.size() == 1 ? id_files[0]
                                                      : id_files[0] + " and " + std::to_string(id_files.size() - 1) + " more";
      throw NoSolutionError(inputs + ": " + error.what());
    }
    writeJsonFile(out, toJson(result));
    writeOpenCvYaml(stripExtension(out) + ".yaml", result.camera);
    std::printf("%s model, %s stars: %d frames, %d stars, %d pairs; f = %.5f mm, cx = %.5f mm, cy = %.5f mm, q1 = %.4e; "
                "residual rms %.2f\" -> %.2f\"\n",
                model.c_str(), select.c_str(), result.frames, result.stars, result.pairs, result.camera.focal_mm,
                result.camera.cx_mm, result.camera.cy_mm, result.camera.q1, result.rms_before_arcsec, result.rms_after_arcsec);
    printQuality(toJson(assessCalibration(result)), result.camera.pitch_mm, "");
    return 0;
  }
};

struct ExperimentCommand {
  std::string name;
  std::string sensor = assetPath("sensors/he2016.json");
  std::string catalog = defaultCatalogPath();
  int frames = 100;
  int seeds = 5;
  std::uint64_t seed = 1;
  std::string out = "experiment-he2016";
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("experiment", "Reproduce a paper's experiment end to end (he2016: Table 2)");
    app->add_option("name", name, "Experiment name")->check(CLI::IsMember({"he2016"}))->required();
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--frames", frames, "Frames per run")->check(CLI::Range(2, 10000))->capture_default_str();
    app->add_option("--seeds", seeds, "Repetitions of Variant B with seeds seed, seed+1, ...")->check(CLI::Range(1, 100))->capture_default_str();
    app->add_option("--seed", seed, "First seed")->check(seedValidator())->capture_default_str();
    app->add_option("--out", out, "Output folder (table.md, table.json)")->capture_default_str();
  }

  int run() const {
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    ensureDirectory(out);
    const auto rows = runHe2016Experiment(sensor_model, stars, frames, seeds, seed, [](const std::string& line) {
      std::fprintf(stderr, "experiment: %s\n", line.c_str());
    });
    const std::string markdown = tableMarkdown(rows, sensor_model);
    writeFileAtomically(joinPath(out, "table.md"), markdown);
    writeJsonFile(joinPath(out, "table.json"), tableJson(rows));
    std::printf("%s", markdown.c_str());
    return 0;
  }
};

struct RunCommand {
  RunOptions options;
  double focal_tolerance_percent = 15.0;
  std::string pointing;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("run", "The whole pipeline: render -> detect -> identify -> calibrate, into one folder");
    options.camera.add(*app, "Sensor JSON file (default he2016 for rendering; required with --from-images unless --fov-deg or --focal-mm)");
    app->add_option("--catalog", options.catalog, "Star catalog CSV")->capture_default_str();
    auto* frames = app->add_option("--frames", options.frames, "Frames to render")->check(CLI::Range(1, 100000))->capture_default_str();
    auto* seed = app->add_option("--seed", options.seed, "Random seed")->check(seedValidator())->capture_default_str();
    auto* fixed = app->add_option("--pointing", pointing, "Fixed pointing RA,DEC,ROLL (deg) instead of random attitudes")
                      ->check(pointingValidator());
    app->add_option("--method", options.method, "Centroid method")->check(CLI::IsMember({"cog", "iwcog", "gauss"}))->capture_default_str();
    app->add_option("--out", options.out, "Output folder")->capture_default_str();
    // Rendering options mean nothing for photographs: refused rather than silently ignored.
    app->add_option("--from-images", options.from_images, "Run detect -> identify -> calibrate on the images in this folder")
        ->excludes(frames)->excludes(seed)->excludes(fixed);
    app->add_option("--focal-tolerance", focal_tolerance_percent, "--from-images: how far (%) the nominal focal length may be off")
        ->check(CLI::Range(1.0, 40.0))->capture_default_str();
    auto* resume = app->add_flag("--resume", options.resume, "Keep frames already complete in --out and do the rest");
    app->add_flag("--force", options.force, "Empty --out first when it holds another run (or anything else)")->excludes(resume);
    app->add_flag("--quiet", options.quiet, "No progress output (the results are still printed)");
  }

  int run() {
    if (!pointing.empty()) options.pointing = parsePointing(pointing);
    options.focal_tolerance = focal_tolerance_percent / 100.0;
    return runPipeline(options);
  }
};

struct InspectCommand {
  std::string frame;
  std::string spots, id, truth;
  std::string catalog = defaultCatalogPath();
  bool distortion = false;
  double scale = 1.0;
  std::string out;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("inspect", "Display view of a frame with spots, identified stars and truth drawn on it");
    app->add_option("frame", frame, "Image file (any format OpenImageIO reads)")->required();
    app->add_option("--spots", spots, "Spot file (default: <frame>.spots.json beside the frame, if present)");
    app->add_option("--id", id, "Identification file (default: <frame>.id.json beside the frame, if present)");
    app->add_option("--truth", truth, "Truth sidecar (default: <frame>.truth.json beside the frame, if present)");
    app->add_option("--catalog", catalog, "Star catalog CSV (for star names)")->capture_default_str();
    app->add_flag("--distortion-arrows", distortion, "Draw the true (or identified) distortion as arrows, x10");
    app->add_option("--scale", scale, "Output scale")->check(CLI::Range(0.1, 4.0))->capture_default_str();
    app->add_option("--out", out, "Output PNG")->required();
  }

  // An explicit path must exist; a default sidecar is used only when it is there.
  static std::string sidecar(const std::string& given, const std::string& frame_path, const std::string& suffix) {
    if (!given.empty()) return given;
    const std::string guess = stripExtension(frame_path) + suffix;
    std::error_code error;
    return std::filesystem::exists(guess, error) ? guess : "";
  }

  int run() const {
    const Image image = loadImage(frame).image;
    FrameOverlay overlay;
    std::optional<SpotList> spot_list;
    std::optional<Identification> identification;
    std::optional<FrameTruth> frame_truth;
    std::optional<StarCatalog> stars;
    if (const auto path = sidecar(spots, frame, ".spots.json"); !path.empty()) {
      spot_list = loadSpots(path);
      overlay.spots = &*spot_list;
    }
    if (const auto path = sidecar(id, frame, ".id.json"); !path.empty()) {
      identification = loadIdentification(path);
      overlay.identification = &*identification;
      stars = StarCatalog::load(catalog);
      overlay.catalog = &*stars;
    }
    if (const auto path = sidecar(truth, frame, ".truth.json"); !path.empty()) {
      frame_truth = loadTruth(path);
      overlay.truth = &*frame_truth;
    }
    for (const auto& [w, h, what] : {std::tuple{spot_list ? spot_list->width_px : image.width, spot_list ? spot_list->height_px : image.height, "spots"},
                                     std::tuple{identification ? identification->width_px : image.width,
                                                identification ? identification->height_px : image.height, "identification"}}) {
      if (w != image.width || h != image.height) {
        throw InputError(frame + ": the " + std::string(what) + " file is for a " + std::to_string(w) + "x" + std::to_string(h) +
                         " image, this one is " + std::to_string(image.width) + "x" + std::to_string(image.height));
      }
    }
    if (distortion) {
      if (frame_truth) overlay.distortion_camera = &frame_truth->true_camera;
      else if (identification && identification->solved) overlay.distortion_camera = &identification->camera_estimate;
      else throw InputError("--distortion-arrows needs a truth sidecar or a solved identification");
    }
    if (!overlay.spots && !overlay.identification && !overlay.truth) {
      std::fprintf(stderr, "starcal: note: no .spots.json, .id.json or .truth.json beside %s; the view shows the image only "
                   "(give --spots, --id or --truth)\n", frame.c_str());
    }
    writeInspection(out, inspectionView(image, overlay, scale));
    std::printf("wrote %s\n", out.c_str());
    return 0;
  }
};

struct EvalRealCommand {
  std::string dir;
  std::string catalog = defaultCatalogPath();
  double focal_error_percent = 3.0;
  double focal_tolerance_percent = 15.0;
  std::vector<std::string> groups;
  std::string cache_dir = defaultCacheDir();
  std::string out;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("eval-real", "Detect, identify and calibrate real frames; compare with <stem>.reference.json beside each");
    app->add_option("dir", dir, "Folder of images with <stem>.reference.json solves beside them")->required();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--focal-error", focal_error_percent, "Focal-length guess: the reference's, wrong by this many %")
        ->check(CLI::Range(-50.0, 50.0))->capture_default_str();
    app->add_option("--focal-tolerance", focal_tolerance_percent, "How far (%) starcal is told the guess may be off")
        ->check(CLI::Range(1.0, 40.0))->capture_default_str();
    app->add_option("--group", groups, "Image stems of one camera to calibrate together, comma-separated (repeatable)");
    app->add_option("--cache-dir", cache_dir, "Pattern-database cache folder ('' for none)")->capture_default_str();
    app->add_option("--out", out, "Write the evaluation as JSON to this file");
  }

  int run() const {
    const StarCatalog stars = StarCatalog::load(catalog);
    RealEvalOptions options;
    options.focal_error_percent = focal_error_percent;
    options.focal_tolerance = focal_tolerance_percent / 100.0;
    options.cache_dir = cache_dir;
    for (const auto& group : groups) options.groups.push_back(splitList(group));
    const RealEvaluation evaluation = evaluateRealFrames(dir, stars, options);
    std::printf("%s", evaluation.text().c_str());
    if (!out.empty()) writeJsonFile(out, evaluation.toJson());
    return 0;
  }
};

struct Commands {
  RenderCommand render;
  DetectCommand detect;
  EvalDetectCommand eval_detect;
  IdentifyCommand identify;
  EvalIdentifyCommand eval_identify;
  CalibrateCommand calibrate;
  ExperimentCommand experiment;
  RunCommand run;
  InspectCommand inspect;
  EvalRealCommand eval_real;
};

std::shared_ptr<Commands> registerCommands(CLI::App& app) {
  auto commands = std::make_shared<Commands>();
  commands->render.add(app);
  commands->detect.add(app);
  commands->eval_detect.add(app);
  commands->identify.add(app);
  commands->eval_identify.add(app);
  commands->calibrate.add(app);
  commands->experiment.add(app);
  commands->run.add(app);
  commands->inspect.add(app);
  commands->eval_real.add(app);
  return commands;
}

int runSelected(const CLI::App& /*app*/, Commands& commands) {
  if (commands.render.app->parsed()) return commands.render.run();
  if (commands.detect.app->parsed()) return commands.detect.run();
  if (commands.eval_detect.app->parsed()) return commands.eval_detect.run();
  if (commands.identify.app->parsed()) return commands.identify.run();
  if (commands.eval_identify.app->parsed()) return commands.eval_identify.run();
  if (commands.calibrate.app->parsed()) return commands.calibrate.run();
  if (commands.experiment.app->parsed()) return commands.experiment.run();
  if (commands.run.app->parsed()) return commands.run.run();
  if (commands.inspect.app->parsed()) return commands.inspect.run();
  if (commands.eval_real.app->parsed()) return commands.eval_real.run();
  throw InputError("no subcommand given");
}

}  // namespace starcal::cli
