#pragma once
// The per-frame path, written once: render (or load) -> detect -> identify, and the batch runner
// that takes many frames through it (threads, skip a bad frame and report it, stop on request).
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "starcal/catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/identify_eval.hpp"
#include "starcal/image_io.hpp"
#include "starcal/render.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

// Milliseconds of wall clock since `start`.
double msSince(std::chrono::steady_clock::time_point start);

// The one clock of a frame's stages: each lap() ends the stage in hand and begins the next, so
// that the stages' times add up to the frame's.
class StageClock {
 public:
  StageClock() : last_(std::chrono::steady_clock::now()) {}
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last_).count();
    last_ = now;
    return ms;
  }

 private:
  std::chrono::steady_clock::time_point last_;
};

// Wall-clock milliseconds of each stage of one frame.
struct StageTimes {
  double render_or_load_ms = 0.0;  // including writing the frame and its truth, when written
  double detect_ms = 0.0;
  double identify_ms = 0.0;
};

// How the spots of a frame are found, the same through every command (run, detect, eval-real,
// the evaluations). A sensor that describes its detector (gain, saturation, PSF width: the
// rendered sensors) detects with those. A camera known by its geometry alone (--fov-deg,
// --focal-mm, a sensor file without "detector") or no camera at all detects with the defaults
// and the saturation level each image shows: nothing is assumed about a detector nobody described.
struct SpotFinder {
  DetectOptions options;
  bool saturation_from_data = true;
  // `sensor` may be null (no camera given).
  static SpotFinder forSensor(const Sensor* sensor, CentroidMethod method = CentroidMethod::kGaussianFit,
                              double threshold_sigma = DetectOptions{}.threshold_sigma);
  SpotList detect(const LoadedImage& image) const;
};

// A catalog moved by its stars' proper motions to each epoch frames ask for, made once per epoch
// (rounded to 0.1 year: 36 days of the fastest star's motion is 1") and shared between threads.
// A catalog without proper motions is the same at every epoch.
class CatalogAtEpochs {
 public:
  explicit CatalogAtEpochs(const StarCatalog& catalog) : catalog_(catalog) {}
  static double rounded(double year) { return std::round(year * 10.0) / 10.0; }
  const StarCatalog& at(double year) const;

 private:
  const StarCatalog& catalog_;
  mutable std::mutex mutex_;
  mutable std::map<double, std::unique_ptr<const StarCatalog>> moved_;
};

// The observed sky (sky.hpp) of the catalog at an epoch for the times frames ask for, shared
// between threads. Frames of one time (a rendered ground test) share one; frames each of its own
// time (real frames) make their own, and only the last few are kept (a catalog a time).
class ObservedCatalogs {
 public:
  std::shared_ptr<const StarCatalog> at(const StarCatalog& at_epoch, const Observation& observation) const;

 private:
  static constexpr std::size_t kKept = 4;
  mutable std::mutex mutex_;
  mutable std::vector<std::pair<std::string, std::shared_ptr<const StarCatalog>>> kept_;  // newest last
};

// Everything a frame goes through, set up once for a camera. `identify_camera` is the camera the
// identifier believes (the nominal one, or a deliberately wrong one in evaluations).
struct FrameStages {
  const Sensor& sensor;
  const StarCatalog& catalog;
  const FieldDatabases& databases;
  SpotFinder spot_finder;
  IdentifyOptions identify_options;
  CameraModel identify_camera;
  // The epoch (Julian year) every frame's catalog is moved to (--epoch); unset: each frame's own
  // date (its spots' epoch_year), else J2000.0, said so in the identification.
  std::optional<double> epoch_year;
  std::shared_ptr<const CatalogAtEpochs> epochs;  // made by forSensor; null: never moved
  // Where the camera is (--site, or --velocity-kms in space) and its air: located, each frame
  // with a time is identified against its observed sky. `time_utc` (--time) is every frame's
  // time; unset, each frame's own date (its spots' time_utc), else the frame has no sky.
  SkyConditions sky;
  std::optional<std::string> time_utc;
  std::shared_ptr<const ObservedCatalogs> observed = std::make_shared<const ObservedCatalogs>();
  // Tracking: where every frame is expected to look (a sequence sets it frame by frame from the
  // last solution): tried first, and lost in space when it is stale (Identification::mode).
  std::optional<AttitudeHint> hint;
  // The frame's time and place, when its sky can be computed.
  std::optional<Observation> observationOf(const SpotList& spots) const;
  // identifyStars against `sky_catalog` (the frame's epoch and sky), through the hint if any.
  Identification identifyWithHint(const SpotList& spots, const StarCatalog& sky_catalog) const;
  // The epoch (Julian year) the frame's catalog is moved to: --epoch, --time, the frame's date.
  std::optional<double> epochOf(const SpotList& spots) const;
  // A rendered frame: the catalog as before, or, given a time (--time) and a place, the observed
  // sky of that time at its epoch.
  RenderedFrame render(const Attitude& attitude, std::uint64_t seed, RenderOptions options = {}) const;

  // The usual set-up: the sensor's detection (SpotFinder::forSensor), identification for its
  // nominal camera known to `focal_tolerance`.
  static FrameStages forSensor(const Sensor& sensor, const StarCatalog& catalog, const FieldDatabases& databases,
                               CentroidMethod method, double focal_tolerance);
  SpotList detect(const LoadedImage& image) const;
  Identification identifyStars(const SpotList& spots) const;
  // detect then identifyStars: one frame from its pixels to its stars.
  struct Solution {
    SpotList spots;
    Identification identification;
  };
  Solution solve(const LoadedImage& image) const;
};

// The hints of a sequence of frames (run --track), taken in order: each frame hinted by the
// solution before it, moved on by the rotation between the two before it when both were solved
// (a constant rate); none until a frame is solved. A frame that is not identified leaves the
// hint coasting at that rate, for up to kFramesCoasted frames (a frame lost to a glint or a
// short exposure does not lose the sequence); after that, none until a frame is solved again.
class TrackedSequence {
 public:
  explicit TrackedSequence(double uncertainty_deg) : uncertainty_deg_(uncertainty_deg) {}
  std::optional<AttitudeHint> next() const;
  void record(const Identification& id);  // each frame's, in order


 private:
  static constexpr int kFramesCoasted = 50;
  double uncertainty_deg_;
  std::optional<Eigen::Matrix3d> last_, before_last_;  // camera from inertial
  int missed_ = 0;  // frames not identified since last_
  std::optional<CameraModel> camera_;                  // the last solution's camera estimate
};
// The hint uncertainty a sequence gives its frames unless told (--hint-deg): 100 ms frames of a
// camera turning at 10 deg/s, or a rate that changed by a few deg/s.
inline constexpr double kSequenceHintDeg = 2.0;

// A rendered frame's counts as detection takes them: like a 16-bit file's, without its type's
// noise floor (rendered noise is known to be above a count).
LoadedImage loadedFromCounts(Image16 counts);

// The focal tolerance the rendered-frame commands give the identifier: rendered frames come from
// a camera known to a few %, so +-10 % (real images take the user's --focal-tolerance).
inline constexpr double kRenderedFocalTolerance = 0.10;

// One rendered frame taken through every stage in memory.
struct SimulatedFrame {
  FrameTruth truth;
  SpotList spots;
  Identification identification;
  StageTimes times;
};
struct SimulationOptions {
  RenderOptions render;
  std::optional<SpotPerturbation> perturbation;  // applied to the spots before identification
  std::uint64_t perturbation_seed = 0;
  bool identify = true;  // false: render and detect only
};
SimulatedFrame simulateFrame(const FrameStages& stages, const Attitude& attitude, std::uint64_t seed,
                             const SimulationOptions& options = {});

// `count` random attitudes from `seed` (the same sequence for every command).
std::vector<Attitude> randomAttitudes(int count, std::uint64_t seed);

// The images of a folder (PNG, TIFF, FITS, JPEG), sorted; throws InputError when there are none.
std::vector<std::string> imagesIn(const std::string& dir);

// A frame's identification files as every door writes them (run, identify, eval-real
// --sidecars): `stem`.wcs when solved and `with_wcs` (a rendered frame not saved as an image gets
// none), then `stem`.id.json, last, so that a present .id.json means the frame's files are whole.
void writeIdentificationFiles(const std::string& stem, const Identification& id, bool with_wcs,
                              Durability durability = Durability::kSynced);

// An image narrower or lower than this holds no star field: a thumbnail or an icon saved beside
// the frames. It is no camera of its own, and never the one whose size a run takes; a frame of it
// is bad input naming it. (One spot's measuring window is up to 32 px a side, and a pattern
// needs four stars apart.)
inline constexpr int kSmallestFrameSidePx = 32;
// Throws InputError "<file>: image of 1x1 pixels is too small to hold stars (a thumbnail?) ..."
// for such an image.
void refuseImageTooSmallForStars(const std::string& file, const ImageSize& size);
// loadImage, refusing an image too small to hold stars: the image of every frame a command
// detects, whatever the door.
LoadedImage loadFrame(const std::string& path);
// The first of `images` that loads as a frame, and its path: the frame whose size a camera given
// by its field of view or focal length takes. A bad file or a thumbnail that sorts first is
// passed over here (its frame reports it later); when none loads, the last one's InputError.
struct FirstFrame {
  std::string path;
  LoadedImage image;
};
FirstFrame firstFrameOf(const std::vector<std::string>& images);

// Images by size, most frames first: frames of one camera share a size, so each group is one
// camera as far as a folder can tell. An image whose size cannot be read, or that is too small
// to hold stars, goes with the largest group, where the run reports it as a bad frame.
struct ImageGroup {
  ImageSize size;
  std::vector<std::string> images;
};
std::vector<ImageGroup> imagesBySize(const std::vector<std::string>& images);
// "3 cameras: 1280x960 (8 frames), 512x512 (3), 719x507 (1)"
std::string describeImageGroups(const std::vector<ImageGroup>& groups);
// "1280x960"
std::string sizeLabel(const ImageSize& size);
// What else the folder holds, which a run does not read: "<path>: ignored: <why>", sorted.
std::vector<std::string> ignoredIn(const std::string& dir);
// loadFrame for `sensor`, refusing a size that does not belong to it.
LoadedImage loadFrameFor(const std::string& path, const Sensor& sensor);
// Refuses an image (or spots, an identification of one: `what`) of another size than the
// sensor's detector: "<file>: <what> is WxH but the sensor is WxH".
void checkSizeBelongsToSensor(int width_px, int height_px, const Sensor& sensor, const std::string& file,
                              const std::string& what);

// Many independent frames on a few threads. A frame that throws InputError (or an OutputError of
// one file) is skipped and its error kept (and reported); once stop_requested() says so, frames
// not yet begun are left out. An OutputError of a file system that refuses every write ends the
// batch: no frame begins after it, and it is rethrown once the frames in hand have ended.
struct BatchHooks {
  std::function<void()> frame_done;                        // progress
  std::function<bool()> stop_requested;                    // interruption
  std::function<void(const std::string& error)> skipped;  // one line per skipped frame
  // Called with true before the first frame and false after the last (also on an exception):
  // the caller's interruption is deferred to frame boundaries only while frames run.
  std::function<void(bool running)> running;
};
struct BatchOutcome {
  std::vector<std::string> errors;  // per frame: empty when it was processed
  std::vector<char> not_begun;      // per frame: left out after a stop request (char: written from threads)
  int failed() const;
  int interrupted() const;
};
BatchOutcome runBatch(int count, int threads, const std::function<void(int frame)>& work, const BatchHooks& hooks = {});

}  // namespace starcal
