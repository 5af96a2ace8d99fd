#include "run_command.hpp"

#include <algorithm>
#include <cstdio>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/console.hpp"

namespace starcal::cli {

// The report, timings.json and the console summary of a finished run; its exit code.
int reportAndExit(RunResult& result, const std::string& out);

void RunCommand::add(CLI::App& parent) {
  app = parent.add_subcommand("run", "The whole job into one folder: your photographs (--from-images DIR) or rendered frames, "
                                     "detected, identified and calibrated");
  addCameraOptions(*app, camera, "Sensor JSON file (default he2016 for rendering; required with --from-images unless --fov-deg or --focal-mm)");
  options.catalog = kAutomaticCatalog;
  app->add_option("--catalog", options.catalog, kCatalogHelp)->capture_default_str();
  auto* frames = app->add_option("--frames", options.frames, "Frames to render (at most 100 000 in one run or shard)")
                    ->check(CLI::Range(1, kMostFramesInCampaign))
                    ->capture_default_str();
  auto* seed = app->add_option("--seed", options.seed, "Random seed")->check(seedValidator())->capture_default_str();
  auto* fixed = app->add_option("--pointing", pointing, "Fixed pointing RA,DEC,ROLL (deg) instead of random attitudes")
                    ->check(pointingValidator());
  addMethodOption(*app, options.method);
  app->add_option("--out", options.out, "Output folder")->capture_default_str();
  // Rendering options mean nothing for photographs: refused rather than silently ignored.
  app->add_option("--from-images", options.from_images, "Run detect -> identify -> calibrate on the images in this folder")
      ->excludes(frames)->excludes(seed)->excludes(fixed);
  app->add_option("--focal-tolerance", focal_tolerance_percent, "--from-images: how far (%) the nominal focal length may be off")
      ->check(CLI::Range(100.0 * kNarrowestFocalTolerance, 100.0 * kWidestFocalTolerance))->capture_default_str();
  app->add_option("--epoch", options.epoch_year, kEpochHelp)->check(CLI::Range(kEarliestEpochYear, kLatestEpochYear));
  sky.add(*app, options.sky, true);
  rendered.add(*app, options.conditions, true);
  addSkyModelOption(*app, sky_model);
  auto* track = app->add_flag("--track", options.track, "The frames are a sequence: each is identified near the solution before it "
                                                        "(tracking), lost in space when that fails; one thread, in name order");
  app->add_option("--hint-deg", options.hint_deg, "--track: how far a frame may be from the hint (deg)")->needs(track)->capture_default_str();
  app->add_option("--save-frames", save_frames, "Rendered frames written as images: all, first or none (default all up to 100 frames, else first)")
      ->check(CLI::IsMember({"all", "first", "none"}))->excludes(app->get_option("--from-images"));
  app->add_option("--shard", shard, "Do only the K-th of N disjoint ranges of the frames (K/N, K from 1); combine with 'starcal merge'")
      ->check(shardValidator());
  auto* resume = app->add_flag("--resume", options.resume, "Keep frames already complete in --out and do the rest");
  app->add_flag("--force", options.force, "Empty --out first when it holds another run (or anything else)")->excludes(resume);
  app->add_flag("--quiet", quiet, "No progress output (the results are still printed)");
}

int RunCommand::run() {
  if (!pointing.empty()) options.pointing = pointingFromText(pointing, "--pointing");
  if (!save_frames.empty()) options.save_frames = saveFramesFromString(save_frames);
  if (!shard.empty()) options.shard = shardFromString(shard);
  sky.apply(options.sky);
  rendered.apply(options.conditions);
  options.sky.sky_model = skyModelFromString(sky_model);
  options.focal_tolerance = focal_tolerance_percent / 100.0;
  if (options.simulate()) return runOne(options, {});
  for (const std::string& line : ignoredIn(options.from_images)) std::fprintf(stderr, "starcal: note: %s\n", line.c_str());
  const std::vector<ImageGroup> groups = imagesBySize(imagesIn(options.from_images));
  requireOneCameraUnlessSearched(options.from_images, groups, camera.searchesImages());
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
  const SearchedField found = cameraOfRun(camera, options.from_images, images, options.catalog, &searches);
  if (found.range) std::fprintf(stderr, "starcal: %s\n", describeSearch(found).c_str());
  options.sensor = found.sensor;
  options.sensor_label = camera.label(defaultSensorPath(), found);
  options.cache_dir = defaultPatternCacheDir();
  options.catalog = resolvedCatalogChoice(options.catalog, options.sensor.nominal);
  const int all_frames = options.simulate() ? options.frames : static_cast<int>(images.size());
  ProgressLine progress("frames", options.shard.end(all_frames) - options.shard.begin(all_frames), quiet);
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
  app->add_option("shards", request.shards, "The shard folders, 1/N to N/N")->required();
  app->add_option("--out", request.out, "Output folder for the merged summary, calibrations and report")->required();
  app->add_option("--catalog", request.catalog, "Star catalog (default: the one the shards name)")->capture_default_str();
  app->add_flag("--force", request.force, "Empty --out first when it holds another run's outputs");
  auto* refit_flag = app->add_flag("--refit", refit, "Fit the calibrations again from every frame (byte-identical to one run; "
                                                     "the default up to 10 000 frames)");
  app->add_flag("--combine", combine, "Combine the shards' own fits through their normal equations, without reading the frames "
                                      "(the default beyond 10 000 frames)")
      ->excludes(refit_flag);
  app->add_flag("--allow-disagreement", request.allow_disagreement,
                "Combine shards whose fits disagree beyond chance (refused otherwise); their calibrations are then weak");
}

int MergeCommand::run() {
  request.calibration = refit ? MergeCalibration::kRefit : combine ? MergeCalibration::kCombine : MergeCalibration::kAutomatic;
  RunResult result = mergeRequested(request);
  return reportAndExit(result, request.out);
}

int reportAndExit(RunResult& result, const std::string& out) {
  writeRunOutputs(result, out);
  std::printf("%s", runSummaryText(result, out).c_str());  // --quiet silences progress, never the results
  const RunVerdict verdict = verdictOf(result);
  for (const std::string& message : verdict.messages) std::fprintf(stderr, "starcal: %s\n", message.c_str());
  return verdict.exit_code;
}

}  // namespace starcal::cli
