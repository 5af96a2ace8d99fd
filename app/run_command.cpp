#include "run_command.hpp"

#include <algorithm>
#include <cstdio>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/report.hpp"

namespace starcal::cli {
namespace {

const std::string kRenderingSensor = assetPath("sensors/he2016.json");

// --fov-deg MIN:MAX: the field searched on the first images that read, their spots found as for
// any camera known by its geometry alone.
Sensor searchedSensor(const CameraFlags& camera, const std::vector<std::string>& images, const std::string& catalog) {
  std::vector<SpotList> frames;
  std::vector<std::string> names;
  for (const std::string& path : images) {
    if (frames.size() >= static_cast<std::size_t>(kFieldSearchFrames)) break;
    try {
      frames.push_back(SpotFinder::forSensor(nullptr).detect(loadFrame(path)));
      names.push_back(path);
    } catch (const InputError&) {
      // a bad image is skipped later like any bad frame
    }
  }
  if (frames.empty()) throw InputError(parentDirectory(images.front()) + ": holds no readable image");
  return camera.resolveBySearch(frames, names, catalog);
}

// Rendering needs a sensor file (default he2016); real images need the camera said, never assumed.
Sensor runSensor(const CameraFlags& camera, const std::string& from_images, const std::vector<std::string>& images,
                 const std::string& catalog) {
  if (from_images.empty()) {
    if (camera.givesGeometry() || camera.searchesField()) {
      throw UsageError("--fov-deg and --focal-mm describe a real camera for --from-images; rendering needs a --sensor file");
    }
    return camera.resolve(0, 0, kRenderingSensor, "");
  }
  if (!camera.givesCamera() && !camera.searchesField()) {
    throw InputError(from_images + ": --from-images needs the camera: --sensor FILE, --fov-deg W (or MIN:MAX to search it), or "
                                   "--focal-mm F with --pitch-mm P");
  }
  if (camera.searchesField()) return searchedSensor(camera, images, catalog);
  if (images.empty()) throw InputError(from_images + ": holds no readable image");
  const FirstFrame first = firstFrameOf(images);  // not a bad file or a thumbnail that sorts first
  return camera.resolve(first.image.image.width, first.image.image.height, kRenderingSensor, first.path);
}

void printCalibration(const CalibrationOutcome& outcome, const std::optional<CameraModel>& truth) {
  const std::string model = toString(outcome.fit.model), selection = toString(outcome.fit.selection);
  if (!outcome.result) {
    std::printf("  %-5s %-5s: not determined: %s\n", model.c_str(), selection.c_str(), outcome.reason.c_str());
    return;
  }
  const CalibrationResult& r = *outcome.result;
  const CameraModel& cam = r.camera;
  std::printf("  %-5s %-5s: %s  rms %.2f\" -> %.2f\"", model.c_str(), selection.c_str(), describeInPixels(cam).c_str(),
              r.rms_before_arcsec, r.rms_after_arcsec);
  if (truth) std::printf("  (f error %+.2f um)", (cam.focal_mm - truth->focal_mm) * 1e3);
  std::printf("%s\n", outcome.recommended() ? "  <- recommended" : "");
  if (!r.note.empty()) std::printf("    note: %s\n", r.note.c_str());
  if (outcome.recommended()) printQuality(assessCalibration(r), cam, "    ");
}

// Photographs: where each solved frame looks (the first 20; summary.json and the .id.json files
// hold them all).
void printSolvedFrames(const RunResult& run) {
  constexpr int kListed = 20;
  int listed = 0, solved = 0;
  for (const FrameRecord& frame : run.frames) {
    if (!frame.processed || !frame.id.solved) continue;
    if (++solved <= kListed) std::printf("  %s: %s\n", fileName(frame.image).c_str(), describeSolvedFrame(frame.id).c_str());
    listed = std::min(solved, kListed);
  }
  if (solved > listed) std::printf("  ... and %d more solved frames (their .id.json files hold the same)\n", solved - listed);
}

void printSummary(const RunResult& run, const std::string& out) {
  const RunSummary& summary = run.summary;
  std::printf("starcal run: %d frames (%s) into %s/\n", summary.frames, run.simulate ? "rendered" : "from images", out.c_str());
  if (summary.detection) {
    const DetectionEvaluation& d = *summary.detection;
    std::printf("centroids: completeness (SNR >= 10) %.2f %%, rms/axis %.4f px (SNR >= 20), %.2f false/frame\n",
                100 * d.completenessSnrGe10(), d.centroid_snr_ge_20.rms_per_axis_px, d.falseDetectionsPerFrame());
    std::printf("identification: %d/%d solved, %d with a wrong match\n", summary.identification->solved, summary.frames,
                summary.identification->frames_with_wrong);
  } else {
    std::printf("identification: %d/%d frames solved\n", summary.frames_identified, summary.frames);
    printSolvedFrames(run);
  }
  // Every frame that was not identified, by name and reason (summary.json keeps them all).
  constexpr std::size_t kListed = 20;
  const auto& missed = summary.not_identified;
  for (std::size_t k = 0; k < std::min(kListed, missed.size()); ++k) {
    std::printf("  %s: not identified: %s\n", missed[k].image.c_str(), missed[k].text.c_str());
  }
  if (missed.size() > kListed) std::printf("  ... and %zu more (summary.json lists them)\n", missed.size() - kListed);
  for (const auto& outcome : summary.calibrations) printCalibration(outcome, summary.truth_camera);
  if (run.simulate) {
    const CameraModel& t = run.sensor.truth;
    std::printf("  truth: f %.5f  cx %+.5f  cy %+.5f mm  q1 %.4e; centroid-noise floor %.2f\"\n", t.focal_mm, t.cx_mm, t.cy_mm,
                t.q1, summary.residual_rms_true_camera_arcsec);
  }
  const RunTimings& t = run.timings;
  std::printf("report: %s\n", joinPath(out, "report.html").c_str());
  if (summary.calibrations_combined_from_shards > 0) {
    std::printf("merged from %d shards without reading their frames (calibrations combined through their normal equations); "
                "wall %.2f s, CPU %.2f s\n",
                summary.calibrations_combined_from_shards, t.wall_s, t.process_cpu_s);
    return;
  }
  std::printf("time: render/load+write %.2f s, detect %.2f s, identify %.2f s (per-frame wall clock summed over frames, "
              "%d at a time), calibrate %.2f s; wall %.2f s, CPU %.2f s\n",
              t.render_or_load_and_write_s, t.detect_s, t.identify_s, t.threads, t.calibrate_s, t.wall_s, t.process_cpu_s);
}

}  // namespace

// The report, timings.json and the console summary of a finished run; its exit code.
int reportAndExit(RunResult& result, const std::string& out);

void RunCommand::add(CLI::App& parent) {
  app = parent.add_subcommand("run", "The whole job into one folder: your photographs (--from-images DIR) or rendered frames, "
                                     "detected, identified and calibrated");
  camera.add(*app, "Sensor JSON file (default he2016 for rendering; required with --from-images unless --fov-deg or --focal-mm)");
  options.catalog = kAutomaticCatalog;
  app->add_option("--catalog", options.catalog, kCatalogHelp)->capture_default_str();
  auto* frames = app->add_option("--frames", options.frames, "Frames to render (at most 100 000 in one run or shard)")
                    ->check(CLI::Range(1, kMostFramesInCampaign))
                    ->capture_default_str();
  auto* seed = app->add_option("--seed", options.seed, "Random seed")->check(seedValidator())->capture_default_str();
  auto* fixed = app->add_option("--pointing", pointing, "Fixed pointing RA,DEC,ROLL (deg) instead of random attitudes")
                    ->check(pointingValidator());
  app->add_option("--method", options.method, "Centroid method")->check(CLI::IsMember({"cog", "iwcog", "gauss"}))->capture_default_str();
  app->add_option("--out", options.out, "Output folder")->capture_default_str();
  // Rendering options mean nothing for photographs: refused rather than silently ignored.
  app->add_option("--from-images", options.from_images, "Run detect -> identify -> calibrate on the images in this folder")
      ->excludes(frames)->excludes(seed)->excludes(fixed);
  app->add_option("--focal-tolerance", focal_tolerance_percent, "--from-images: how far (%) the nominal focal length may be off")
      ->check(CLI::Range(100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance))->capture_default_str();
  app->add_option("--epoch", options.epoch_year, kEpochHelp)->check(CLI::Range(1900.0, 2200.0));
  app->add_option("--save-frames", save_frames, "Rendered frames written as images: all, first or none (default all up to 100 frames, else first)")
      ->check(CLI::IsMember({"all", "first", "none"}))->excludes(app->get_option("--from-images"));
  app->add_option("--shard", shard, "Do only the K-th of N disjoint ranges of the frames (K/N, K from 1); combine with 'starcal merge'")
      ->check(shardValidator());
  auto* resume = app->add_flag("--resume", options.resume, "Keep frames already complete in --out and do the rest");
  app->add_flag("--force", options.force, "Empty --out first when it holds another run (or anything else)")->excludes(resume);
  app->add_flag("--quiet", quiet, "No progress output (the results are still printed)");
}

int RunCommand::run() {
  if (!pointing.empty()) options.pointing = parsePointing(pointing);
  if (!save_frames.empty()) options.save_frames = saveFramesFromString(save_frames);
  if (!shard.empty()) options.shard = shardFromString(shard);
  options.focal_tolerance = focal_tolerance_percent / 100.0;
  if (options.simulate()) return runOne(options, {});
  for (const std::string& line : ignoredIn(options.from_images)) std::fprintf(stderr, "starcal: note: %s\n", line.c_str());
  const std::vector<ImageGroup> groups = imagesBySize(imagesIn(options.from_images));
  requireOneCameraUnlessSearched(options.from_images, groups, camera.searchesField());
  if (groups.size() == 1) return runOne(options, groups.front().images);
  // Several cameras, each field searched: one run of each into a folder of its own.
  std::fprintf(stderr, "starcal: %s: %s; each is searched and calibrated on its own, into %s/<size>/\n", options.from_images.c_str(),
               describeImageGroups(groups).c_str(), options.out.c_str());
  int worst = 0;
  for (const ImageGroup& group : groups) {
    RunOptions one = options;
    one.image_size = group.size;
    one.out = cameraRunFolder(options.out, group.size);
    std::printf("\n== camera %s (%zu frames) ==\n", sizeLabel(group.size).c_str(), group.images.size());
    int code = 0;
    try {
      code = runOne(one, group.images);
    } catch (const NoSolutionError& error) {
      std::fprintf(stderr, "starcal: no solution for the %s frames: %s\n", sizeLabel(group.size).c_str(), error.what());
      code = static_cast<int>(ExitCode::kNoSolution);
    }
    if (code == kInterruptedExitCode) return code;
    worst = std::max(worst, code);
  }
  return worst;
}

int RunCommand::runOne(RunOptions& options, const std::vector<std::string>& images) {
  options.sensor = runSensor(camera, options.from_images, images, options.catalog);
  options.sensor_label = camera.label(kRenderingSensor);
  options.cache_dir = defaultPatternCacheDir();
  options.catalog = resolvedCatalogChoice(options.catalog, options.sensor.nominal);
  const int all_frames = options.simulate() ? options.frames : static_cast<int>(images.size());
  Progress progress("frames", options.shard.end(all_frames) - options.shard.begin(all_frames), quiet);
  // The progress line ends before any message, a full disk's too.
  RunResult result = [&] {
    try {
      return runPipeline(options, batchHooks(progress));
    } catch (...) {
      progress.finish();
      throw;
    }
  }();
  progress.finish();
  if (result.stopped) {
    std::fprintf(stderr, "starcal: interrupted; %zu of %zu frames complete in %s (run again with --resume to finish)\n",
                 result.frames.size() - result.interrupted, result.frames.size(), options.out.c_str());
    return kInterruptedExitCode;
  }
  return reportAndExit(result, options.out);
}

void MergeCommand::add(CLI::App& parent) {
  app = parent.add_subcommand("merge", "Combine the shards of one run (run --shard K/N) into one summary, calibration and report");
  app->add_option("shards", shards, "The shard folders, 1/N to N/N")->required();
  app->add_option("--out", out, "Output folder for the merged summary, calibrations and report")->required();
  app->add_option("--catalog", catalog, "Star catalog (default: the one the shards name)")->capture_default_str();
  app->add_flag("--force", force, "Empty --out first when it holds another run's outputs");
  auto* refit_flag = app->add_flag("--refit", refit, "Fit the calibrations again from every frame (byte-identical to one run; "
                                                     "the default up to 10 000 frames)");
  app->add_flag("--combine", combine, "Combine the shards' own fits through their normal equations, without reading the frames "
                                      "(the default beyond 10 000 frames)")
      ->excludes(refit_flag);
  app->add_flag("--allow-disagreement", allow_disagreement,
                "Combine shards whose fits disagree beyond chance (refused otherwise); their calibrations are then weak");
}

int MergeCommand::run() const {
  const MergeCalibration calibration = refit ? MergeCalibration::kRefit : combine ? MergeCalibration::kCombine : MergeCalibration::kAutomatic;
  RunResult result = mergeShards(shards, out, catalog, force, calibration, allow_disagreement);
  return reportAndExit(result, out);
}

int reportAndExit(RunResult& result, const std::string& out) {
  stopTheClock(result);  // the report, timings.json and the console give the same times
  writeFileAtomically(joinPath(out, "report.html"), runReportHtml(result));
  writeTimings(result, out);
  printSummary(result, out);  // --quiet silences progress, never the results
  const RunSummary& summary = result.summary;
  if (summary.frames_identified == 0 && summary.frames > static_cast<int>(summary.failures.size())) {
    std::fprintf(stderr, "starcal: no solution: no frame was identified (%d frames; most common reason: %s)\n",
                 summary.frames - static_cast<int>(summary.failures.size()), mostCommonReason(summary.not_identified).c_str());
    const bool reason_names_the_focal = std::any_of(summary.not_identified.begin(), summary.not_identified.end(),
                                                    [](const FrameNote& note) { return note.kind == IdentifyFailure::kFocalBeyondTolerance; });
    if (!result.simulate && !reason_names_the_focal) {
      std::fprintf(stderr, "starcal: hint: if the camera's focal length (field of view) may be further off than "
                           "--focal-tolerance allows (default %.0f %%), widen it (up to %.0f) or give the field of view more closely\n",
                   100.0 * kDefaultFocalTolerance, 100.0 * kWidestFocalTolerance);
    }
    return static_cast<int>(ExitCode::kNoSolution);
  }
  return summary.failures.empty() ? 0 : static_cast<int>(ExitCode::kBadInput);
}

}  // namespace starcal::cli
