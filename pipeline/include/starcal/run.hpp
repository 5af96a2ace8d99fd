#pragma once
// `starcal run`: render (or load) -> detect -> identify -> calibrate into one folder that belongs
// to one run (run.json), with per-frame failure handling, interruption and --resume.
//
// Files: per frame <frame>.png (rendered), .truth.json, .spots.json, .wcs (solved), .id.json
// (written last: present means the frame is complete); per fit calibration_<model>_<selection>
// .json/.yaml; summary.json (what the data determine, identical on a resumed run); timings.json.
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/calibrations.hpp"
#include "starcal/catalog.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/frame_table.hpp"
#include "starcal/frames.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/run_folder.hpp"
#include "starcal/sensor.hpp"

namespace starcal {

// Which rendered frames are written as images (all are detected, from memory).
enum class SaveFrames { kAll, kFirst, kNone };
SaveFrames saveFramesFromString(const std::string& name);  // "all", "first", "none"; throws InputError
std::string toString(SaveFrames save);

// Shard K of N (K from 1): the K-th of N disjoint, consecutive ranges of the run's frames, with
// the frame indices, attitudes and seeds the whole run would give them.
struct Shard {
  int index = 1, count = 1;
  int begin(int frames) const { return static_cast<int>(static_cast<long>(index - 1) * frames / count); }
  int end(int frames) const { return static_cast<int>(static_cast<long>(index) * frames / count); }
  std::string label() const { return std::to_string(index) + "/" + std::to_string(count); }
};
Shard shardFromString(const std::string& text);  // "K/N"; throws InputError

// A run (or one shard of it) holds its frames' results in memory: at most this many frames; a
// campaign of more is split into shards (--frames up to kMostFramesInCampaign).
inline constexpr int kMostFramesInOneRun = 100000;
inline constexpr int kMostFramesInCampaign = 10000000;

struct RunOptions {
  Sensor sensor;
  std::string sensor_label;  // what run.json and summary.json record as the sensor
  std::string catalog = defaultCatalogPath();
  int frames = 100;
  std::uint64_t seed = 1;
  std::optional<Attitude> pointing;  // fixed pointing; random attitudes otherwise
  std::string method = toString(DetectOptions{}.method);
  std::string out = "starcal-out";
  std::string from_images;        // detect -> identify -> calibrate on these images instead of rendering
  // A folder of several cameras (sizes): this run takes only the images of this size, one camera.
  std::optional<ImageSize> image_size;
  double focal_tolerance = kDefaultFocalTolerance;  // --from-images: how far the nominal focal length may be off
  std::optional<double> epoch_year;  // --epoch: every frame's; unset: each image's own date
  // The frames' time and place (--time, --site, ...): rendered, a ground test of the observed
  // sky; either way identified and calibrated against it.
  SkyOptions sky;
  // --track: the frames are a sequence, taken in order on one thread, each hinted by the
  // solution before it (TrackedSequence) within hint_deg; lost in space when the hint is stale.
  bool track = false;
  double hint_deg = kSequenceHintDeg;
  // Rendered frames: the camera's motion (--rate-deg-s, --exposure-ms; with --interval-ms the
  // frames are one sequence, from --pointing or a random attitude) and the clutter.
  RenderedConditions conditions;
  Sensor renderedSensor() const { return sensorInMotion(sensor, conditions.motion); }
  std::string cache_dir;          // pattern databases ("" for none)
  bool resume = false;
  bool force = false;  // empty a non-empty `out` that holds another run's (or no run's) outputs first
  std::optional<SaveFrames> save_frames;  // default: every frame up to 100 frames, else the first
  Shard shard;
  bool simulate() const { return from_images.empty(); }
  // The run's rules, naming the option (UsageError): frames, method, focal tolerance, epoch and
  // shard in their ranges, --resume and --force apart. runPipeline checks them first.
  void validate() const;
  SaveFrames framesToSave() const { return save_frames.value_or(frames <= 100 ? SaveFrames::kAll : SaveFrames::kFirst); }
};

// The images a run from --from-images takes, in order: the folder's, or those of image_size.
std::vector<std::string> runImages(const RunOptions& options);
// A folder of frames of several sizes holds several cameras, and one calibration is of one
// camera: refused (UsageError naming the sizes and what to do) unless each camera's field is
// searched (--fov-deg MIN:MAX), and then each gets a run of its own, in cameraRunFolder.
void requireOneCameraUnlessSearched(const std::string& folder, const std::vector<ImageGroup>& groups, bool field_searched);
std::string cameraRunFolder(const std::string& out, const ImageSize& size);  // OUT/1280x960

struct FrameRecord {
  int index = 0;      // in the whole run (its seed and name), whichever shard holds it
  std::string image;  // path of the frame (rendered frames: also when it is not written)
  bool processed = false;
  bool from_earlier_run = false;  // taken whole from an interrupted run (--resume)
  std::optional<FrameTruth> truth;
  SpotList spots;
  Identification id;
  StageTimes times;
};

struct FrameNote {
  std::string image;  // file name
  std::string text;   // the error or the reason it was not identified
  IdentifyFailure kind = IdentifyFailure::kNone;  // not identified: the kind of the reason
};

// summary.json: only what the data determine, so that a resumed run reproduces it exactly.
struct RunSummary {
  int frames = 0;
  std::vector<FrameNote> failures;        // frames that could not be processed
  int frames_identified = 0;
  std::vector<FrameNote> not_identified;  // processed, not identified, with the reason
  std::string sensor;
  std::uint64_t seed = 0;
  std::string centroid_method;
  std::vector<CalibrationOutcome> calibrations;
  std::optional<CameraModel> truth_camera;  // rendered runs: errors against it are reported
  // Rendered runs only:
  std::optional<DetectionEvaluation> detection;
  std::optional<IdentifyEvaluation> identification;
  double residual_rms_true_camera_arcsec = 0.0;
  // A merge that combined its shards' fits instead of fitting again: how many (0: fitted).
  int calibrations_combined_from_shards = 0;
  // A shard's (--shard K/N): what ties its summary.json to its folder for `merge --combine`,
  // the checksums (fileChecksum) of its run.json and of its frames.csv.
  struct ShardRecord {
    std::string label;  // "2/4"
    std::string run_json_checksum, frames_csv_checksum;
  };
  std::optional<ShardRecord> shard;
  // Runs from images: where each identified frame points, in frame order (frames.csv holds the
  // same for every run; a rendered campaign's summary would grow with its millions of frames).
  struct Pointing {
    std::string image;
    int matched_stars = 0;
    FramePointing pointing;
  };
  std::vector<Pointing> pointings;
};
nlohmann::json toJson(const RunSummary& summary);
// The reason most frames were not identified for (the first full text of the most common kind),
// "(and others)" when there were other kinds too.
std::string mostCommonReason(const std::vector<FrameNote>& not_identified);

// timings.json. Each stage is timed per frame by the wall clock and summed over frames that run
// `threads` at a time: not CPU time, which the process measures itself.
struct RunTimings {
  double render_or_load_and_write_s = 0.0, detect_s = 0.0, identify_s = 0.0, calibrate_s = 0.0;
  double wall_s = 0.0, process_cpu_s = 0.0;
  int frames_taken_from_an_earlier_run = 0;
  int threads = 1;
};
nlohmann::json toJson(const RunTimings& timings);

struct RunResult {
  RunResult(Sensor run_sensor, StarCatalog run_catalog, bool simulated)
      : sensor(std::move(run_sensor)), catalog(std::move(run_catalog)), simulate(simulated) {}
  Sensor sensor;
  StarCatalog catalog;
  bool simulate = true;
  std::vector<FrameRecord> frames;
  int interrupted = 0;   // frames not begun after a stop request
  bool stopped = false;  // a stop was requested while the frames ran: nothing past them is written
  RunSummary summary;
  RunTimings timings;
  std::vector<CalibrationFrame> calibration_frames;
  std::vector<FrameTableRow> frame_table;  // frames.csv
  std::chrono::steady_clock::time_point started;
  // The output folder, locked for this run until the result is destroyed (the caller writes the
  // report and timings.json into it first).
  std::shared_ptr<RunFolder> folder;
  const CalibrationResult* joint() const;  // the recommended calibration, when determined
};

// The first way `asked` differs from `stored` (two run.json contents), in words; empty when equal.
std::string firstDifference(const nlohmann::json& stored, const nlohmann::json& asked);

// Does the run up to and including summary.json and the calibration files; the caller stops the
// clock (so the report and timings.json give the same times), adds files (the report), then
// writes timings.json. Throws InputError for a folder that
// is not this run's (naming the first difference) and for unreadable inputs.
RunResult runPipeline(const RunOptions& options, const BatchHooks& hooks = {});
void stopTheClock(RunResult& result);  // wall and CPU time up to now
void writeTimings(const RunResult& result, const std::string& out);

// How `merge` makes the calibrations. Fitting again from every frame gives exactly what one run
// of the same frames gives (byte for byte), at a cost that grows with the frames (about 3.5 ms a
// frame of 70 stars on this machine); combining the shards' own fits through their normal
// equations costs nothing per frame and agrees to a small fraction of a standard error. The
// identification and detection statistics are exact either way.
enum class MergeCalibration { kAutomatic, kRefit, kCombine };
// kAutomatic fits again up to this many frames in all, and combines beyond.
inline constexpr int kRefitFramesAtMost = 10000;

// `starcal merge`: the shards 1/N..N/N of one run (each complete, in its own folder) combined
// into `out` as if one run had made them: summary.json, frames.csv, the calibrations, run.json
// (the shards' identity without the shard); the frames stay in the shard folders. The caller
// adds the report and writes the timings, as after runPipeline. Throws InputError naming a
// folder that is not a shard of the same run, a missing or repeated shard, or an incomplete one.
// Combining checks what it reads of each shard (its summary.json its own, its counts, its fits'
// information matrices) and refuses shards whose fits disagree beyond chance
// (disagreesBeyondChance), unless allow_disagreement, which makes those calibrations weak.
RunResult mergeShards(const std::vector<std::string>& shard_dirs, const std::string& out, const std::string& catalog, bool force,
                      MergeCalibration calibration = MergeCalibration::kAutomatic, bool allow_disagreement = false);
// The same as one request, as `starcal merge` is given it.
struct MergeRequest {
  std::vector<std::string> shards;
  std::string out;
  std::string catalog = kAutomaticCatalog;  // the one the shards name
  bool force = false;
  MergeCalibration calibration = MergeCalibration::kAutomatic;
  bool allow_disagreement = false;
  void validate() const;  // shards and out given (UsageError)
};
RunResult mergeRequested(const MergeRequest& request);

}  // namespace starcal
