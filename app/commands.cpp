#include "commands.hpp"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <optional>
#include <random>

#include "cli_common.hpp"
#include "pipeline.hpp"
#include "starcal/error.hpp"
#include "starcal/detect_eval.hpp"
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

struct Commands {
  RenderCommand render;
  DetectCommand detect;
  EvalDetectCommand eval_detect;
};

std::shared_ptr<Commands> registerCommands(CLI::App& app) {
  auto commands = std::make_shared<Commands>();
  commands->render.add(app);
  commands->detect.add(app);
  commands->eval_detect.add(app);
  return commands;
}

int runSelected(const CLI::App& /*app*/, Commands& commands) {
  if (commands.render.app->parsed()) return commands.render.run();
  if (commands.detect.app->parsed()) return commands.detect.run();
  if (commands.eval_detect.app->parsed()) return commands.eval_detect.run();
  throw InputError("no subcommand given");
}

}  // namespace starcal::cli
