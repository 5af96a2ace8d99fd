#include "starcal/requests.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iterator>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/frames.hpp"
#include "starcal/json_io.hpp"
#include "starcal/run.hpp"
#include "starcal/run_folder.hpp"
#include "starcal/typed_values.hpp"

namespace starcal {
namespace {

template <std::size_t N>
void requireOneOf(const std::string& value, const char* const (&names)[N], const std::string& option) {
  if (std::none_of(std::begin(names), std::end(names), [&](const char* name) { return value == name; })) {
    std::string known;
    for (const char* name : names) known += (known.empty() ? "" : ", ") + std::string(name);
    throw UsageError(option + ": '" + value + "' is not one of " + known);
  }
}

void requireCentroidMethod(const std::string& method) {
  requireOneOf(method, kCentroidMethodNames, "--method");
}

void requireEpoch(const std::optional<double>& epoch_year) {
  if (epoch_year) requireWithin(*epoch_year, kEarliestEpochYear, kLatestEpochYear, "--epoch");
}

// --hot-pixels N and --no-hot-pixels say two things about one detector.
void requireHotPixelsGiven(bool hot_pixels, const Clutter& clutter) {
  if (!hot_pixels && clutter.hot_pixels) throw UsageError("--hot-pixels and --no-hot-pixels: give one");
}

}  // namespace

void requireFileOut(const std::string& path, const std::string& option) {
  std::error_code error;
  if (!path.empty() && std::filesystem::is_directory(path, error)) {
    throw InputError(path + ": " + option + " is a folder; it names the file to write");
  }
}

void RunOptions::validate() const {
  if (simulate()) requireWithin(frames, 1, kMostFramesInCampaign, "--frames");
  requireCentroidMethod(method);
  if (!simulate()) {
    requireWithin(100.0 * focal_tolerance, 100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance, "--focal-tolerance");
  }
  requireEpoch(epoch_year);
  if (simulate()) {
    sky.validateForRendering();
  } else {
    sky.validate();
  }
  if (track && simulate() && !pointing && !conditions.motion.sequence()) {
    throw UsageError("--track: random attitudes are no sequence: give --from-images (frames in name order), --pointing "
                     "or --interval-ms");
  }
  if (!simulate() && conditions.given()) {
    throw UsageError("--from-images: the images are as they were taken (the motion and clutter options are for rendered frames)");
  }
  if (simulate()) conditions.validate(renderedSensor());
  if (track && shard.count > 1) throw UsageError("--track and --shard: a sequence is tracked from its first frame, in one run");
  if (conditions.motion.sequence() && shard.count > 1) {
    throw UsageError("--interval-ms and --shard: a sequence is rendered from its first frame, in one run");
  }
  requireWithin(hint_deg, 0.01, kLargestHintUncertaintyDeg, "--hint-deg");
  if (!(shard.index >= 1 && shard.index <= shard.count)) throw UsageError("--shard: " + shard.label() + " is not K/N with 1 <= K <= N");
  if (resume && force) throw UsageError("--resume keeps a run's frames and --force removes them: give one");
}

void MergeRequest::validate() const {
  if (shards.empty()) throw UsageError("merge: give the shard folders");
  if (out.empty()) throw UsageError("merge: give --out");
}

RunResult mergeRequested(const MergeRequest& request) {
  request.validate();
  return mergeShards(request.shards, request.out, request.catalog, request.force, request.calibration, request.allow_disagreement);
}

void RenderRequest::validate() const {
  if (pointing.has_value() == (random > 0)) throw InputError("render: give exactly one of --pointing or --random");
  if (pointing) checkedPointing(pointing->ra_deg, pointing->dec_deg, pointing->roll_deg, "--pointing");
  requireWithin(frames, 1, kMostFramesPerCommand, "--frames");
  if (random > 0) requireWithin(random, 1, kMostFramesPerCommand, "--random");
  requireOneOf(format, kRenderFormats, "--format");
  sky.validateForRendering();
  if (pointing && sky.altitude_deg) throw UsageError("--altitude-deg and --pointing: give one");
  if (conditions.motion.sequence() && !pointing) throw UsageError("--interval-ms: a sequence starts at one --pointing");
  requireHotPixelsGiven(hot_pixels, conditions.clutter);
}

int framesRequested(const RenderRequest& request) { return request.random > 0 ? request.random : request.frames; }

BatchOutcome renderRequested(const RenderRequest& request, const BatchHooks& hooks) {
  request.validate();
  RenderJob job;
  const std::optional<Observation> ground = request.sky.where.site ? request.sky.everyFrame() : std::nullopt;
  const Sensor rendered = sensorInMotion(loadSensor(request.sensor), request.conditions.motion);
  request.conditions.validate(rendered);
  if (request.random > 0) {
    job.attitudes = ground ? groundTestAttitudes(request.random, request.seed, ObservedSky(*ground), request.sky.altitude_deg)
                           : randomAttitudes(request.random, request.seed);
  } else if (request.conditions.motion.sequence()) {
    job.attitudes = sequenceAttitudes(*request.pointing, rendered.angular_rate_deg_per_s, *request.conditions.motion.interval_s,
                                      request.frames);
  } else {
    job.attitudes = std::vector<Attitude>(request.frames, *request.pointing);
  }
  job.options.sky = request.sky.everyFrame();
  job.seed = request.seed;
  job.out = request.out;
  job.extension = "." + request.format;
  job.options.hot_pixels = request.hot_pixels;
  job.conditions = request.conditions;
  job.sensor_label = fileName(request.sensor);
  const StarCatalog catalog = catalogFor(request.catalog, rendered.nominal, defaultPatternCacheDir());
  // The observed sky of a time is that of the stars moved to its epoch.
  if (job.options.sky) return renderFrames(rendered, catalog.atEpoch(julianYearOfUtc(*request.sky.time_utc)), job, hooks);
  return renderFrames(rendered, catalog, job, hooks);
}

void DetectRequest::validate() const {
  if (images.empty()) throw UsageError("detect: give the images");
  camera.validate();
  requireCentroidMethod(method);
  requireWithin(threshold_sigma, kLowestDetectionThresholdSigma, kHighestDetectionThresholdSigma, "--threshold");
}

BatchOutcome detectRequested(const DetectRequest& request, const BatchHooks& hooks) {
  request.validate();
  std::optional<Sensor> sensor;
  // A field range is no camera yet: spots are found as for a camera known by its geometry.
  if (request.camera.givesCamera() && !request.camera.searchesField()) {
    const FirstFrame first = firstFrameOf(request.images);
    sensor = request.camera.resolve(first.image.image.width, first.image.image.height, defaultSensorPath(), first.path);
  }
  return detectImages(request.images, request.out, sensor, centroidMethodFromString(request.method), request.threshold_sigma, hooks);
}

void IdentifyRequest::validate() const {
  if (spot_files.empty()) throw UsageError("identify: give the spot files");
  camera.validate();
  requireWithin(100.0 * focal_tolerance, 100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance, "--focal-tolerance");
  requireEpoch(epoch_year);
  sky.validate();
  if (sky.altitude_deg) throw UsageError("--altitude-deg points rendered frames: identify takes the frames as they are");
  if (hint) {
    checkedPointing(hint->attitude.ra_deg, hint->attitude.dec_deg, hint->attitude.roll_deg, "--attitude-hint");
    requireWithin(hint->uncertainty_deg, 0.01, kLargestHintUncertaintyDeg, "--hint-deg");
  }
}

IdentifiedFiles identifyRequested(const IdentifyRequest& request, const Sensor& sensor, const BatchHooks& hooks) {
  request.validate();
  const std::string cache_dir = defaultPatternCacheDir();
  return identifySpotFiles(request.spot_files, sensor, catalogFor(request.catalog, sensor.nominal, cache_dir),
                           {request.out, request.focal_tolerance, cache_dir, request.epoch_year, request.sky, request.hint}, hooks);
}

void CalibrateRequest::validate() const {
  if (id_files.empty()) throw UsageError("calibrate: give the identification files");
  camera.validate();
  // The CLI's words for the one rule whose CalibrationOptions wording names no flag.
  if (options.held.bits & options.kept_free.bits) throw UsageError("--hold and --free name the same parameter");
  starcal::validate(options);
}

CalibrationResult calibrateRequested(const CalibrateRequest& request) {
  request.validate();
  requireFileOut(request.out);
  const std::vector<std::string> files = identificationFiles(request.id_files);
  const Identification first = loadIdentification(files.front());
  const std::optional<Sensor> identified_with = sensorOfIdentification(first);
  const CameraChoice& camera = request.camera;
  const Sensor sensor = camera.givesCamera() || camera.searchesField() || !identified_with
                            ? camera.resolve(first.width_px, first.height_px, defaultSensorPath(), files.front())
                            : *identified_with;
  CalibrateJob job;
  job.allow_mixed = request.allow_mixed;
  job.catalog_path = resolvedCatalogChoice(request.catalog, std::vector<Identification>{first});
  job.options = request.options;
  const CalibrationResult result =
      calibrateIdentificationFiles(files, sensor, catalogFor(job.catalog_path, sensor.nominal, defaultPatternCacheDir()), job);
  // Taken after the reading, which refuses a folder some writer holds, this one included, so
  // that the JSON and the YAML are of one calibration.
  const RunFolder writing(parentDirectory(request.out));
  writeJsonFile(request.out, toJson(result));
  writeOpenCvYaml(stripExtension(request.out) + ".yaml", result.camera);
  return result;
}

std::string calibrationText(const CalibrationResult& result) {
  char head[512];
  std::snprintf(head, sizeof head, "%s model, %s stars: %d frames, %d stars, %d pairs; %s; residual rms %.2f\" -> %.2f\"\n",
                toString(result.model).c_str(), toString(result.selection).c_str(), result.frames, result.stars, result.pairs,
                describeInPixels(result.camera).c_str(), result.rms_before_arcsec, result.rms_after_arcsec);
  std::string text = head;
  if (!result.note.empty()) text += "note: " + result.note + "\n";
  if (result.model_choice) text += describeModelChoice(result) + "\n";
  text += "sky: " + result.sky + "\n";
  return text + describeQuality(assessCalibration(result), result.camera);
}

void EvalDetectRequest::validate() const {
  requireWithin(frames, 1, kMostFramesPerCommand, "--random");
  requireCentroidMethod(method);
  requireFileOut(out);
  if (conditions.motion.sequence()) throw UsageError("eval-detect: its frames are at random attitudes (no --interval-ms)");
  requireHotPixelsGiven(hot_pixels, conditions.clutter);
}

DetectionCampaign evalDetectRequested(const EvalDetectRequest& request) {
  request.validate();
  RenderOptions render;
  render.hot_pixels = request.hot_pixels;
  render.clutter = request.conditions.clutter;
  const Sensor rendered = sensorInMotion(loadSensor(request.sensor), request.conditions.motion);
  request.conditions.validate(rendered);
  return evaluateDetectionCampaign(rendered, catalogFor(request.catalog, rendered.nominal, defaultPatternCacheDir()), request.frames,
                                   request.seed, centroidMethodFromString(request.method), render);
}

void EvalIdentifyRequest::validate() const {
  requireWithin(frames, 1, kMostFramesPerCommand, "--random");
  requireWithin(100.0 * focal_error, -100.0 * kLargestSimulatedFocalError, 100.0 * kLargestSimulatedFocalError, "--focal-error");
  requireWithin(perturbation.false_spots, 0, kMostFalseSpots, "--false-spots");
  requireWithin(perturbation.drop_fraction, 0.0, kLargestDropFraction, "--drop-fraction");
  requireFileOut(out);
  requireWithin(sequence_frames, 1, kMostSequenceFrames, "--sequence-frames");
  if (track && !conditions.motion.sequence()) throw UsageError("--track: give --interval-ms, the frames' spacing in a sequence");
  if (field_range && (track || focal_error != 0.0)) {
    throw UsageError("--fov-deg MIN:MAX: the frames are identified with no camera given; --track and --focal-error need one");
  }
  if (field_range) searchedLevels(*field_range, 1);  // a range narrower than identification supports, said before any frame
  requireWithin(hint_deg, 0.01, kLargestHintUncertaintyDeg, "--hint-deg");
  requireHotPixelsGiven(true, conditions.clutter);
}

IdentificationCampaign evalIdentifyRequested(const EvalIdentifyRequest& request) {
  request.validate();
  const Sensor loaded = loadSensor(request.sensor);
  const Sensor rendered = sensorInMotion(loaded, request.conditions.motion);
  request.conditions.validate(rendered);
  IdentificationConditions conditions;
  conditions.acquisition_exposure_s = loaded.photometry.exposure_s;
  conditions.focal_error = request.focal_error;
  conditions.perturbation = request.perturbation;
  conditions.rendered = request.conditions;
  conditions.sequence_frames = request.sequence_frames;
  if (request.track) conditions.hint_deg = request.hint_deg;
  conditions.field_range = request.field_range;
  conditions.catalog_choice = request.catalog;
  return evaluateIdentificationCampaign(rendered, catalogFor(request.catalog, rendered.nominal, defaultPatternCacheDir()),
                                        request.frames, request.seed, conditions);
}

void ExperimentRequest::validate() const {
  requireOneOf(name, kExperiments, "experiment");
  requireWithin(frames, 2, kMostExperimentFrames, "--frames");
  requireWithin(seeds, 1, kMostExperimentSeeds, "--seeds");
  if (deep_magnitude) requireWithin(*deep_magnitude, kShallowestDeepMagnitude, kDeepCatalogDepth, "--deep-magnitude");
  if (sky.given() && name != "ground") throw UsageError("experiment " + name + ": its sky has no atmosphere (--time and --site are for 'ground')");
  if (sky.altitude_deg) throw UsageError("experiment ground: it takes every altitude of its table (no --altitude-deg)");
  if (sky.where.velocity_kms) throw UsageError("experiment ground: a ground test has a --site, not a --velocity-kms");
  if (name == "ground") groundTestSky().validateForRendering();
}

SkyOptions ExperimentRequest::groundTestSky() const {
  if (sky.where.site || sky.time_utc) return sky;
  SkyOptions night = defaultGroundTestSky();
  const SkyConditions& air = sky.where;  // the air, when given, is kept for the default night
  night.where.pressure_hpa = air.pressure_hpa;
  night.where.temperature_c = air.temperature_c;
  night.where.relative_humidity = air.relative_humidity;
  night.where.wavelength_um = air.wavelength_um;
  night.where.ut1_minus_utc_s = air.ut1_minus_utc_s;
  return night;
}

}  // namespace starcal
