#include "cli_common.hpp"

#include <unistd.h>

#include <algorithm>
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

namespace starcal::cli {

void CameraFlags::add(CLI::App& app, const std::string& sensor_help) {
  auto* file = app.add_option("--sensor", sensor, sensor_help);
  auto* fov = app.add_option_function<std::string>(
                    "--fov-deg",
                    [this](const std::string& text) {
                      fov_range = fieldRangeFromString(text);
                      if (!fov_range) fov_deg = std::stod(text);
                    },
                    "Real camera: field of view across the width (deg), size from the data; or MIN:MAX to search it "
                    "(identify, run --from-images)")
                  ->check(fieldOfViewValidator());
  auto* focal = app.add_option("--focal-mm", focal_mm, "Real camera: focal length (mm), with --pitch-mm; size from the data")
                    ->check(CLI::Range(0.1, 1e5));
  auto* pitch = app.add_option("--pitch-mm", pitch_mm, "Real camera: pixel pitch (mm), with --focal-mm")->check(CLI::Range(1e-4, 1.0));
  fov->excludes(file)->excludes(focal);
  focal->excludes(file)->needs(pitch);
  pitch->needs(focal);
}

Sensor CameraFlags::resolve(int width_px, int height_px, const std::string& fallback, const std::string& what) const {
  if (fov_range) {
    throw UsageError("--fov-deg MIN:MAX searches the field for identify and run --from-images; give this command the camera "
                     "(--fov-deg W, --focal-mm F --pitch-mm P or --sensor FILE)");
  }
  if (fov_deg > 0.0) return sensorFromFieldOfView(width_px, height_px, fov_deg, what);
  if (focal_mm > 0.0) return sensorFromFocalLength(width_px, height_px, focal_mm, pitch_mm, what);
  if (!sensor.empty()) return loadSensor(sensor);
  Sensor preset = loadSensor(fallback);
  // The default camera is a rendering preset: data of another size are of another camera, and
  // identifying them with this one would be silently wrong.
  if (width_px > 0 && (width_px != preset.nominal.width_px || height_px != preset.nominal.height_px)) {
    throw UsageError(what + ": the data are " + std::to_string(width_px) + "x" + std::to_string(height_px) +
                     " px, not the default camera's (" + fileName(fallback) + ", " + std::to_string(preset.nominal.width_px) + "x" +
                     std::to_string(preset.nominal.height_px) + "): give the camera with --sensor FILE, --fov-deg W, or "
                     "--focal-mm F --pitch-mm P");
  }
  return preset;
}

Sensor CameraFlags::resolveBySearch(const std::vector<SpotList>& frames, const std::vector<std::string>& names,
                                    const std::string& catalog) const {
  const FieldSearch search(*fov_range, catalog, defaultPatternCacheDir());
  std::string reason;
  if (const auto searched = searchCamera(search, frames, "--fov-deg", &reason)) {
    searched_fov_deg_ = searched->found.width_deg;
    std::fprintf(stderr, "starcal: field of view %.3f deg across the width, searched in %g:%g on %s (%d fields tried)\n",
                 searched->found.width_deg, fov_range->min_deg, fov_range->max_deg, names[searched->frame].c_str(),
                 searched->found.rungs_tried);
    return searched->sensor;
  }
  char range[64];
  std::snprintf(range, sizeof range, "%g:%g", fov_range->min_deg, fov_range->max_deg);
  throw NoSolutionError("--fov-deg " + std::string(range) + ": no field of view in the range identifies any of the first " +
                        std::to_string(std::min<std::size_t>(frames.size(), kFieldSearchFrames)) + " frames (the last: " + reason + ")");
}

std::string CameraFlags::label(const std::string& fallback) const {
  char text[96];
  if (fov_range) {
    std::snprintf(text, sizeof text, "--fov-deg %g:%g (searched: %.3f)", fov_range->min_deg, fov_range->max_deg, searched_fov_deg_);
    return text;
  }
  if (fov_deg > 0.0) {
    std::snprintf(text, sizeof text, "--fov-deg %g", fov_deg);
    return text;
  }
  if (focal_mm > 0.0) {
    std::snprintf(text, sizeof text, "--focal-mm %g --pitch-mm %g", focal_mm, pitch_mm);
    return text;
  }
  return fileName(sensor.empty() ? fallback : sensor);
}

namespace {

// A parser's InputError as a CLI11 validator, so that a malformed value is a usage error
// (exit 2); the option's name is dropped from the message because CLI11 names it itself.
template <typename Parse>
CLI::Validator validatorFrom(Parse parse, std::string option, std::string description) {
  return CLI::Validator(
      [parse, option](std::string& text) -> std::string {
        try {
          parse(text);
          return "";
        } catch (const InputError& error) {
          const std::string message = error.what(), prefix = option + ": ";
          return message.rfind(prefix, 0) == 0 ? message.substr(prefix.size()) : message;
        }
      },
      std::move(description));
}

}  // namespace

CLI::Validator fieldOfViewValidator() {
  return validatorFrom(
      [](const std::string& text) {
        if (fieldRangeFromString(text)) return;
        char* end = nullptr;
        const double width = std::strtod(text.c_str(), &end);
        if (text.empty() || *end != '\0' || !(width >= 0.5 && width <= kWidestFieldOfViewDeg)) {
          char limit[32];
          std::snprintf(limit, sizeof limit, "%g", kWidestFieldOfViewDeg);
          throw InputError("--fov-deg: '" + text + "' is neither a field of view W nor a range MIN:MAX, in [0.5, " + limit + "] deg");
        }
      },
      "--fov-deg", "W or MIN:MAX");
}

CLI::Validator fieldRangeValidator() {
  return validatorFrom(
      [](const std::string& text) {
        if (!fieldRangeFromString(text)) throw InputError("--fov-deg: '" + text + "' is not a range MIN:MAX (deg)");
      },
      "--fov-deg", "MIN:MAX");
}

CLI::Validator pointingValidator() {
  return validatorFrom([](const std::string& text) { parsePointing(text); }, "--pointing", "RA,DEC,ROLL");
}

CLI::Validator seedValidator() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        const bool digits = !text.empty() && text.size() <= 19 && text.find_first_not_of("0123456789") == std::string::npos;
        return digits ? "" : "'" + text + "' is not a whole number from 0 to 9999999999999999999";
      },
      "SEED");
}

CLI::Validator positiveNumberValidator(const std::string& unit) {
  return CLI::Validator(
      [unit](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        const bool positive = !text.empty() && end == text.c_str() + text.size() && std::isfinite(value) && value > 0.0;
        return positive ? "" : "'" + text + "' must be a positive number (" + unit + ")";
      },
      "POSITIVE");
}

namespace {

// "05h35m21.7s" (units_per_degree 1/15) or "-05d18m04.0s"; with_sign puts + or - first.
std::string sexagesimal(double value, double units_per_degree, const char* marks, bool with_sign) {
  double rest = std::abs(value) * units_per_degree;
  const int whole = static_cast<int>(rest);
  rest = (rest - whole) * 60.0;
  const int minutes = static_cast<int>(rest);
  const double seconds = (rest - minutes) * 60.0;
  char text[48];
  std::snprintf(text, sizeof text, "%s%02d%c%02d%c%04.1f%c", with_sign ? (value < 0.0 ? "-" : "+") : "", whole, marks[0], minutes,
                marks[1], seconds, marks[2]);
  return text;
}

}  // namespace

std::string describeSolvedFrame(const Identification& id) {
  const std::string ra = sexagesimal(id.centre_ra_deg, 1.0 / 15.0, "hms", false);
  const std::string dec = sexagesimal(id.centre_dec_deg, 1.0, "dms", true);
  char text[256];
  std::snprintf(text, sizeof text,
                "centre RA %.4f deg (%s), Dec %+.4f deg (%s), roll %.2f deg, %.3f\"/px, %zu of %d predicted stars matched, "
                "P(chance) %.1e, residual %.2f px",
                id.centre_ra_deg, ra.c_str(), id.centre_dec_deg, dec.c_str(), id.attitude.roll_deg, id.pixel_scale_arcsec,
                id.matches.size(), id.predicted_stars, id.false_match_probability, id.residual_rms_px);
  return text;
}

// "quality: good; standard errors f_mm 0.15 px (0.8 um), ...; held: cx_mm, cy_mm" and warnings.
void printQuality(const CalibrationQuality& quality, const CameraModel& camera, const char* indent) {
  std::string errors;
  for (const auto& [name, px] : quality.standard_errors_px) {
    char text[96];
    if (name == "q1_at_corner") {
      std::snprintf(text, sizeof text, "%sq1 %.2g px at the corner", errors.empty() ? "" : ", ", px);
    } else if (camera.pitch_known) {
      std::snprintf(text, sizeof text, "%s%s %.2g px (%.2g um)", errors.empty() ? "" : ", ", name.c_str(), px, px * camera.pitch_mm * 1e3);
    } else {
      std::snprintf(text, sizeof text, "%s%s %.2g px", errors.empty() ? "" : ", ", name.c_str(), px);
    }
    errors += text;
  }
  std::string held;
  for (const auto& name : quality.held) held += (held.empty() ? "" : ", ") + name;
  std::printf("%squality: %s; standard errors %s; largest correlation %.3f (%s)%s%s\n", indent, quality.weak ? "weak" : "good",
              errors.c_str(), quality.largest_correlation, quality.most_correlated.c_str(), held.empty() ? "" : "; held: ",
              held.c_str());
  for (const auto& warning : quality.warnings) std::printf("%sWARNING: %s\n", indent, warning.c_str());
}

BatchHooks batchHooks(Progress& progress) {
  BatchHooks hooks;
  hooks.frame_done = [&progress] { progress.step(); };
  hooks.stop_requested = interruptRequested;
  hooks.running = deferInterrupts;
  hooks.skipped = [](const std::string& error) { std::fprintf(stderr, "starcal: error: %s (frame skipped)\n", error.c_str()); };
  return hooks;
}

void requireFileOut(const std::string& path, const std::string& option) {
  std::error_code error;
  if (!path.empty() && std::filesystem::is_directory(path, error)) {
    throw InputError(path + ": " + option + " is a folder; it names the file to write");
  }
}

CLI::Validator shardValidator() {
  return validatorFrom([](const std::string& text) { shardFromString(text); }, "--shard", "K/N");
}

CameraParameterSet parameterSetFromList(const std::string& text) { return parameterSetFromNames(splitCommaList(text)); }

CLI::Validator parameterListValidator(bool focal_allowed) {
  return CLI::Validator(
      [focal_allowed](std::string& text) -> std::string {
        try {
          const CameraParameterSet set = parameterSetFromList(text);
          if (!focal_allowed && set.has(CameraParameter::kFocal)) return "f cannot be held or freed: it is always fitted";
          return "";
        } catch (const UsageError& error) {
          return error.what();
        }
      },
      "PARAMS");
}

Attitude parsePointing(const std::string& text) { return pointingFromText(text, "--pointing"); }

Progress::Progress(std::string label, int total, bool quiet)
    : label_(std::move(label)), total_(total), quiet_(quiet), terminal_(::isatty(STDERR_FILENO) != 0) {}

void Progress::step() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++done_;
  if (quiet_ || total_ <= 0) return;
  const int percent = 100 * done_ / total_;
  if (terminal_) {
    if (percent == last_percent_) return;
    const int filled = percent / 4;
    std::fprintf(stderr, "\r%-10s [%s%s] %3d%% (%d/%d)", label_.c_str(), std::string(filled, '#').c_str(),
                 std::string(25 - filled, '.').c_str(), percent, done_, total_);
    std::fflush(stderr);
  } else if (percent / 25 != last_percent_ / 25 || done_ == total_) {
    std::fprintf(stderr, "%s: %d/%d\n", label_.c_str(), done_, total_);
  }
  last_percent_ = percent;
}

void Progress::finish() {
  if (!quiet_ && terminal_ && total_ > 0) std::fprintf(stderr, "\n");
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
