#include "starcal/frames.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/sky.hpp"
#include "starcal/wcs.hpp"

namespace starcal {
double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

namespace {

bool isImageFileName(const std::string& path) {
  const std::string ext = lowerExtension(path);
  for (const char* known : {".png", ".tif", ".tiff", ".fits", ".fit", ".jpg", ".jpeg"}) {
    if (ext == known) return true;
  }
  return false;
}

}  // namespace

SpotFinder SpotFinder::forSensor(const Sensor* sensor, CentroidMethod method, double threshold_sigma) {
  SpotFinder finder;
  const bool described = sensor && sensor->has_detector;
  if (described) finder.options = detectOptionsFor(*sensor, method);
  finder.options.method = method;
  finder.options.threshold_sigma = threshold_sigma;
  // A camera described by its geometry alone clips where its data say, not where a default
  // detector would.
  finder.saturation_from_data = !described;
  return finder;
}

SpotList SpotFinder::detect(const LoadedImage& image) const {
  DetectOptions with_saturation = options;
  if (saturation_from_data) with_saturation.saturation_adu = saturationLevelOf(image);
  SpotList spots = detectSpots(image, with_saturation);
  if (image.date) {
    spots.epoch_year = image.date->julian_year;
    spots.epoch_source = image.date->source;
    spots.time_utc = image.date->utc_iso;
  }
  return spots;
}

FrameStages FrameStages::forSensor(const Sensor& sensor, const StarCatalog& catalog, const FieldDatabases& databases,
                                   CentroidMethod method, double focal_tolerance) {
  return FrameStages{sensor,
                     catalog,
                     databases,
                     SpotFinder::forSensor(&sensor, method),
                     identifyOptionsFor(sensor.nominal, catalog, focal_tolerance),
                     sensor.nominal,
                     std::nullopt,
                     std::make_shared<const CatalogAtEpochs>(catalog),
                     SkyConditions{},
                     std::nullopt,
                     std::make_shared<const ObservedCatalogs>(),
                     std::nullopt};
}

SpotList FrameStages::detect(const LoadedImage& image) const { return spot_finder.detect(image); }

const StarCatalog& CatalogAtEpochs::at(double year) const {
  if (!catalog_.hasProperMotions()) return catalog_;
  const double epoch = rounded(year);
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = moved_[epoch];
  if (!slot) slot = std::make_unique<const StarCatalog>(catalog_.atEpoch(epoch));
  return *slot;
}

std::shared_ptr<const StarCatalog> ObservedCatalogs::at(const StarCatalog& at_epoch, const Observation& observation) const {
  const std::string key = toJson(observation).dump() + "@" + std::to_string(at_epoch.epochYear());
  const auto kept = [&]() -> std::shared_ptr<const StarCatalog> {
    for (const auto& [kept_key, catalog] : kept_) {
      if (kept_key == key) return catalog;
    }
    return nullptr;
  };
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto found = kept()) return found;
  }
  // Made outside the lock: other frames' catalogs are not held up by this one.
  auto made = std::make_shared<const StarCatalog>(observedCatalog(at_epoch, ObservedSky(observation)));
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto found = kept()) return found;  // another frame of this time made it meanwhile
  if (kept_.size() == kKept) kept_.erase(kept_.begin());
  kept_.emplace_back(key, made);
  return made;
}

std::optional<Observation> FrameStages::observationOf(const SpotList& spots) const {
  if (!sky.located()) return std::nullopt;
  Observation observation;
  observation.where = sky;
  if (time_utc) {
    observation.time_utc = *time_utc;
    observation.time_source = "given (--time)";
  } else if (!spots.time_utc.empty()) {
    observation.time_utc = spots.time_utc;
    observation.time_source = "image (" + spots.epoch_source + ", taken as UTC)";
  } else {
    return std::nullopt;
  }
  return observation;
}

Identification FrameStages::identifyWithHint(const SpotList& spots, const StarCatalog& sky_catalog) const {
  if (!hint) return starcal::identifyStars(spots, identify_camera, sky_catalog, databases, identify_options);
  Identification tracked = identifyTracking(spots, identify_camera, sky_catalog, *hint, identify_options);
  if (tracked.solved) return tracked;
  // A stale hint (a slew, a skipped frame, a wrong guess): from nothing, and said so.
  Identification id = starcal::identifyStars(spots, identify_camera, sky_catalog, databases, identify_options);
  id.mode = "lost_in_space";
  id.mode_note = "tracking failed: " + tracked.reason + "; searched lost in space";
  id.time_ms += tracked.time_ms;
  return id;
}

std::optional<AttitudeHint> TrackedSequence::next() const {
  if (!last_) return std::nullopt;
  Eigen::Matrix3d predicted = *last_;
  if (before_last_) {
    const Eigen::Matrix3d step = *last_ * before_last_->transpose();  // one frame's turn
    for (int k = 0; k <= missed_; ++k) predicted = step * predicted;
  }
  return AttitudeHint{attitudeFromCameraFromInertial(predicted), uncertainty_deg_, camera_};
}

void TrackedSequence::record(const Identification& id) {
  if (!id.solved) {
    if (++missed_ > kFramesCoasted) {
      last_.reset();
      before_last_.reset();
    }
    return;
  }
  // Two solutions with frames missed between them are no rate of one frame's step.
  before_last_ = missed_ == 0 ? last_ : std::nullopt;
  missed_ = 0;
  last_ = cameraFromInertial(id.attitude);
  camera_ = id.camera_estimate;
}

std::optional<double> FrameStages::epochOf(const SpotList& spots) const {
  if (epoch_year) return epoch_year;
  if (time_utc) return julianYearOfUtc(*time_utc);
  return spots.epoch_year;
}

RenderedFrame FrameStages::render(const Attitude& attitude, std::uint64_t seed, RenderOptions options) const {
  if (!options.sky) options.sky = observationOf(SpotList{});
  if (!options.sky) return renderFrame(sensor, catalog, attitude, seed, options);
  const std::optional<double> year = epochOf(SpotList{});
  return renderFrame(sensor, year && epochs ? epochs->at(*year) : catalog, attitude, seed, options);
}

Identification FrameStages::identifyStars(const SpotList& spots) const {
  const std::optional<double> year = epochOf(spots);
  const StarCatalog& moved = year && epochs ? epochs->at(*year) : catalog;
  const std::optional<Observation> observation = observationOf(spots);
  // Held while the frame is identified: the shared cache may let it go meanwhile.
  const std::shared_ptr<const StarCatalog> observed = observation ? this->observed->at(moved, *observation) : nullptr;
  const StarCatalog& sky_catalog = observed ? *observed : moved;
  Identification id = identifyWithHint(spots, sky_catalog);
  id.sky = observation;
  if (year) {
    id.epoch_year = CatalogAtEpochs::rounded(*year);
    id.epoch_source = (epoch_year ? "given (--epoch)" : time_utc ? "given (--time)" : "image (" + spots.epoch_source + ")") +
                      "; proper motions: " + catalog.properMotionSource();
  } else {
    id.epoch_year = 2000.0;
    id.epoch_source = "none: the image carries no date, J2000.0 assumed (give --epoch)";
  }
  return id;
}

FrameStages::Solution FrameStages::solve(const LoadedImage& image) const {
  Solution solution;
  solution.spots = detect(image);
  solution.identification = identifyStars(solution.spots);
  return solution;
}

LoadedImage loadedFromCounts(Image16 counts) {
  LoadedImage image;
  image.counts = std::move(counts);
  return image;
}

SimulatedFrame simulateFrame(const FrameStages& stages, const Attitude& attitude, std::uint64_t seed,
                             const SimulationOptions& options) {
  SimulatedFrame frame;
  StageClock clock;
  RenderedFrame rendered = stages.render(attitude, seed, options.render);
  const LoadedImage counts = loadedFromCounts(countsFromFrame(rendered));
  frame.truth = std::move(rendered.truth);
  frame.times.render_or_load_ms = clock.lap();
  frame.spots = stages.detect(counts);
  frame.times.detect_ms = clock.lap();
  if (!options.identify) return frame;
  if (options.perturbation) perturbSpots(frame.spots, *options.perturbation, options.perturbation_seed);
  clock.lap();  // the clutter is the evaluation's, not the identifier's time
  frame.identification = stages.identifyStars(frame.spots);
  frame.times.identify_ms = clock.lap();
  return frame;
}

std::vector<Attitude> randomAttitudes(int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Attitude> attitudes;
  for (int i = 0; i < count; ++i) attitudes.push_back(randomAttitude(rng));
  return attitudes;
}

std::vector<std::string> imagesIn(const std::string& dir) {
  if (const auto why = whyUnreachable(dir, "no such folder")) throw InputError(dir + ": " + *why);
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error)) throw InputError(dir + ": not a folder");
  // A folder that can be looked at but not listed (no read permission) is bad input too.
  const std::filesystem::directory_iterator entries(dir, error);
  if (error) throw InputError(dir + ": cannot list the folder (" + errnoInWords(error.value()) + ")");
  std::vector<std::string> images;
  for (const auto& entry : entries) {
    // A folder named like an image is no frame. A FIFO, device or socket named like one is kept:
    // loadImage refuses it at once, without opening it (reading one could wait for ever), so a
    // batch skips it with a line naming it, like any bad frame.
    std::error_code type_error;
    if (entry.is_directory(type_error)) continue;
    if (isImageFileName(entry.path().string())) images.push_back(entry.path().string());
  }
  std::sort(images.begin(), images.end());
  if (images.empty()) throw InputError(dir + ": holds no PNG, TIFF, FITS or JPEG images");
  return images;
}

void writeIdentificationFiles(const std::string& stem, const Identification& id, bool with_wcs, Durability durability) {
  if (id.solved && with_wcs) writeWcsFile(stem + ".wcs", id.camera_estimate, id.attitude, durability);
  writeJsonFile(stem + ".id.json", toJson(id), durability);
}

void refuseImageTooSmallForStars(const std::string& file, const ImageSize& size) {
  if (size.width_px >= kSmallestFrameSidePx && size.height_px >= kSmallestFrameSidePx) return;
  throw InputError(file + ": image of " + std::to_string(size.width_px) + "x" + std::to_string(size.height_px) +
                   " pixels is too small to hold stars (a thumbnail?); a frame is at least " + std::to_string(kSmallestFrameSidePx) +
                   " px a side");
}

LoadedImage loadFrame(const std::string& path) {
  LoadedImage loaded = loadImage(path);
  refuseImageTooSmallForStars(path, {loaded.image.width, loaded.image.height});
  return loaded;
}

FirstFrame firstFrameOf(const std::vector<std::string>& images) {
  if (images.empty()) throw InputError("no image given");
  for (std::size_t k = 0;; ++k) {
    try {
      return {images[k], loadFrame(images[k])};
    } catch (const InputError&) {
      if (k + 1 == images.size()) throw;
    }
  }
}

std::vector<ImageGroup> imagesBySize(const std::vector<std::string>& images) {
  std::map<ImageSize, std::vector<std::string>> by_size;
  std::vector<std::string> unreadable;  // or too small to hold stars: no camera of their own
  for (const std::string& path : images) {
    try {
      const ImageSize size = imageSize(path);
      refuseImageTooSmallForStars(path, size);
      by_size[size].push_back(path);
    } catch (const InputError&) {
      unreadable.push_back(path);
    }
  }
  std::vector<ImageGroup> groups;
  for (auto& [size, paths] : by_size) groups.push_back({size, std::move(paths)});
  std::stable_sort(groups.begin(), groups.end(), [](const ImageGroup& a, const ImageGroup& b) { return a.images.size() > b.images.size(); });
  if (groups.empty()) groups.push_back({});
  auto& largest = groups.front().images;
  largest.insert(largest.end(), unreadable.begin(), unreadable.end());
  std::sort(largest.begin(), largest.end());
  return groups;
}

std::string sizeLabel(const ImageSize& size) { return std::to_string(size.width_px) + "x" + std::to_string(size.height_px); }

std::string describeImageGroups(const std::vector<ImageGroup>& groups) {
  std::string text = std::to_string(groups.size()) + (groups.size() == 1 ? " camera: " : " cameras: ");
  for (std::size_t k = 0; k < groups.size(); ++k) {
    text += (k ? ", " : "") + sizeLabel(groups[k].size) + " (" + std::to_string(groups[k].images.size()) + (k ? ")" : " frames)");
  }
  return text;
}

std::vector<std::string> ignoredIn(const std::string& dir) {
  std::vector<std::string> ignored;
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error)) return ignored;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::error_code type_error;
    if (entry.is_directory(type_error)) {
      ignored.push_back(entry.path().string() + ": ignored: a folder");
    } else if (!isImageFileName(entry.path().string())) {
      ignored.push_back(entry.path().string() + ": ignored: not an image (PNG, TIFF, FITS or JPEG by its name)");
    }
  }
  std::sort(ignored.begin(), ignored.end());
  return ignored;
}

void checkSizeBelongsToSensor(int width_px, int height_px, const Sensor& sensor, const std::string& file,
                              const std::string& what) {
  if (width_px == sensor.nominal.width_px && height_px == sensor.nominal.height_px) return;
  throw InputError(file + ": " + what + " is " + std::to_string(width_px) + "x" + std::to_string(height_px) + " but the camera is " +
                   std::to_string(sensor.nominal.width_px) + "x" + std::to_string(sensor.nominal.height_px));
}

LoadedImage loadFrameFor(const std::string& path, const Sensor& sensor) {
  LoadedImage loaded = loadFrame(path);
  checkSizeBelongsToSensor(loaded.image.width, loaded.image.height, sensor, path, "image");
  return loaded;
}

int BatchOutcome::failed() const {
  return static_cast<int>(std::count_if(errors.begin(), errors.end(), [](const std::string& e) { return !e.empty(); }));
}

int BatchOutcome::interrupted() const { return static_cast<int>(std::count(not_begun.begin(), not_begun.end(), true)); }

BatchOutcome runBatch(int count, int threads, const std::function<void(int)>& work, const BatchHooks& hooks) {
  BatchOutcome outcome;
  outcome.errors.resize(count);
  outcome.not_begun.assign(count, false);
  std::mutex report_mutex;
  struct Running {
    const BatchHooks& hooks;
    explicit Running(const BatchHooks& h) : hooks(h) {
      if (hooks.running) hooks.running(true);
    }
    ~Running() {
      if (hooks.running) hooks.running(false);
    }
  } running(hooks);
  const auto skip = [&](int i, const std::string& error) {
    outcome.errors[i] = error;
    if (hooks.skipped) {
      const std::lock_guard<std::mutex> lock(report_mutex);
      hooks.skipped(error);
    }
  };
  parallelFor(count, threads, [&](int i) {
    if (hooks.stop_requested && hooks.stop_requested()) {
      outcome.not_begun[i] = true;
      return;
    }
    try {
      work(i);
    } catch (const OutputError& error) {
      // A full, over-quota or read-only file system would refuse every later frame too: the
      // batch ends here, with one error, rather than one per frame.
      if (error.refusesEveryWrite()) throw;
      skip(i, error.what());
    } catch (const InputError& error) {
      skip(i, error.what());
    }
    if (hooks.frame_done) hooks.frame_done();
  });
  return outcome;
}

}  // namespace starcal
