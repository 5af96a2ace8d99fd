#include "starcal/jobs.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/run.hpp"
#include "starcal/run_folder.hpp"
#include "starcal/run_record.hpp"
#include "starcal/wcs.hpp"

namespace starcal {

BatchOutcome renderFrames(const Sensor& sensor, const StarCatalog& catalog, const RenderJob& job, const BatchHooks& hooks) {
  createDirectories(job.out);
  return runBatch(static_cast<int>(job.attitudes.size()), defaultThreadCount(), [&](int i) {
    RenderedFrame frame = renderFrame(sensor, catalog, job.attitudes[i], frameSeed(job.seed, i), job.conditions.optionsOfFrame(job.options, i));
    const std::string name = frameStem(i) + job.extension;
    frame.truth.image = name;
    frame.truth.sensor = job.sensor_label;
    writeImage16(joinPath(job.out, name), frame.width, frame.height, frame.adu);
    writeJsonFile(sidecarPath(job.out, name, ".truth.json"), toJson(frame.truth));
  }, hooks);
}

BatchOutcome detectImages(const std::vector<std::string>& images, const std::string& out, const std::optional<Sensor>& sensor,
                          CentroidMethod method, double threshold_sigma, const BatchHooks& hooks) {
  createDirectories(out);
  const SpotFinder finder = SpotFinder::forSensor(sensor ? &*sensor : nullptr, method, threshold_sigma);
  return runBatch(static_cast<int>(images.size()), defaultThreadCount(), [&](int i) {
    const LoadedImage image = sensor ? loadFrameFor(images[i], *sensor) : loadFrame(images[i]);
    SpotList spots = finder.detect(image);
    spots.image = images[i];
    writeJsonFile(sidecarPath(out, images[i], ".spots.json"), toJson(spots));
  }, hooks);
}

IdentifiedFiles identifySpotFiles(const std::vector<std::string>& spot_files, const Sensor& sensor, const StarCatalog& catalog,
                                  const IdentifyJob& job, const BatchHooks& hooks) {
  createDirectories(job.out);
  const FieldDatabases databases(catalog, sensor.nominal, job.focal_tolerance, job.cache_dir);
  FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, job.focal_tolerance);
  stages.epoch_year = job.epoch_year;
  stages.sky = job.sky.where;
  stages.time_utc = job.sky.time_utc;
  stages.hint = job.hint;
  std::vector<Identification> ids(spot_files.size());
  IdentifiedFiles result;
  result.batch = runBatch(static_cast<int>(spot_files.size()), defaultThreadCount(), [&](int i) {
    const SpotList spots = loadSpots(spot_files[i]);
    checkSizeBelongsToSensor(spots.width_px, spots.height_px, sensor, spot_files[i], "the spots' image");
    Identification& id = ids[i];
    id = stages.identifyStars(spots);
    id.spots_file = spot_files[i];
    writeIdentificationFiles(sidecarPath(job.out, spot_files[i], ""), id, true);
  }, hooks);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (!result.batch.errors[i].empty()) continue;
    result.solved += ids[i].solved;
    if (ids[i].solved) result.solved_frames.emplace_back(spot_files[i], ids[i]);
    if (!ids[i].solved) result.not_identified.emplace_back(spot_files[i], ids[i].reason);
  }
  return result;
}

namespace {

std::string describeCamera(const CameraModel& c) {
  char text[160];
  std::snprintf(text, sizeof text, "f %.4g mm, pitch %.4g mm, %dx%d px, principal point (%.4g, %.4g) mm", c.focal_mm, c.pitch_mm,
                c.width_px, c.height_px, c.cx_mm, c.cy_mm);
  return text;
}

}  // namespace

void refuseMixedCameras(const std::vector<std::string>& labels, const std::vector<Identification>& ids,
                        const std::string& hint) {
  std::size_t first_camera = ids.size();
  for (std::size_t k = 0; k < ids.size(); ++k) {
    if (!ids[k].nominal_camera) continue;
    if (first_camera == ids.size()) first_camera = k;
    if (toJson(*ids[k].nominal_camera) != toJson(*ids[first_camera].nominal_camera)) {
      throw InputError(labels[k] + ": identified with another camera than " + labels[first_camera] + " (" +
                       describeCamera(*ids[k].nominal_camera) + ", not " + describeCamera(*ids[first_camera].nominal_camera) +
                       ")" + hint);
    }
  }
}

namespace {

// One calibration is of one camera: identifications made with different nominal cameras, or
// taken from the folders of different runs, are refused.
void refuseMixedInputs(const std::vector<std::string>& files, const std::vector<Identification>& ids) {
  const std::string hint = "; add --allow-mixed to calibrate them together";
  refuseMixedCameras(files, ids, hint);
  std::map<std::string, std::size_t> folders;  // folder -> first file in it
  for (std::size_t k = 0; k < files.size(); ++k) folders.try_emplace(parentDirectory(files[k]), k);
  std::optional<std::pair<std::size_t, nlohmann::json>> first_run;  // its run.json, as a record
  for (const auto& [folder, k] : folders) {
    const std::string record = joinPath(folder, "run.json");
    std::error_code error;
    if (!std::filesystem::exists(record, error)) continue;
    const nlohmann::json run = toJson(loadRunRecord(record));
    if (!first_run) {
      first_run.emplace(k, run);
      continue;
    }
    if (const std::string difference = firstDifference(first_run->second, run); !difference.empty()) {
      throw InputError(files[k] + ": from another run than " + files[first_run->first] + " (" + difference + ")" + hint);
    }
  }
}

// The run folders the files come from: none may be in the hands of a writer (a run half done, or
// two runs mixed), and none may have been made with another catalog than the one given.
void refuseUnfinishedOrOtherCatalog(const std::vector<std::string>& files, const std::string& catalog_path) {
  std::set<std::string> folders;
  for (const auto& file : files) folders.insert(parentDirectory(file));
  const std::string checksum = catalog_path.empty() ? "" : catalogRecordChecksum(catalog_path);
  for (const auto& folder : folders) {
    requireNoWriterIn(folder);
    const std::string record = joinPath(folder, "run.json");
    std::error_code error;
    if (checksum.empty() || !std::filesystem::is_regular_file(record, error)) continue;
    const RunRecord run = loadRunRecord(record);
    if (run.catalog_checksum && *run.catalog_checksum != checksum) {
      throw InputError(folder + ": identified with another catalog (" + run.catalog + ", checksum " + *run.catalog_checksum +
                       ") than " + catalog_path + " (checksum " + checksum + "); give that catalog with --catalog");
    }
  }
}

}  // namespace

std::optional<Sensor> sensorOfIdentification(const Identification& id) {
  if (!id.nominal_camera) return std::nullopt;
  const CameraModel& c = *id.nominal_camera;
  Sensor sensor = sensorFromFocalLength(c.width_px, c.height_px, c.focal_mm, c.pitch_mm, "the identification's camera");
  sensor.name = "the identifications' camera";
  sensor.nominal = c;
  sensor.truth = c;
  return sensor;
}

std::vector<std::string> identificationFiles(const std::vector<std::string>& files_or_folders) {
  std::vector<std::string> files;
  for (const std::string& path : files_or_folders) {
    std::error_code error;
    if (!std::filesystem::is_directory(path, error)) {
      files.push_back(path);
      continue;
    }
    std::vector<std::string> in_folder;
    for (const auto& entry : std::filesystem::directory_iterator(path)) {
      const std::string name = entry.path().filename().string();
      if (name.size() > 8 && name.ends_with(".id.json")) in_folder.push_back(entry.path().string());
    }
    if (in_folder.empty()) throw InputError(path + ": holds no .id.json files");
    std::sort(in_folder.begin(), in_folder.end());
    files.insert(files.end(), in_folder.begin(), in_folder.end());
  }
  return files;
}

CalibrationResult calibrateIdentificationFiles(const std::vector<std::string>& id_files, const Sensor& sensor,
                                               const StarCatalog& catalog, const CalibrateJob& job) {
  std::vector<Identification> ids;
  for (const auto& file : id_files) {
    ids.push_back(loadIdentification(file));
    checkSizeBelongsToSensor(ids.back().width_px, ids.back().height_px, sensor, file, "the identification's image");
    for (const StarMatch& match : ids.back().matches) {
      if (catalog.indexOf(match.catalog_id) < 0) {
        throw InputError(file + ": matches " + toString(match.catalog_id) + ", which is not in the catalog (" +
                         catalog.description() + ")");
      }
    }
  }
  refuseUnfinishedOrOtherCatalog(id_files, job.catalog_path);
  if (!job.allow_mixed) refuseMixedInputs(id_files, ids);
  return calibrateIdentifications(ids, id_files, sensor.nominal, catalog, job.options);
}

CalibrationResult calibrateIdentifications(const std::vector<Identification>& ids, const std::vector<std::string>& labels,
                                           const CameraModel& nominal, const StarCatalog& catalog, const CalibrationOptions& options) {
  // Nothing to fit: said as such, whatever the model, with the frames' own reasons.
  if (!ids.empty() && std::none_of(ids.begin(), ids.end(), [](const Identification& id) { return id.solved; })) {
    constexpr std::size_t kNamed = 3;
    std::string named;
    for (std::size_t i = 0; i < ids.size() && i < kNamed; ++i) {
      named += (i ? "; " : "") + labels[i] + ": " + (ids[i].reason.empty() ? "not identified" : ids[i].reason);
    }
    if (ids.size() > kNamed) named += "; and " + std::to_string(ids.size() - kNamed) + " more";
    throw NoSolutionError("no frame was identified in " + std::to_string(ids.size()) +
                          " frame(s), so there is nothing to calibrate: " + named);
  }
  try {
    // The policy of run and eval-real: the same identifications give the same calibration.
    return calibrateWithPolicy(calibrationFrames(ids, catalog, options.sky_model), nominal, options);
  } catch (const NoSolutionError& error) {
    const std::string inputs = labels.size() == 1 ? labels[0] : labels[0] + " and " + std::to_string(labels.size() - 1) + " more";
    throw NoSolutionError(inputs + ": " + error.what());
  }
}

DetectionCampaign evaluateDetectionCampaign(const Sensor& sensor, const StarCatalog& catalog, int frames, std::uint64_t seed,
                                            CentroidMethod method, const RenderOptions& render) {
  // Built only when used: never here.
  const FieldDatabases no_databases(catalog, sensor.nominal, kRenderedFocalTolerance, "");
  const FrameStages stages = FrameStages::forSensor(sensor, catalog, no_databases, method, kRenderedFocalTolerance);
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
  return {evaluateDetection(detections), detect_ms[detect_ms.size() / 2], toString(method), seed};
}

nlohmann::json toJson(const DetectionCampaign& campaign) {
  nlohmann::json report = toJson(campaign.evaluation);
  report["method"] = campaign.method;
  report["seed"] = campaign.seed;
  report["detect_ms_median"] = campaign.detect_ms_median;
  return report;
}

std::uint64_t perturbationSeed(std::uint64_t seed, int frame_index) { return frameSeed(seed ^ 0x5bd1e995ULL, frame_index); }

namespace {

// The seeds of the acquisition frames are apart from the sequences' own.
constexpr std::uint64_t kAcquisitionSeed = 0xac901515ULL;

double medianOf(std::vector<double> values) {
  if (values.empty()) return 0.0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// The spots that are stars: within 2 px of a truth star on the detector (a close double that
// makes one spot is one).
int detectedStars(const FrameTruth& truth, const SpotList& spots) {
  int found = 0;
  for (const Spot& spot : spots.spots) {
    found += std::any_of(truth.stars.begin(), truth.stars.end(), [&](const TruthStar& star) {
      return star.on_detector && std::hypot(spot.x_px - star.x_px, spot.y_px - star.y_px) <= 2.0;
    });
  }
  return found;
}

// The campaign's counts beyond the evaluation: how frames were identified, and their spots.
void countModes(const std::vector<FrameIdentification>& results, const std::vector<IdentificationOutcome>& outcomes,
                const std::vector<SpotList>& spots, IdentificationCampaign& campaign) {
  std::vector<double> tracking_ms, lost_ms, spot_counts;
  double rejected = 0.0;
  for (std::size_t i = 0; i < results.size(); ++i) {
    const Identification& id = results[i].identification;
    (id.mode == "tracking" ? tracking_ms : lost_ms).push_back(id.time_ms);
    spot_counts.push_back(static_cast<double>(spots[i].spots.size()));
    rejected += spots[i].rejected_spikes + spots[i].rejected_tracks;
  }
  campaign.by_detected_stars = {{0, 2}, {3, 4}, {5, 8}, {9, 1 << 30}};
  for (std::size_t i = 0; i < results.size(); ++i) {
    const int stars = detectedStars(results[i].truth, spots[i]);
    for (auto& bin : campaign.by_detected_stars) {
      if (stars < bin.fewest || stars > bin.most) continue;
      ++bin.frames;
      bin.solved += outcomes[i].countsAsSolved();
    }
  }
  campaign.tracked_frames = static_cast<int>(tracking_ms.size());
  campaign.tracking_ms_median = medianOf(tracking_ms);
  campaign.lost_in_space_ms_median = medianOf(lost_ms);
  campaign.spots_per_frame_median = medianOf(spot_counts);
  campaign.rejected_per_frame_mean = results.empty() ? 0.0 : rejected / results.size();
}

}  // namespace

IdentificationCampaign evaluateIdentificationCampaign(const Sensor& sensor, const StarCatalog& catalog, int frames,
                                                      std::uint64_t seed, const IdentificationConditions& conditions) {
  CameraModel believed = sensor.nominal;
  believed.focal_mm *= 1.0 + conditions.focal_error;
  // What a user knows: the believed camera, to 10 %. The first database is timed (no cache).
  const FieldDatabases databases(catalog, believed, kRenderedFocalTolerance, "");
  FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  stages.identify_options = identifyOptionsFor(believed, catalog, kRenderedFocalTolerance);
  stages.identify_camera = believed;
  IdentificationCampaign campaign;
  campaign.seed = seed;
  campaign.conditions = conditions;
  campaign.rate_deg_per_s = sensor.angular_rate_deg_per_s;
  campaign.exposure_s = sensor.photometry.exposure_s;
  const auto build_start = std::chrono::steady_clock::now();
  const PatternDatabase& database = databases.at(0);
  campaign.database_build_ms = msSince(build_start);
  campaign.database_patterns = database.size();
  campaign.database_megabytes = database.memoryBytes() / 1e6;
  // Still frames are sequences of one: frame i at random attitude i, as always.
  const Motion& motion = conditions.rendered.motion;
  const int length = motion.sequence() ? std::min(conditions.sequence_frames, frames) : 1;
  const int sequences = (frames + length - 1) / length;
  const auto starts = randomAttitudes(sequences, seed);
  std::vector<FrameIdentification> results(frames);
  std::vector<SpotList> spots(frames);
  // A tracked sequence's acquisition frame: the sensor's exposure, identified lost in space.
  Sensor acquisition_sensor = sensor;
  acquisition_sensor.photometry.exposure_s = conditions.acquisition_exposure_s.value_or(sensor.photometry.exposure_s);
  FrameStages acquiring = FrameStages::forSensor(acquisition_sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  acquiring.identify_options = stages.identify_options;
  acquiring.identify_camera = believed;
  std::vector<char> acquired(sequences, 0);
  const std::unique_ptr<FieldSearch> search =
      conditions.field_range ? std::make_unique<FieldSearch>(*conditions.field_range, conditions.catalog_choice, defaultPatternCacheDir())
                             : nullptr;
  if (search) search->levelsFor(sensor.nominal.width_px, sensor.nominal.height_px);  // every level's database, before the frames
  parallelFor(sequences, defaultThreadCount(), [&](int s) {
    const int first = s * length, count = std::min(length, frames - first);
    const std::vector<Attitude> attitudes =
        motion.sequence() ? sequenceAttitudes(starts[s], sensor.angular_rate_deg_per_s, *motion.interval_s, count)
                          : std::vector<Attitude>{starts[s]};
    FrameStages tracked_stages = stages;
    TrackedSequence sequence(conditions.hint_deg.value_or(kSequenceHintDeg));
    if (conditions.hint_deg && motion.sequence()) {
      // Two frames, so that the tracker knows its rate as well as its attitude.
      bool both = true;
      for (int k = -2; k <= -1; ++k) {
        const Attitude before = attitudeTurned(starts[s], sensor.angular_rate_deg_per_s, k * *motion.interval_s);
        const Identification acquisition =
            simulateFrame(acquiring, before, frameSeed(seed ^ kAcquisitionSeed, 2 * s - k - 1)).identification;
        sequence.record(acquisition);
        both = both && acquisition.solved;
      }
      acquired[s] = both;
    }
    for (int k = 0; k < count; ++k) {
      const int i = first + k;
      SimulationOptions options;
      options.render = conditions.rendered.optionsOfFrame({}, k);
      options.perturbation = conditions.perturbation;
      options.perturbation_seed = perturbationSeed(seed, i);
      if (conditions.hint_deg) tracked_stages.hint = sequence.next();
      options.identify = search == nullptr;
      SimulatedFrame frame = simulateFrame(tracked_stages, attitudes[k], frameSeed(seed, i), options);
      if (search) frame.identification = search->identify(frame.spots);
      sequence.record(frame.identification);
      results[i] = {std::move(frame.truth), std::move(frame.identification)};
      spots[i] = std::move(frame.spots);
    }
  });
  std::vector<IdentificationOutcome> outcomes;
  for (const FrameIdentification& frame : results) outcomes.push_back(identificationOutcome(frame));
  campaign.evaluation = evaluateOutcomes(outcomes);
  countModes(results, outcomes, spots, campaign);
  campaign.sequences = motion.sequence() ? sequences : 0;
  campaign.acquired_sequences = static_cast<int>(std::count(acquired.begin(), acquired.end(), 1));
  return campaign;
}

nlohmann::json toJson(const IdentificationCampaign& campaign) {
  const IdentificationConditions& c = campaign.conditions;
  nlohmann::json report = toJson(campaign.evaluation);
  report["seed"] = campaign.seed;
  report["focal_error_percent"] = 100.0 * c.focal_error;
  report["false_spots_per_frame"] = c.perturbation.false_spots;
  report["drop_fraction"] = c.perturbation.drop_fraction;
  report["mirrored"] = c.perturbation.mirror;
  report["database_patterns"] = campaign.database_patterns;
  report["database_megabytes"] = campaign.database_megabytes;
  report["database_build_ms"] = campaign.database_build_ms;
  if (c.field_range) report["fov_range_deg"] = {c.field_range->min_deg, c.field_range->max_deg};
  report["spots_per_frame_median"] = campaign.spots_per_frame_median;
  report["rejected_per_frame_mean"] = campaign.rejected_per_frame_mean;
  const Motion& motion = c.rendered.motion;
  report["rate_deg_per_s"] = {campaign.rate_deg_per_s.x(), campaign.rate_deg_per_s.y(), campaign.rate_deg_per_s.z()};
  report["exposure_s"] = campaign.exposure_s;
  if (motion.interval_s) {
    report["interval_s"] = *motion.interval_s;
    report["sequence_frames"] = c.sequence_frames;
  }
  if (c.hint_deg) {
    report["tracking"] = {{"hint_deg", *c.hint_deg},
                          {"sequences_acquired", campaign.acquired_sequences},
                          {"tracked_frames", campaign.tracked_frames},
                          {"tracking_ms_median", campaign.tracking_ms_median},
                          {"lost_in_space_ms_median", campaign.lost_in_space_ms_median}};
  }
  nlohmann::json& bins = report["by_detected_stars"] = nlohmann::json::array();
  for (const auto& bin : campaign.by_detected_stars) {
    nlohmann::json entry = {{"fewest", bin.fewest}, {"frames", bin.frames}, {"solved", bin.solved}};
    if (bin.most < (1 << 30)) entry["most"] = bin.most;
    bins.push_back(entry);
  }
  const Clutter& clutter = c.rendered.clutter;
  if (clutter.given()) {
    report["clutter"] = {{"cosmic_rays", clutter.cosmic_rays}, {"stray_light_fraction", clutter.stray_light_fraction}};
    if (clutter.hot_pixels) report["clutter"]["hot_pixels"] = *clutter.hot_pixels;
  }
  return report;
}

std::string conditionsText(const IdentificationCampaign& campaign) {
  const IdentificationConditions& c = campaign.conditions;
  const Motion& motion = c.rendered.motion;
  std::string text;
  char line[320];
  if (motion.given() || campaign.rate_deg_per_s.norm() > 0.0) {
    const Eigen::Vector3d& rate = campaign.rate_deg_per_s;
    std::snprintf(line, sizeof line, "motion: %.3g, %.3g, %.3g deg/s, %g ms exposures", rate.x(), rate.y(), rate.z(),
                  1000.0 * campaign.exposure_s);
    text += line;
    if (motion.interval_s) {
      std::snprintf(line, sizeof line, ", sequences of %d frames %g ms apart", c.sequence_frames, 1000.0 * *motion.interval_s);
      text += line;
    }
    text += "\n";
  }
  if (c.rendered.clutter.given()) {
    const Clutter& clutter = c.rendered.clutter;
    std::snprintf(line, sizeof line, "clutter: %s hot pixels, %d cosmic rays, stray light to %.0f %% of full scale per frame\n",
                  clutter.hot_pixels ? std::to_string(*clutter.hot_pixels).c_str() : "the sensor's", clutter.cosmic_rays,
                  100.0 * clutter.stray_light_fraction);
    text += line;
  }
  if (c.field_range) {
    std::snprintf(line, sizeof line, "no field given: each frame searched over %g:%g deg\n", c.field_range->min_deg, c.field_range->max_deg);
    text += line;
  }
  std::snprintf(line, sizeof line, "spots per frame: median %.0f; rejected as no star: %.1f per frame\n", campaign.spots_per_frame_median,
                campaign.rejected_per_frame_mean);
  text += line;
  text += "frames by stars detected on them (solved with every match right):";
  for (const auto& bin : campaign.by_detected_stars) {
    if (bin.frames == 0) continue;
    const std::string range = bin.most < (1 << 30) ? std::to_string(bin.fewest) + "-" + std::to_string(bin.most) : ">= " + std::to_string(bin.fewest);
    std::snprintf(line, sizeof line, " %s: %d of %d (%.1f %%);", range.c_str(), bin.solved, bin.frames, 100.0 * bin.solved / bin.frames);
    text += line;
  }
  text.back() = '\n';
  if (c.hint_deg) {
    std::snprintf(line, sizeof line, "tracking (hint %.2g deg): %d of %d sequences acquired on a frame before them; %d of %d "
                  "frames tracked, identify median %.3f ms; lost in space (fallbacks) median %.3f ms\n", *c.hint_deg,
                  campaign.acquired_sequences, campaign.sequences, campaign.tracked_frames, campaign.evaluation.frames,
                  campaign.tracking_ms_median, campaign.lost_in_space_ms_median);
    text += line;
  }
  return text;
}

}  // namespace starcal
