#pragma once
// One request per single-stage command (`render`, `detect`, `identify`, `calibrate`,
// `eval-detect`, `eval-identify`, `experiment`): every default and every rule of the command,
// written once. The CLI maps its flags onto a request and Python its keyword arguments; neither
// holds a number or a rule of its own. `validate()` throws the user's message, naming the option
// (UsageError for a combination or a value outside its range, as the CLI's parser would).
// `run` and `merge` take RunOptions (run.hpp), `eval-real` RealEvalOptions (real_frames.hpp).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/camera_choice.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/jobs.hpp"

namespace starcal {

// Frames one command renders at most, and the years --epoch may name.
inline constexpr int kMostFramesPerCommand = 100000;
inline constexpr double kEarliestEpochYear = 1900.0, kLatestEpochYear = 2200.0;
// How far eval-identify may make the nominal focal length wrong (relative), how many false spots
// it may add and which fraction of the spots it may drop.
inline constexpr double kLargestSimulatedFocalError = 0.20;
inline constexpr int kMostFalseSpots = 1000;
inline constexpr double kLargestDropFraction = 0.9;


// The image formats `render` writes.
inline constexpr const char* kRenderFormats[] = {"png", "tif", "fits"};

struct RenderRequest {
  std::string sensor = defaultSensorPath();
  std::string catalog = kAutomaticCatalog;
  std::optional<Attitude> pointing;  // with `frames` frames there; or `random` random attitudes
  int frames = 1;
  int random = 0;
  std::uint64_t seed = 1;
  std::string out = "frames";
  std::string format = "png";
  bool hot_pixels = true;
  // A time and place: the observed sky (with a site and no pointing: a ground test's attitudes).
  SkyOptions sky;
  // The camera's motion (a sequence from --pointing, given an interval) and the clutter.
  RenderedConditions conditions;
  void validate() const;
};
// The frames rendered into `out`, each with its truth sidecar (renderFrames).
BatchOutcome renderRequested(const RenderRequest& request, const BatchHooks& hooks = {});
int framesRequested(const RenderRequest& request);

struct DetectRequest {
  std::vector<std::string> images;
  std::string out = ".";
  // Detection needs no camera; one given checks the images' size, and a sensor's detector section
  // (rendered frames) gives its gain, saturation and PSF width.
  CameraChoice camera;
  std::string method = toString(DetectOptions{}.method);
  double threshold_sigma = DetectOptions{}.threshold_sigma;
  void validate() const;
};
BatchOutcome detectRequested(const DetectRequest& request, const BatchHooks& hooks = {});

struct IdentifyRequest {
  std::vector<std::string> spot_files;
  CameraChoice camera;  // a field range is searched on the first spot files (cameraOfSpotFiles)
  std::string catalog = kAutomaticCatalog;
  std::string out = ".";
  double focal_tolerance = kDefaultFocalTolerance;  // relative
  std::optional<double> epoch_year;
  SkyOptions sky;  // each frame with a time is identified against its observed sky
  std::optional<AttitudeHint> hint;  // --attitude-hint, --hint-deg: tracking first, for every file
  void validate() const;
};
IdentifiedFiles identifyRequested(const IdentifyRequest& request, const Sensor& sensor, const BatchHooks& hooks = {});

struct CalibrateRequest {
  std::vector<std::string> id_files;  // files or folders of them
  CameraChoice camera;                // default: the camera the files were identified with
  std::string catalog = kAutomaticCatalog;
  CalibrationOptions options;
  std::string out = "calibration.json";  // the camera JSON; an OpenCV YAML beside it
  bool allow_mixed = false;
  void validate() const;
};
// The calibration of the files, written to `out` and its YAML under the folder's lock (one
// writer at a time: a run writing there, or another calibrate of the same out, is refused).
CalibrationResult calibrateRequested(const CalibrateRequest& request);
// "joint model, all stars: 3 frames, 120 stars, 7000 pairs; f ...; residual rms 9.1" -> 1.2"",
// then its note and its quality lines.
std::string calibrationText(const CalibrationResult& result);

struct EvalDetectRequest {
  std::string sensor = defaultSensorPath();
  std::string catalog = kAutomaticCatalog;
  std::string method = toString(DetectOptions{}.method);
  std::string out;  // the report as JSON, when given
  int frames = 200;
  std::uint64_t seed = 1;
  bool hot_pixels = true;
  RenderedConditions conditions;  // the camera's rate and exposure, the clutter (no sequence)
  void validate() const;
};
DetectionCampaign evalDetectRequested(const EvalDetectRequest& request);

struct EvalIdentifyRequest {
  std::string sensor = defaultSensorPath();
  std::string catalog = kAutomaticCatalog;
  std::string out;
  int frames = 1000;
  std::uint64_t seed = 1;
  double focal_error = 0.0;  // relative: the identifier believes a focal length wrong by this
  SpotPerturbation perturbation;
  // The camera's motion and the clutter. With an interval the frames are sequences of
  // `sequence_frames`, each from a random attitude; `track` identifies each frame of a sequence
  // from the one before (TrackedSequence), lost in space when that fails.
  RenderedConditions conditions;
  int sequence_frames = kDefaultSequenceFrames;
  bool track = false;
  double hint_deg = kSequenceHintDeg;
  // No field given (--fov-deg MIN:MAX): each frame searched over the range.
  std::optional<FieldRange> field_range;
  void validate() const;
};
IdentificationCampaign evalIdentifyRequested(const EvalIdentifyRequest& request);

struct ExperimentRequest {
  std::string name = "he2016";
  std::string sensor = defaultSensorPath();
  std::string catalog = kAutomaticCatalog;
  std::string out;  // empty: experiment-<name>
  int frames = 100, seeds = 5;
  std::uint64_t seed = 1;
  std::optional<double> deep_magnitude;
  // `ground`: the night's time, site and air (neither time nor site: defaultGroundTestSky's).
  SkyOptions sky;
  void validate() const;
  SkyOptions groundTestSky() const;
  std::string outFolder() const { return out.empty() ? "experiment-" + name : out; }
};
// Frames per run and seeds of Variant B at most; the shallowest deep catalog of the paper's computation.
inline constexpr int kMostExperimentFrames = 10000, kMostExperimentSeeds = 100;
inline constexpr double kShallowestDeepMagnitude = 6.0;
// The experiments there are.
inline constexpr const char* kExperiments[] = {"he2016", "decentering", "ground"};

// An --out that names a file must not be a folder: refused (InputError naming the option) before
// any work.
void requireFileOut(const std::string& path, const std::string& option = "--out");

}  // namespace starcal
