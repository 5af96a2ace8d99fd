#pragma once
// The jobs behind the single-stage commands: each takes files (or renders frames), runs one
// stage through the per-frame path of frames.hpp, and writes its sidecars atomically.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/catalog.hpp"
#include "starcal/detect_eval.hpp"
#include "starcal/field_search.hpp"
#include "starcal/frames.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/sensor.hpp"

namespace starcal {

// `starcal render`: every attitude (frame i with frameSeed(seed, i)) to out/frame_NNNN<extension>
// and its truth sidecar frame_NNNN.truth.json. `sensor_label` is what the truth records.
struct RenderJob {
  std::vector<Attitude> attitudes;
  std::uint64_t seed = 1;
  std::string out;
  std::string extension = ".png";
  RenderOptions options;
  RenderedConditions conditions;  // each frame's clutter and time in its sequence
  std::string sensor_label;
};
BatchOutcome renderFrames(const Sensor& sensor, const StarCatalog& catalog, const RenderJob& job, const BatchHooks& hooks = {});

// `starcal detect`: <out>/<frame>.spots.json for each image, detected by SpotFinder::forSensor
// (the same detection as every other command); with a sensor, an image of another size is refused.
BatchOutcome detectImages(const std::vector<std::string>& images, const std::string& out, const std::optional<Sensor>& sensor,
                          CentroidMethod method, double threshold_sigma, const BatchHooks& hooks = {});

// `starcal identify`: <out>/<frame>.id.json (and .wcs when solved) for each spot file.
struct IdentifyJob {
  std::string out;
  double focal_tolerance = kDefaultFocalTolerance;
  std::string cache_dir;
  std::optional<double> epoch_year;  // --epoch: every frame's; unset: each frame's own date
  SkyOptions sky;                    // the frames' place (and --time): their observed sky
  std::optional<AttitudeHint> hint;  // --attitude-hint: tracking first
};
struct IdentifiedFiles {
  BatchOutcome batch;
  int solved = 0;
  std::vector<std::pair<std::string, std::string>> not_identified;  // spot file, reason
  std::vector<std::pair<std::string, Identification>> solved_frames;  // spot file, its identification
};
IdentifiedFiles identifySpotFiles(const std::vector<std::string>& spot_files, const Sensor& sensor, const StarCatalog& catalog,
                                  const IdentifyJob& job, const BatchHooks& hooks = {});

// One calibration is of one camera: refuses (InputError, naming labels[k] and the first
// identification's label, then `hint`) identifications made with different nominal cameras.
void refuseMixedCameras(const std::vector<std::string>& labels, const std::vector<Identification>& ids,
                        const std::string& hint);

// `starcal calibrate`: the identifications of `id_files`. Refused (InputError) when one belongs
// to another image size than the sensor's, and, unless `allow_mixed`, when they were identified
// with different cameras or come from the folders of different runs (run.json): one calibration
// is of one camera. A NoSolutionError names the files.
struct CalibrateJob {
  CalibrationOptions options;
  bool allow_mixed = false;
  std::string catalog_path;  // compared by content with the catalog a run folder recorded
};
// The identification files named, a folder standing for every <frame>.id.json in it (sorted): a
// whole run's folder can be calibrated without listing 100 000 files on a command line.
std::vector<std::string> identificationFiles(const std::vector<std::string>& files_or_folders);
// The calibration of identifications in memory, each named by labels[k] (its file, or Python's
// "solutions[k]"), with the policy of every command (calibrateWithPolicy): refused
// (NoSolutionError) when none was identified, naming the first three and their reasons; a fit
// the data do not determine names the inputs. Every door calibrates through it.
CalibrationResult calibrateIdentifications(const std::vector<Identification>& ids, const std::vector<std::string>& labels,
                                           const CameraModel& nominal, const StarCatalog& catalog, const CalibrationOptions& options);
CalibrationResult calibrateIdentificationFiles(const std::vector<std::string>& id_files, const Sensor& sensor,
                                               const StarCatalog& catalog, const CalibrateJob& job);
// The camera the identifications were made with, as a sensor of geometry alone; empty when the
// files do not record it.
std::optional<Sensor> sensorOfIdentification(const Identification& id);

// `starcal eval-detect`: rendered frames at random attitudes, detected in memory, against truth.
struct DetectionCampaign {
  DetectionEvaluation evaluation;
  double detect_ms_median = 0.0;
  std::string method;
  std::uint64_t seed = 0;
};
nlohmann::json toJson(const DetectionCampaign& campaign);  // the evaluation with its conditions
DetectionCampaign evaluateDetectionCampaign(const Sensor& sensor, const StarCatalog& catalog, int frames, std::uint64_t seed,
                                            CentroidMethod method, const RenderOptions& render);

// `starcal eval-identify`: the same through identification, the identifier believing a camera
// whose focal length is wrong by `focal_error` (relative), the spots perturbed as asked, the
// frames rendered under `rendered` (motion, clutter). With an interval the frames are sequences
// of `sequence_frames` from random attitudes; with `hint_deg` each frame of a sequence is
// tracked from the one before (TrackedSequence), lost in space when that fails; its first frame
// is tracked from an acquisition: two frames, one and two intervals before it, taken at
// `acquisition_exposure_s` (the sensor's own exposure) and identified lost in space, as a tracker
// acquires its attitude and rate before it tracks.
inline constexpr int kDefaultSequenceFrames = 100, kMostSequenceFrames = 100000;
struct IdentificationConditions {
  double focal_error = 0.0;
  SpotPerturbation perturbation;
  RenderedConditions rendered;
  int sequence_frames = kDefaultSequenceFrames;
  std::optional<double> hint_deg;
  std::optional<double> acquisition_exposure_s;  // unset: the sequence's
  // No field given: each frame identified by the multiscale search of this range (FieldSearch),
  // with the catalogs `catalog_choice` names, as `run --from-images` with no camera does.
  std::optional<FieldRange> field_range;
  std::string catalog_choice = kAutomaticCatalog;
};
struct IdentificationCampaign {
  IdentifyEvaluation evaluation;
  std::size_t database_patterns = 0;
  double database_megabytes = 0.0, database_build_ms = 0.0;
  std::uint64_t seed = 0;
  IdentificationConditions conditions;
  Eigen::Vector3d rate_deg_per_s = Eigen::Vector3d::Zero();  // the rendered camera's, and its exposure
  double exposure_s = 0.0;
  // Frames identified by tracking, and the median identify time of those and of the frames
  // searched lost in space (a tracked campaign; the frames that fell back included).
  int tracked_frames = 0;
  int acquired_sequences = 0, sequences = 0;
  double tracking_ms_median = 0.0, lost_in_space_ms_median = 0.0;
  double spots_per_frame_median = 0.0, rejected_per_frame_mean = 0.0;
  // Frames by the stars detection found on them (spots within 2 px of a truth star), and how
  // many of each were solved with every match right: how identification fares as signal fails.
  struct StarsBin {
    int fewest = 0, most = 0, frames = 0, solved = 0;
  };
  std::vector<StarsBin> by_detected_stars;
};
nlohmann::json toJson(const IdentificationCampaign& campaign);  // the evaluation with its conditions
// "sequences of 100 frames at (0, 1, 0) deg/s, 100 ms exposures, 100 ms apart; tracked: ..."
std::string conditionsText(const IdentificationCampaign& campaign);
// The seed of frame i's false and dropped spots in a campaign of `seed` (frame i renders with
// frameSeed(seed, i)): one frame of a campaign can be simulated again alone.
std::uint64_t perturbationSeed(std::uint64_t seed, int frame_index);
IdentificationCampaign evaluateIdentificationCampaign(const Sensor& sensor, const StarCatalog& catalog, int frames,
                                                      std::uint64_t seed, const IdentificationConditions& conditions);

}  // namespace starcal
