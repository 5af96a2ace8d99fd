#include "cli_common.hpp"

#include <algorithm>
#include <iterator>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "starcal/error.hpp"
#include "starcal/field_search.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/names.hpp"
#include "starcal/run.hpp"
#include "starcal/typed_values.hpp"

namespace starcal::cli {

namespace {

std::string withoutOption(const std::string& message, const std::string& option) {
  const std::string prefix = option + ": ";
  return message.rfind(prefix, 0) == 0 ? message.substr(prefix.size()) : message;
}

// A parser's InputError (or UsageError) as a CLI11 validator, so that a malformed value is a usage error
// (exit 2); the option's name is dropped from the message because CLI11 names it itself.
template <typename Parse>
CLI::Validator validatorFrom(Parse parse, std::string option, std::string description) {
  return CLI::Validator(
      [parse, option](std::string& text) -> std::string {
        try {
          parse(text);
          return "";
        } catch (const InputError& error) {
          return withoutOption(error.what(), option);
        } catch (const UsageError& error) {
          return withoutOption(error.what(), option);
        }
      },
      std::move(description));
}

}  // namespace

void addCameraOptions(CLI::App& app, CameraChoice& camera, const std::string& sensor_help) {
  auto* file = app.add_option("--sensor", camera.sensor, sensor_help);
  auto* fov = app.add_option_function<std::string>(
                    "--fov-deg", [&camera](const std::string& text) { camera.setFieldOfView(text); },
                    "Real camera: field of view across the width (deg), size from the data; or MIN:MAX to search it "
                    "(identify, run --from-images)")
                  ->check(fieldOfViewValidator());
  auto* focal = app.add_option("--focal-mm", camera.focal_mm, "Real camera: focal length (mm), with --pitch-mm; size from the data")
                    ->check(CLI::Range(kShortestFocalMm, kLongestFocalMm));
  auto* pitch = app.add_option("--pitch-mm", camera.pitch_mm, "Real camera: pixel pitch (mm), with --focal-mm")
                    ->check(CLI::Range(kSmallestPitchMm, kLargestPitchMm));
  fov->excludes(file)->excludes(focal);
  focal->excludes(file)->needs(pitch);
  pitch->needs(focal);
}

CLI::Option* addMethodOption(CLI::App& app, std::string& method) {
  return app.add_option("--method", method, "Centroid method")->check(CLI::IsMember(std::vector<std::string>(std::begin(kCentroidMethodNames), std::end(kCentroidMethodNames))))->capture_default_str();
}

void SkyFlags::add(CLI::App& app, SkyOptions& sky, bool rendering) {
  SkyConditions& where = sky.where;
  app.add_option("--time", sky.time_utc, "When the frames were taken, UTC (YYYY-MM-DDThh:mm:ss; default: each image's EXIF or FITS date)")
      ->check(validatorFrom([](const std::string& text) { julianYearOfUtc(text, "--time"); }, "--time", "YYYY-MM-DDThh:mm:ss"));
  auto* on_ground = app.add_option("--site", site, "Where a ground camera stood: LAT,LON,HEIGHT_M (deg north, deg east, m): "
                                                  "the frames' observed sky (refraction, aberration) is fitted")
                        ->check(validatorFrom([](const std::string& text) { siteFromString(text); }, "--site", "LAT,LON,HEIGHT_M"));
  app.add_option("--velocity-kms", velocity, "A camera in space: its velocity VX,VY,VZ (km/s, GCRS), for aberration")->excludes(on_ground);
  app.add_option("--pressure-hpa", where.pressure_hpa, "Air pressure at the site (default: the standard atmosphere at its height)");
  app.add_option("--temperature-c", where.temperature_c, "Air temperature at the site (default: the standard atmosphere's)");
  app.add_option("--humidity", where.relative_humidity, "Relative humidity at the site, 0 to 1")->capture_default_str();
  app.add_option("--wavelength-um", where.wavelength_um, "Effective wavelength for refraction (um)")->capture_default_str();
  app.add_option("--dut1-s", where.ut1_minus_utc_s, "UT1-UTC (s, IERS Bulletin A)")->capture_default_str();
  if (rendering) {
    app.add_option("--altitude-deg", sky.altitude_deg, "Rendered ground test: the boresight's altitude (random azimuth and roll; "
                                                       "default random attitudes above 20 deg)");
  }
}

namespace {

// "X,Y,Z" as three numbers; UsageError naming the option otherwise.
Eigen::Vector3d vectorFromText(const std::string& text, const std::string& option, const std::string& form) {
  Eigen::Vector3d v;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &extra) != 3) {
    throw UsageError(option + ": \"" + text + "\" is not " + form);
  }
  return v;
}

}  // namespace

void SkyFlags::apply(SkyOptions& sky) const {
  if (!site.empty()) sky.where.site = siteFromString(site);
  if (!velocity.empty()) sky.where.velocity_kms = vectorFromText(velocity, "--velocity-kms", "VX,VY,VZ (km/s)");
}

void RenderedFlags::add(CLI::App& app, RenderedConditions& conditions, bool sequences) {
  app.add_option("--rate-deg-s", rate, "The camera turns at WX,WY,WZ deg/s about its x, y, z axes (default: the sensor's "
                                       "angular_rate_deg_per_s): its stars are smeared along their tracks");
  app.add_option("--exposure-ms", exposure_ms, "Exposure time (default: the sensor's)");
  if (sequences) {
    app.add_option("--interval-ms", interval_ms, "The frames are a sequence, one every this many ms, the camera turning at "
                                                 "--rate-deg-s between them");
  }
  app.add_option("--hot-pixels", hot_pixels, "This many hot pixels (the sensor's fixed pattern; default: its hot_pixel_fraction)");
  app.add_option("--cosmic-rays", conditions.clutter.cosmic_rays, "Radiation hits per frame: sharp tracks of 1-20 px at any angle")
      ->capture_default_str();
  app.add_option("--stray-light", conditions.clutter.stray_light_fraction,
                 "Stray light: a smooth gradient across each frame up to this fraction of full scale")->capture_default_str();
}

void RenderedFlags::apply(RenderedConditions& conditions) const {
  if (!rate.empty()) conditions.motion.rate_deg_per_s = vectorFromText(rate, "--rate-deg-s", "WX,WY,WZ (deg/s)");
  if (exposure_ms) conditions.motion.exposure_s = *exposure_ms / 1000.0;
  if (interval_ms) conditions.motion.interval_s = *interval_ms / 1000.0;
  conditions.clutter.hot_pixels = hot_pixels;
}

void addSkyModelOption(CLI::App& app, std::string& model) {
  app.add_option("--sky-model", model, "What the stars' directions are: observed (each frame's observed sky, given its time and "
                                       "--site) or catalog (the catalog places, to compare)")
      ->check(CLI::IsMember({"observed", "catalog"}))->capture_default_str();
}

CLI::Validator fieldOfViewValidator() {
  return validatorFrom([](const std::string& text) { CameraChoice().setFieldOfView(text); }, "--fov-deg", "W or MIN:MAX");
}

CLI::Validator fieldRangeValidator() {
  return validatorFrom(
      [](const std::string& text) {
        if (!fieldRangeFromString(text)) throw InputError("--fov-deg: '" + text + "' is not a range MIN:MAX (deg)");
      },
      "--fov-deg", "MIN:MAX");
}

CLI::Validator pointingValidator() {
  return validatorFrom([](const std::string& text) { pointingFromText(text, "--pointing"); }, "--pointing", "RA,DEC,ROLL");
}

CLI::Validator seedValidator() {
  return validatorFrom([](const std::string& text) { seedFromText(text, "--seed"); }, "--seed", "SEED");
}

CLI::Validator positiveNumberValidator(const std::string& option, const std::string& unit) {
  return validatorFrom([option, unit](const std::string& text) { positiveNumberFromText(text, option, unit); }, option, "POSITIVE");
}

BatchHooks batchHooks(ProgressLine& progress) {
  BatchHooks hooks;
  hooks.frame_done = [&progress] { progress.step(); };
  hooks.stop_requested = interruptRequested;
  hooks.running = deferInterrupts;
  hooks.skipped = [](const std::string& error) { std::fprintf(stderr, "starcal: error: %s (frame skipped)\n", error.c_str()); };
  return hooks;
}

CLI::Validator shardValidator() {
  return validatorFrom([](const std::string& text) { shardFromString(text); }, "--shard", "K/N");
}

CLI::Validator adjustableParametersValidator() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        try {
          CalibrationOptions options;
          options.held = parameterSetFromNames(splitCommaList(text));
          validate(options);
          return "";
        } catch (const UsageError& error) {
          const std::string message = error.what();
          return message.rfind("hold: ", 0) == 0 ? message.substr(6) : message;
        }
      },
      "PARAMS");
}


namespace {
volatile std::sig_atomic_t interrupt_flag = 0;
volatile std::sig_atomic_t interrupt_deferred = 0;
extern "C" void onInterrupt(int) {
  interrupt_flag = 1;
  if (interrupt_deferred) return;
  constexpr char kMessage[] = "starcal: interrupted\n";
  const ssize_t ignored = ::write(STDERR_FILENO, kMessage, sizeof kMessage - 1);
  (void)ignored;
  ::_exit(kInterruptedExitCode);
}
}  // namespace

void deferInterrupts(bool deferred) { interrupt_deferred = deferred ? 1 : 0; }

void installInterruptHandler() {
  struct sigaction action {};
  action.sa_handler = onInterrupt;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

bool interruptRequested() { return interrupt_flag != 0; }

std::optional<int> interruptedExit(const std::string& command, int done, int total) {
  if (!interruptRequested()) return std::nullopt;
  std::fprintf(stderr, "starcal: %s interrupted; %d of %d frames written (each whole)\n", command.c_str(), done, total);
  return kInterruptedExitCode;
}

// The first unexpected word near a known name: an option of the command given first, or a command.
std::string suggestionFor(const CLI::App& app, int argc, char** argv) {
  const CLI::App* command = nullptr;
  std::vector<std::string> commands;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    commands.push_back(sub->get_name());
    if (argc > 1 && sub->get_name() == argv[1]) command = sub;
  }
  std::vector<std::string> options;
  if (command) {
    for (const CLI::Option* option : command->get_options()) {
      for (const std::string& name : option->get_lnames()) options.push_back("--" + name);
    }
  }
  for (int k = command ? 2 : 1; k < argc; ++k) {
    std::string word = argv[k];
    word = word.substr(0, word.find('='));
    const bool is_option = word.rfind("--", 0) == 0;
    if (is_option && std::find(options.begin(), options.end(), word) != options.end()) continue;
    if (!is_option && (command || word.rfind('-', 0) == 0)) continue;  // a value, not a name
    const std::string near = nearestName(word, is_option ? options : commands);
    if (!near.empty()) return "; did you mean " + near + "?";
  }
  return "";
}

}  // namespace starcal::cli
