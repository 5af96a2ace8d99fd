#include "starcal/jobs.hpp"

#include <algorithm>
#include <chrono>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/wcs.hpp"

namespace starcal {

BatchOutcome renderFrames(const Sensor& sensor, const StarCatalog& catalog, const RenderJob& job, const BatchHooks& hooks) {
  createDirectories(job.out);
  return runBatch(static_cast<int>(job.attitudes.size()), defaultThreadCount(), [&](int i) {
    RenderedFrame frame = renderFrame(sensor, catalog, job.attitudes[i], frameSeed(job.seed, i), job.options);
    const std::string name = frameStem(i) + job.extension;
    frame.truth.image = name;
    frame.truth.sensor = job.sensor_label;
    writeImage16(joinPath(job.out, name), frame.width, frame.height, frame.adu);
    writeJsonFile(sidecarPath(job.out, name, ".truth.json"), toJson(frame.truth));
  }, hooks);
}

BatchOutcome detectImages(const std::vector<std::string>& images, const std::string& out, const std::optional<Sensor>& sensor,
                          const DetectOptions& options, const BatchHooks& hooks) {
  createDirectories(out);
  return runBatch(static_cast<int>(images.size()), defaultThreadCount(), [&](int i) {
    const LoadedImage image = sensor ? loadFrameFor(images[i], *sensor) : loadImage(images[i]);
    SpotList spots = detectFrame(image, options, !sensor || !sensor->has_detector);
    spots.image = images[i];
    writeJsonFile(sidecarPath(out, images[i], ".spots.json"), toJson(spots));
  }, hooks);
}

IdentifiedFiles identifySpotFiles(const std::vector<std::string>& spot_files, const Sensor& sensor, const StarCatalog& catalog,
                                  const IdentifyJob& job, const BatchHooks& hooks) {
  createDirectories(job.out);
  const FieldDatabases databases(catalog, sensor.nominal, job.focal_tolerance, job.cache_dir);
  const FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, job.focal_tolerance);
  std::vector<Identification> ids(spot_files.size());
  IdentifiedFiles result;
  result.batch = runBatch(static_cast<int>(spot_files.size()), defaultThreadCount(), [&](int i) {
    const SpotList spots = loadSpots(spot_files[i]);
    checkSizeBelongsToSensor(spots.width_px, spots.height_px, sensor, spot_files[i], "the spots' image");
    Identification& id = ids[i];
    id = stages.identifyStars(spots);
    id.spots_file = spot_files[i];
    // The WCS first: a present .id.json then means the frame's outputs are complete.
    if (id.solved) writeWcsFile(sidecarPath(job.out, spot_files[i], ".wcs"), id.camera_estimate, id.attitude);
    writeJsonFile(sidecarPath(job.out, spot_files[i], ".id.json"), toJson(id));
  }, hooks);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (!result.batch.errors[i].empty()) continue;
    result.solved += ids[i].solved;
    if (!ids[i].solved) result.not_identified.emplace_back(spot_files[i], ids[i].reason);
  }
  return result;
}

CalibrationResult calibrateIdentificationFiles(const std::vector<std::string>& id_files, const Sensor& sensor,
                                               const StarCatalog& catalog, const CalibrationOptions& options) {
  std::vector<Identification> ids;
  for (const auto& file : id_files) {
    ids.push_back(loadIdentification(file));
    checkSizeBelongsToSensor(ids.back().width_px, ids.back().height_px, sensor, file, "the identification's image");
  }
  try {
    return calibrate(calibrationFrames(ids, catalog), sensor.nominal, options);
  } catch (const NoSolutionError& error) {
    const std::string inputs =
        id_files.size() == 1 ? id_files[0] : id_files[0] + " and " + std::to_string(id_files.size() - 1) + " more";
    throw NoSolutionError(inputs + ": " + error.what());
  }
}

DetectionCampaign evaluateDetectionCampaign(const Sensor& sensor, const StarCatalog& catalog, int frames, std::uint64_t seed,
                                            CentroidMethod method, const RenderOptions& render) {
  const FieldDatabases no_databases(catalog, sensor.nominal, 0.10, "");  // built only when used: never here
  const FrameStages stages = FrameStages::forSensor(sensor, catalog, no_databases, method, 0.10);
  const auto attitudes = randomAttitudes(frames, seed);
  std::vector<FrameDetection> detections(frames);
  std::vector<double> detect_ms(frames);
  SimulationOptions options;
  options.render = render;
  options.identify = false;
  parallelFor(frames, defaultThreadCount(), [&](int i) {
    SimulatedFrame frame = simulateFrame(stages, attitudes[i], frameSeed(seed, i), options);
    detect_ms[i] = frame.times.detect_ms;
    detections[i] = {std::move(frame.truth), std::move(frame.spots)};
  });
  std::sort(detect_ms.begin(), detect_ms.end());
  return {evaluateDetection(detections), detect_ms[detect_ms.size() / 2]};
}

IdentificationCampaign evaluateIdentificationCampaign(const Sensor& sensor, const StarCatalog& catalog, int frames,
                                                      std::uint64_t seed, double focal_error,
                                                      const SpotPerturbation& perturbation) {
  CameraModel believed = sensor.nominal;
  believed.focal_mm *= 1.0 + focal_error;
  // What a user knows: the believed camera, to 10 %. The first database is timed (no cache).
  const FieldDatabases databases(catalog, believed, 0.10, "");
  const FrameStages stages{sensor, catalog, databases, detectOptionsFor(sensor, CentroidMethod::kGaussianFit),
                           identifyOptionsFor(believed, 0.10), believed};
  IdentificationCampaign campaign;
  const auto build_start = std::chrono::steady_clock::now();
  const PatternDatabase& database = databases.at(0);
  campaign.database_build_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - build_start).count();
  campaign.database_patterns = database.size();
  campaign.database_megabytes = database.memoryBytes() / 1e6;
  const auto attitudes = randomAttitudes(frames, seed);
  std::vector<FrameIdentification> results(frames);
  parallelFor(frames, defaultThreadCount(), [&](int i) {
    SimulationOptions options;
    options.perturbation = perturbation;
    options.perturbation_seed = frameSeed(seed ^ 0x5bd1e995ULL, i);
    SimulatedFrame frame = simulateFrame(stages, attitudes[i], frameSeed(seed, i), options);
    results[i] = {std::move(frame.truth), std::move(frame.identification)};
  });
  campaign.evaluation = evaluateIdentification(results);
  return campaign;
}

}  // namespace starcal
