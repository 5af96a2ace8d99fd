#include "commands.hpp"

#include <cstdio>
#include <random>

#include "cli_common.hpp"
#include "pipeline.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"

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

struct Commands {
  RenderCommand render;
};

std::shared_ptr<Commands> registerCommands(CLI::App& app) {
  auto commands = std::make_shared<Commands>();
  commands->render.add(app);
  return commands;
}

int runSelected(const CLI::App& /*app*/, Commands& commands) {
  if (commands.render.app->parsed()) return commands.render.run();
  throw InputError("no subcommand given");
}

}  // namespace starcal::cli
