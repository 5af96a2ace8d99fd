#pragma once
// Small helpers shared by the CLI subcommands.
#include <CLI/CLI.hpp>
#include <csignal>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/field_search.hpp"
#include "starcal/frames.hpp"
#include "starcal/sensor.hpp"

namespace starcal::cli {

// What --catalog says.
inline constexpr char kCatalogHelp[] =
    "Star catalog: auto (by the field: the bundled BSC where it fills the field, about 7 deg and wider; else the deep "
    "catalog from stellarium-data), bsc, deep, or a CSV file";

inline constexpr char kEpochHelp[] =
    "Year the frames were taken (e.g. 2026.96), for the stars' proper motions (default: each image's own EXIF or "
    "FITS date, else J2000.0)";

// Parses "RA,DEC,ROLL" in degrees; throws InputError naming the option.
Attitude parsePointing(const std::string& text);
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
CLI::Validator positiveNumberValidator(const std::string& unit);
// The camera: --sensor FILE, or a real camera by --fov-deg W (across the width) or by
// --focal-mm F with --pitch-mm P, its pixel count then read from the data (first image, spots
// or identification file).
// `--fov-deg MIN:MAX` (identify, run --from-images): a field not known; it is searched on the
// first frames (FieldSearch) and then used as if given.
struct CameraFlags {
  std::string sensor;
  double fov_deg = 0.0;
  std::optional<FieldRange> fov_range;
  double focal_mm = 0.0;
  double pitch_mm = 0.0;
  void add(CLI::App& app, const std::string& sensor_help);
  bool givesGeometry() const { return fov_deg > 0.0 || focal_mm > 0.0; }
  bool givesCamera() const { return givesGeometry() || !sensor.empty(); }
  bool searchesField() const { return fov_range.has_value(); }
  // The sensor for data of width x height px; `fallback` (a sensor file) when no flag was given.
  Sensor resolve(int width_px, int height_px, const std::string& fallback, const std::string& what) const;
  // With a field range: the field searched on these frames' spots in turn (the first that a
  // rung identifies gives it), as a camera known by that field; NoSolutionError when none does.
  Sensor resolveBySearch(const std::vector<SpotList>& frames, const std::vector<std::string>& names, const std::string& catalog) const;
  // What summary.json records as the sensor.
  std::string label(const std::string& fallback) const;

 private:
  mutable double searched_fov_deg_ = 0.0;
};

// Where a solved frame looks: "RA 83.8403 deg (05h35m21.7s), Dec -5.3011 deg (-05d18m04s), roll
// 12.31 deg, 20.61"/px, 24 of 30 predicted stars matched, P(chance) 3.6e-60, residual 0.18 px".
std::string describeSolvedFrame(const Identification& id);
// After "The following arguments were not expected": "; did you mean --from-images?" for the
// first unexpected word that is near a name the command knows (an option of the command given
// first, or a command), else "".
std::string suggestionFor(const CLI::App& app, int argc, char** argv);
// One line of a calibration's quality, then one line per warning.
void printQuality(const CalibrationQuality& quality, const CameraModel& camera, const char* indent);
// "cx,cy,q1" -> the camera parameters named; throws UsageError for an unknown name.
CameraParameterSet parameterSetFromList(const std::string& text);
// The same check as a CLI11 validator (f may not be held: it is what a calibration is for).
CLI::Validator parameterListValidator(bool focal_allowed);
// An --out that names a file must not be a folder: refused (InputError) before any work.
void requireFileOut(const std::string& path, const std::string& option = "--out");
// --shard K/N checked as a CLI11 validator, so that 3/2 is a usage error (exit 2).
CLI::Validator shardValidator();
// Thread-safe. Prints a progress line every so often (or a bar on a terminal) unless quiet.
class Progress {
 public:
  Progress(std::string label, int total, bool quiet);
  void step();
  void finish();

 private:
  std::string label_;
  int total_;
  int done_ = 0;
  bool quiet_;
  bool terminal_;
  int last_percent_ = -1;
  std::mutex mutex_;
};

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
BatchHooks batchHooks(Progress& progress);
// After a batch: when it was interrupted, says how far it got and gives exit 130.
std::optional<int> interruptedExit(const std::string& command, int done, int total);

}  // namespace starcal::cli
