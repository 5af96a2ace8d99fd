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
#include "report.hpp"
#include "pipeline.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"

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
    app->add_option("--pointing", pointing, "Fixed boresight RA,DEC,ROLL in degrees");
    app->add_option("--frames", frames, "Frames at the fixed pointing (independent noise)")
        ->check(CLI::Range(1, 100000));
    app->add_option("--random", random, "Frames at uniform random attitudes")->check(CLI::Range(1, 100000));
    app->add_option("--seed", seed, "Random seed")->capture_default_str();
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
        const Image image = loadFrameFor(images[i], sensor_model ? &*sensor_model : nullptr, &options.saturation_adu);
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
    app->add_option("--seed", seed, "Random seed")->capture_default_str();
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
      const Image image = imageFromFrame(frame);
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
  std::string sensor = assetPath("sensors/he2016.json");
  std::string catalog = defaultCatalogPath();
  std::string out = ".";
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("identify", "Identify detected spots with catalog stars (lost in space)");
    app->add_option("spots", spot_files, "Spot files from 'starcal detect'")->required();
    app->add_option("--sensor", sensor, "Sensor JSON (only its nominal camera is used)")->capture_default_str();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--out", out, "Output folder for <frame>.id.json")->capture_default_str();
    app->add_flag("--quiet", quiet, "No progress output");
  }

  int run() const {
    ensureDirectory(out);
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    const PatternDatabase database = PatternDatabase::build(stars, {});
    Progress progress("identify", static_cast<int>(spot_files.size()), quiet);
    std::atomic<int> solved{0}, failures{0};
    parallelFor(static_cast<int>(spot_files.size()), defaultThreadCount(), [&](int i) {
      try {
        const SpotList spots = loadSpots(spot_files[i]);
        checkSpotsBelongToSensor(spots, sensor_model, spot_files[i]);
        Identification id = identifyStars(spots, sensor_model.nominal, stars, database);
        id.spots_file = spot_files[i];
        solved += id.solved;
        std::string name = fileName(spot_files[i]);
        const std::string suffix = ".spots.json";
        if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
          name.resize(name.size() - suffix.size());
        } else {
          name = fileName(stripExtension(spot_files[i]));
        }
        writeJsonFile(joinPath(out, name + ".id.json"), toJson(id));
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
    app->add_option("--seed", seed, "Random seed")->capture_default_str();
    app->add_option("--focal-error", focal_error_percent, "Make the nominal focal length wrong by this many %")
        ->check(CLI::Range(-20.0, 20.0));
    app->add_option("--false-spots", false_spots, "Add this many false spots per frame")->check(CLI::Range(0, 1000));
    app->add_option("--drop-fraction", drop_fraction, "Remove this fraction of the spots per frame")->check(CLI::Range(0.0, 0.9));
    app->add_flag("--mirror", mirror, "Mirror every frame left-right (nothing should be solved)");
    app->add_option("--out", out, "Write the report as JSON to this file");
  }

  int run() const {
    Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    const auto build_start = std::chrono::steady_clock::now();
    const PatternDatabase database = PatternDatabase::build(stars, {});
    const double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - build_start).count();
    const DetectOptions detect_options = detectOptionsFor(sensor_model, CentroidMethod::kGaussianFit);
    CameraModel believed = sensor_model.nominal;
    believed.focal_mm *= 1.0 + focal_error_percent / 100.0;
    std::mt19937_64 rng(seed);
    std::vector<Attitude> attitudes;
    for (int i = 0; i < random; ++i) attitudes.push_back(randomAttitude(rng));
    std::vector<FrameIdentification> frames(random);
    parallelFor(random, defaultThreadCount(), [&](int i) {
      RenderedFrame frame = renderFrame(sensor_model, stars, attitudes[i], frameSeed(seed, i));
      SpotList spots = detectSpots(imageFromFrame(frame), detect_options);
      perturbSpots(spots, frameSeed(seed ^ 0x5bd1e995ULL, i));
      frames[i].identification = identifyStars(spots, believed, stars, database);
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

  // Test conditions: false spots, missing spots, mirrored frames.
  void perturbSpots(SpotList& spots, std::uint64_t frame_seed) const {
    std::mt19937_64 rng(frame_seed);
    if (drop_fraction > 0.0) {
      std::uniform_real_distribution<double> unit(0.0, 1.0);
      std::erase_if(spots.spots, [&](const Spot&) { return unit(rng) < drop_fraction; });
    }
    std::uniform_real_distribution<double> x(0.0, spots.width_px - 1.0), y(0.0, spots.height_px - 1.0);
    for (int k = 0; k < false_spots; ++k) {
      Spot fake;
      fake.x_px = x(rng);
      fake.y_px = y(rng);
      // As bright as a typical real spot, so that false spots compete for the patterns.
      fake.flux = spots.spots.empty() ? 1000.0 : spots.spots[std::min<std::size_t>(spots.spots.size() - 1, 3 + k)].flux;
      spots.spots.push_back(fake);
    }
    std::stable_sort(spots.spots.begin(), spots.spots.end(), [](const Spot& a, const Spot& b) { return a.flux > b.flux; });
    if (mirror) {
      for (auto& spot : spots.spots) spot.x_px = spots.width_px - 1.0 - spot.x_px;
    }
  }
};

struct CalibrateCommand {
  std::vector<std::string> id_files;
  std::string sensor = assetPath("sensors/he2016.json");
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
    app->add_option("--sensor", sensor, "Sensor JSON (its nominal camera is the starting point)")->capture_default_str();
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
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    std::vector<Identification> ids;
    for (const auto& file : id_files) {
      Identification id = loadIdentification(file);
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
    const CalibrationResult result = calibrate(calibrationFrames(ids, stars), sensor_model.nominal, options);
    writeJsonFile(out, toJson(result));
    writeOpenCvYaml(stripExtension(out) + ".yaml", result.camera);
    std::printf("%s model, %s stars: %d frames, %d stars, %d pairs; f = %.5f mm, cx = %.5f mm, cy = %.5f mm, q1 = %.4e; "
                "residual rms %.2f\" -> %.2f\"\n",
                model.c_str(), select.c_str(), result.frames, result.stars, result.pairs, result.camera.focal_mm,
                result.camera.cx_mm, result.camera.cy_mm, result.camera.q1, result.rms_before_arcsec, result.rms_after_arcsec);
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
    app->add_option("--seed", seed, "First seed")->capture_default_str();
    app->add_option("--out", out, "Output folder (table.md, table.json)")->capture_default_str();
  }

  int run() const {
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    ensureDirectory(out);
    const auto rows = runHe2016Experiment(sensor_model, stars, frames, seeds, seed);
    const std::string markdown = tableMarkdown(rows, sensor_model);
    writeFileAtomically(joinPath(out, "table.md"), markdown);
    writeJsonFile(joinPath(out, "table.json"), tableJson(rows));
    std::printf("%s", markdown.c_str());
    return 0;
  }
};

struct RunCommand {
  std::string sensor = assetPath("sensors/he2016.json");
  std::string catalog = defaultCatalogPath();
  int frames = 100;
  std::uint64_t seed = 1;
  std::string pointing;
  std::string method = "gauss";
  std::string out = "starcal-out";
  std::string from_images;
  bool quiet = false;
  CLI::App* app = nullptr;

  void add(CLI::App& parent) {
    app = parent.add_subcommand("run", "The whole pipeline: render -> detect -> identify -> calibrate, into one folder");
    app->add_option("--sensor", sensor, "Sensor JSON file")->capture_default_str();
    app->add_option("--catalog", catalog, "Star catalog CSV")->capture_default_str();
    app->add_option("--frames", frames, "Frames to render")->check(CLI::Range(1, 100000))->capture_default_str();
    app->add_option("--seed", seed, "Random seed")->capture_default_str();
    app->add_option("--pointing", pointing, "Fixed pointing RA,DEC,ROLL (deg) instead of random attitudes");
    app->add_option("--method", method, "Centroid method")->check(CLI::IsMember({"cog", "iwcog", "gauss"}))->capture_default_str();
    app->add_option("--out", out, "Output folder")->capture_default_str();
    app->add_option("--from-images", from_images, "Run detect -> identify -> calibrate on the images in this folder");
    app->add_flag("--quiet", quiet, "No progress output");
  }

  struct FrameRecord {
    std::string image;
    bool ok = false;
    std::string error;
    std::optional<FrameTruth> truth;
    SpotList spots;
    Identification id;
  };

  void writeReport(const std::vector<FrameRecord>& records, const nlohmann::json& summary,
                   const std::optional<DetectionEvaluation>& detection, const std::optional<IdentifyEvaluation>& identification,
                   const nlohmann::json& calibrations, const std::vector<CalibrationFrame>& calibration_frames,
                   const std::optional<CalibrationResult>& joint, const Sensor& sensor_model, const StarCatalog& stars) const {
    ReportInput input;
    input.sensor = &sensor_model;
    input.has_truth = detection.has_value();
    input.summary = summary;
    input.detection = detection ? &*detection : nullptr;
    input.identification = identification ? &*identification : nullptr;
    for (const auto& r : records) {
      if (!r.ok) continue;
      input.matches_per_frame.push_back(static_cast<int>(r.id.matches.size()));
      input.identify_ms.push_back(r.id.time_ms);
    }
    input.calibrations = calibrations;
    input.residuals_before = pairAngleErrors(calibration_frames, sensor_model.nominal);
    if (joint) {
      input.residuals_after = pairAngleErrors(calibration_frames, joint->camera);
      input.joint_camera = &joint->camera;
    }
    const auto first = std::find_if(records.begin(), records.end(), [](const FrameRecord& r) { return r.ok; });
    if (first != records.end()) {
      const Image image = loadImage(first->image).image;
      FrameOverlay overlay;
      overlay.spots = &first->spots;
      overlay.identification = &first->id;
      overlay.truth = first->truth ? &*first->truth : nullptr;
      overlay.catalog = &stars;
      input.thumbnail_png = encodePng(inspectionView(image, overlay, 640.0 / std::max(image.width, image.height)));
      input.thumbnail_caption = fileName(first->image) +
                                ": green circles detected spots, yellow labels identified stars (HR and name), red crosses "
                                "truth positions.";
    }
    writeFileAtomically(joinPath(out, "report.html"), reportHtml(input));
  }

  std::vector<std::string> imagesIn(const std::string& dir) const {
    std::error_code error;
    if (!std::filesystem::is_directory(dir, error)) throw InputError(dir + ": not a folder");
    std::vector<std::string> images;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      std::string ext = entry.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".fits" || ext == ".fit" || ext == ".jpg" ||
          ext == ".jpeg") {
        images.push_back(entry.path().string());
      }
    }
    std::sort(images.begin(), images.end());
    if (images.empty()) throw InputError(dir + ": holds no PNG, TIFF, FITS or JPEG images");
    return images;
  }

  int run() const {
    const auto wall_start = std::chrono::steady_clock::now();
    const Sensor sensor_model = loadSensor(sensor);
    const StarCatalog stars = StarCatalog::load(catalog);
    ensureDirectory(out);
    const PatternDatabase database = PatternDatabase::build(stars, {});
    const bool simulate = from_images.empty();
    std::vector<std::string> images;
    std::vector<Attitude> attitudes;
    if (simulate) {
      std::mt19937_64 rng(seed);
      for (int i = 0; i < frames; ++i) attitudes.push_back(pointing.empty() ? randomAttitude(rng) : parsePointing(pointing));
    } else {
      images = imagesIn(from_images);
    }
    const int count = simulate ? frames : static_cast<int>(images.size());
    const DetectOptions detect_options = detectOptionsFor(sensor_model, centroidMethodFromString(method));
    std::vector<FrameRecord> records(count);
    std::vector<double> stage_ms(3 * count, 0.0);
    Progress progress("frames", count, quiet);
    auto elapsed = [](auto since) { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since).count(); };
    parallelFor(count, defaultThreadCount(), [&](int i) {
      FrameRecord& record = records[i];
      try {
        Image image;
        auto t0 = std::chrono::steady_clock::now();
        if (simulate) {
          RenderedFrame frame = renderFrame(sensor_model, stars, attitudes[i], frameSeed(seed, i));
          record.image = joinPath(out, frameStem(i) + ".png");
          frame.truth.image = fileName(record.image);
          frame.truth.sensor = sensor;
          writeImage16(record.image, frame.width, frame.height, frame.adu);
          writeJsonFile(joinPath(out, frameStem(i) + ".truth.json"), toJson(frame.truth));
          image = imageFromFrame(frame);
          record.truth = std::move(frame.truth);
        } else {
          record.image = images[i];
          DetectOptions unused = detect_options;
          image = loadFrameFor(images[i], &sensor_model, &unused.saturation_adu);
        }
        stage_ms[3 * i] = elapsed(t0);
        t0 = std::chrono::steady_clock::now();
        record.spots = detectSpots(image, detect_options);
        record.spots.image = fileName(record.image);
        const std::string stem = joinPath(out, fileName(stripExtension(record.image)));
        writeJsonFile(stem + ".spots.json", toJson(record.spots));
        stage_ms[3 * i + 1] = elapsed(t0);
        t0 = std::chrono::steady_clock::now();
        record.id = identifyStars(record.spots, sensor_model.nominal, stars, database);
        record.id.spots_file = fileName(stem) + ".spots.json";
        writeJsonFile(stem + ".id.json", toJson(record.id));
        stage_ms[3 * i + 2] = elapsed(t0);
        record.ok = true;
      } catch (const InputError& error) {
        record.error = error.what();
        std::fprintf(stderr, "starcal: error: %s (frame skipped)\n", error.what());
      }
      progress.step();
    });
    progress.finish();
    const auto calibrate_start = std::chrono::steady_clock::now();
    std::vector<Identification> ids;
    for (const auto& r : records) {
      if (r.ok) ids.push_back(r.id);
    }
    const auto calibration_frames = calibrationFrames(ids, stars);
    nlohmann::json calibrations = nlohmann::json::array();
    std::optional<CalibrationResult> joint;
    struct Fit {
      CalibrationModel model;
      StarSelection selection;
    };
    for (const Fit fit : {Fit{CalibrationModel::kJoint, StarSelection::kAll}, Fit{CalibrationModel::kPaper, StarSelection::kCase1},
                          Fit{CalibrationModel::kPaper, StarSelection::kCase2}, Fit{CalibrationModel::kPaper, StarSelection::kCase3},
                          Fit{CalibrationModel::kPaper, StarSelection::kAll}}) {
      CalibrationOptions options;
      options.model = fit.model;
      options.selection = fit.selection;
      const std::string name = "calibration_" + toString(fit.model) + "_" + toString(fit.selection);
      try {
        const CalibrationResult result = fit.model == CalibrationModel::kJoint
                                             ? calibrateWhatTheDataDetermine(calibration_frames, sensor_model.nominal, options)
                                             : calibrate(calibration_frames, sensor_model.nominal, options);
        nlohmann::json j = toJson(result);
        if (simulate) {
          j["error_vs_truth"] = {{"f_mm", result.camera.focal_mm - sensor_model.truth.focal_mm},
                                 {"cx_mm", result.camera.cx_mm - sensor_model.truth.cx_mm},
                                 {"cy_mm", result.camera.cy_mm - sensor_model.truth.cy_mm},
                                 {"q1", result.camera.q1 - sensor_model.truth.q1}};
        }
        writeJsonFile(joinPath(out, name + ".json"), j);
        writeOpenCvYaml(joinPath(out, name + ".yaml"), result.camera);
        calibrations.push_back(j);
        if (fit.model == CalibrationModel::kJoint) joint = result;
      } catch (const NoSolutionError& error) {
        calibrations.push_back({{"model", toString(fit.model)}, {"selection", toString(fit.selection)}, {"determined", false},
                                {"reason", error.what()}});
      }
    }
    const double calibrate_ms = elapsed(calibrate_start);
    // Truth-based metrics only when the frames were rendered here.
    nlohmann::json summary;
    int solved = 0, failed_frames = 0;
    for (const auto& r : records) {
      solved += r.ok && r.id.solved;
      failed_frames += !r.ok;
    }
    summary["frames"] = count;
    summary["frames_failed_to_process"] = failed_frames;
    summary["frames_identified"] = solved;
    summary["sensor"] = sensor;
    summary["seed"] = seed;
    summary["calibrations"] = calibrations;
    double sums[3] = {0, 0, 0};
    for (int i = 0; i < count; ++i) {
      for (int s = 0; s < 3; ++s) sums[s] += stage_ms[3 * i + s];
    }
    summary["cpu_ms"] = {{"render_or_load_and_write", sums[0]}, {"detect", sums[1]}, {"identify", sums[2]}, {"calibrate_wall", calibrate_ms}};
    std::string detection_line, identify_line;
    std::optional<DetectionEvaluation> detection;
    std::optional<IdentifyEvaluation> identification;
    if (simulate) {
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
      summary["identification"] = identification->report;
      summary["residual_rms_true_camera_arcsec"] = pairAngleRmsArcsec(calibration_frames, sensor_model.truth);
      const auto& c = detection->report["centroid_snr_ge_20"];
      char line[256];
      std::snprintf(line, sizeof line, "centroids: completeness (SNR >= 10) %.2f %%, rms/axis %.4f px (SNR >= 20), %.2f false/frame\n",
                    100 * detection->report["completeness_snr_ge_10"].get<double>(), c["rms_per_axis_px"].get<double>(),
                    detection->report["false_detections_per_frame"].get<double>());
      detection_line = line;
      std::snprintf(line, sizeof line, "identification: %d/%d solved, %d with a wrong match, median %.3f ms\n",
                    identification->solved, count, identification->frames_with_wrong, identification->report["time_ms_median"].get<double>());
      identify_line = line;
    }
    const double wall_s = elapsed(wall_start) / 1000.0;
    summary["wall_s"] = wall_s;
    writeJsonFile(joinPath(out, "summary.json"), summary);
    writeReport(records, summary, detection, identification, calibrations, calibration_frames, joint, sensor_model, stars);
    if (quiet) return 0;
    std::printf("starcal run: %d frames (%s) into %s/\n", count, simulate ? "rendered" : "from images", out.c_str());
    std::printf("%s%s", detection_line.c_str(), identify_line.c_str());
    for (const auto& c : calibrations) {
      if (!c.value("determined", true)) {
        std::printf("  %-5s %-5s: not determined: %s\n", c["model"].get<std::string>().c_str(),
                    c["selection"].get<std::string>().c_str(), c["reason"].get<std::string>().c_str());
        continue;
      }
      const auto& cam = c["camera"];
      std::printf("  %-5s %-5s: f %.5f  cx %+.5f  cy %+.5f mm  q1 %.4e  rms %.2f\" -> %.2f\"", c["model"].get<std::string>().c_str(),
                  c["selection"].get<std::string>().c_str(), cam["focal_mm"].get<double>(), cam["cx_mm"].get<double>(),
                  cam["cy_mm"].get<double>(), cam["q1"].get<double>(), c["residual_rms_before_arcsec"].get<double>(),
                  c["residual_rms_after_arcsec"].get<double>());
      if (c.contains("error_vs_truth")) {
        std::printf("  (f error %+.2f um)", c["error_vs_truth"]["f_mm"].get<double>() * 1e3);
      }
      std::printf("\n");
      if (!c.value("note", std::string()).empty()) std::printf("    note: %s\n", c["note"].get<std::string>().c_str());
    }
    if (simulate) {
      std::printf("  truth: f %.5f  cx %+.5f  cy %+.5f mm  q1 %.4e; centroid-noise floor %.2f\"\n", sensor_model.truth.focal_mm,
                  sensor_model.truth.cx_mm, sensor_model.truth.cy_mm, sensor_model.truth.q1,
                  summary["residual_rms_true_camera_arcsec"].get<double>());
    }
    std::printf("report: %s\n", joinPath(out, "report.html").c_str());
    std::printf("time: render/load+write %.2f s, detect %.2f s, identify %.2f s (CPU, 2 threads), calibrate %.2f s; wall %.2f s\n",
                sums[0] / 1000, sums[1] / 1000, sums[2] / 1000, calibrate_ms / 1000, wall_s);
    return failed_frames ? static_cast<int>(ExitCode::kBadInput) : 0;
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
    writeInspection(out, inspectionView(image, overlay, scale));
    std::printf("wrote %s\n", out.c_str());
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
  throw InputError("no subcommand given");
}

}  // namespace starcal::cli
