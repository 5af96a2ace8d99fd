#pragma once
// Small helpers shared by the CLI subcommands.
#include <CLI/CLI.hpp>
#include <csignal>
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/camera_choice.hpp"
#include "starcal/console.hpp"
#include "starcal/field_search.hpp"
#include "starcal/frames.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/sensor.hpp"

namespace starcal::cli {

// What --catalog says.
inline constexpr char kCatalogHelp[] =
    "Star catalog: auto (by the field: the bundled BSC where it fills the field, about 7 deg and wider; else the deep "
    "catalog from stellarium-data), bsc, deep, or a CSV file";

inline constexpr char kEpochHelp[] =
    "Year the frames were taken (e.g. 2026.96), for the stars' proper motions (default: each image's own EXIF or "
    "FITS date, else J2000.0)";

// The same check as a CLI11 validator, so that a malformed --pointing is a usage error (exit 2).
CLI::Validator pointingValidator();
// --fov-deg MIN:MAX as a CLI11 validator (a malformed range is a usage error, exit 2).
CLI::Validator fieldRangeValidator();
// --fov-deg W or MIN:MAX.
CLI::Validator fieldOfViewValidator();
// Seeds are whole numbers >= 0 (CLI11 would wrap -1 round to 18446744073709551615).
CLI::Validator seedValidator();
// A number that must be positive, its range said in words (CLI::PositiveNumber prints the
// largest double, 309 digits): "'-1' must be a positive number (mm)".
CLI::Validator positiveNumberValidator(const std::string& option, const std::string& unit);
// --sensor, --fov-deg (W, or MIN:MAX to search it), --focal-mm and --pitch-mm onto `camera`,
// their exclusions and ranges the library's (CameraChoice).
void addCameraOptions(CLI::App& app, CameraChoice& camera, const std::string& sensor_help);
// --method, one of the centroid methods.
CLI::Option* addMethodOption(CLI::App& app, std::string& method);

// --time, --site, the air (--pressure-hpa, --temperature-c, --humidity, --wavelength-um), --dut1-s
// and --velocity-kms onto `sky`, with --altitude-deg where frames are rendered: the time and
// place of a command's frames. apply() translates the texts once the command line is parsed.
struct SkyFlags {
  std::string site, velocity;
  void add(CLI::App& app, SkyOptions& sky, bool rendering);
  void apply(SkyOptions& sky) const;
};
// --rate-deg-s WX,WY,WZ and --exposure-ms (with --interval-ms where frames make a sequence), and
// --hot-pixels N, --cosmic-rays N, --stray-light F: how rendered frames are taken. apply()
// translates them once the command line is parsed (ms to s, the texts to numbers).
struct RenderedFlags {
  std::string rate;
  std::optional<double> exposure_ms, interval_ms;
  std::optional<int> hot_pixels;
  void add(CLI::App& app, RenderedConditions& conditions, bool sequences);
  void apply(RenderedConditions& conditions) const;
};

// --sky-model observed|catalog onto `model` (a command that calibrates).
void addSkyModelOption(CLI::App& app, std::string& model);

// After "The following arguments were not expected": "; did you mean --from-images?" for the
// first unexpected word that is near a name the command knows (an option of the command given
// first, or a command), else "".
std::string suggestionFor(const CLI::App& app, int argc, char** argv);
// --hold/--free "cx,cy,q1": names the calibration knows, never f (it is what is calibrated).
CLI::Validator adjustableParametersValidator();
// --shard K/N checked as a CLI11 validator, so that 3/2 is a usage error (exit 2).
CLI::Validator shardValidator();
// SIGINT and SIGTERM for every command (installed once, before any library's initialisers: see
// main.cpp). Outside a batch of frames they end the process at once with exit 130: every file is
// written to a temporary and renamed, so nothing is left half written (a run's leftover
// temporaries are removed by --resume). While a batch runs (batchHooks) they only raise a flag:
// the frames in hand finish, no new one begins, and the command reports what is complete and
// exits 130. (The flags are the one piece of process-wide state: a signal handler can reach
// nothing else.) Async-signal-safe, so that it may run before libc's and C++'s initialisers.
void installInterruptHandler();
bool interruptRequested();
// true: a signal only raises the flag (batchHooks sets it while frames run).
void deferInterrupts(bool deferred);
inline constexpr int kInterruptedExitCode = 130;

// Progress and interruption of a batch, and one "frame skipped" line per frame that failed.
BatchHooks batchHooks(ProgressLine& progress);
// After a batch: when it was interrupted, says how far it got and gives exit 130.
std::optional<int> interruptedExit(const std::string& command, int done, int total);

}  // namespace starcal::cli
