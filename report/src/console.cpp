#include "starcal/console.hpp"

#include "starcal/sky.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>

#include "starcal/calibrate.hpp"
#include "starcal/decentering.hpp"
#include "starcal/sky.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/report.hpp"

namespace starcal {
namespace {

// printf onto the end of `text`, however long the result.
[[gnu::format(printf, 2, 3)]] void appendf(std::string& text, const char* format, ...) {
  va_list arguments;
  va_start(arguments, format);
  va_list again;
  va_copy(again, arguments);
  const int length = std::vsnprintf(nullptr, 0, format, arguments);
  va_end(arguments);
  if (length > 0) {
    const std::size_t start = text.size();
    text.resize(start + static_cast<std::size_t>(length) + 1);
    std::vsnprintf(text.data() + start, static_cast<std::size_t>(length) + 1, format, again);
    text.resize(start + static_cast<std::size_t>(length));
  }
  va_end(again);
}

void appendCalibration(std::string& text, const CalibrationOutcome& outcome, const std::optional<CameraModel>& truth) {
  const std::string model = toString(outcome.fit.model), selection = toString(outcome.fit.selection);
  if (!outcome.result) {
    appendf(text, "  %-5s %-5s: not determined: %s\n", model.c_str(), selection.c_str(), outcome.reason.c_str());
    return;
  }
  const CalibrationResult& r = *outcome.result;
  const CameraModel& cam = r.camera;
  appendf(text, "  %-5s %-5s: %s  rms %.2f\" -> %.2f\"", model.c_str(), selection.c_str(), describeInPixels(cam).c_str(),
          r.rms_before_arcsec, r.rms_after_arcsec);
  if (truth) appendf(text, "  (f error %+.2f um)", (cam.focal_mm - truth->focal_mm) * 1e3);
  text += outcome.recommended() ? "  <- recommended\n" : "\n";
  if (!r.note.empty()) text += "    note: " + r.note + "\n";
  if (r.model_choice) text += "    " + describeModelChoice(r) + "\n";
  // A rendered sky without a time and place has no atmosphere: only photographs, and frames of
  // an observed sky, say which places they were fitted against.
  if (outcome.recommended() && (!truth || r.sky != kUncorrectedSkyNote)) text += "    sky: " + r.sky + "\n";
  if (outcome.recommended()) text += describeQuality(assessCalibration(r), cam, "    ");
}

// Photographs: where each solved frame looks (the first 20; summary.json and the .id.json files
// hold them all).
void appendSolvedFrames(std::string& text, const RunResult& run) {
  constexpr int kListed = 20;
  int solved = 0;
  for (const FrameRecord& frame : run.frames) {
    if (!frame.processed || !frame.id.solved) continue;
    if (++solved <= kListed) text += "  " + fileName(frame.image) + ": " + describeSolvedFrame(frame.id) + "\n";
  }
  if (solved > kListed) appendf(text, "  ... and %d more solved frames (their .id.json files hold the same)\n", solved - kListed);
}

// A tracked sequence (--track): how many frames their hint confirmed, how many fell back.
void appendTracking(std::string& text, const RunResult& run) {
  int tracked = 0, fell_back = 0;
  double tracked_ms = 0.0, fell_back_ms = 0.0;
  for (const FrameRecord& frame : run.frames) {
    if (!frame.processed) continue;
    if (frame.id.mode == "tracking") {
      ++tracked;
      tracked_ms += frame.id.time_ms;
    } else if (frame.id.mode == "lost_in_space") {
      ++fell_back;
      fell_back_ms += frame.id.time_ms;
    }
  }
  if (tracked + fell_back == 0) return;
  appendf(text, "tracking: %d frames identified near the frame before them (%.1f ms each on average), %d searched lost in space "
                "(a stale hint: %.1f ms each)\n",
          tracked, tracked > 0 ? tracked_ms / tracked : 0.0, fell_back, fell_back > 0 ? fell_back_ms / fell_back : 0.0);
}

void appendIdentification(std::string& text, const RunResult& run) {
  const RunSummary& summary = run.summary;
  if (summary.detection) {
    const DetectionEvaluation& d = *summary.detection;
    appendf(text, "centroids: completeness (SNR >= 10) %.2f %%, rms/axis %.4f px (SNR >= 20), %.2f false/frame\n",
            100 * d.completenessSnrGe10(), d.centroid_snr_ge_20.rms_per_axis_px, d.falseDetectionsPerFrame());
    appendf(text, "identification: %d/%d solved, %d with a wrong match\n", summary.identification->solved, summary.frames,
            summary.identification->frames_with_wrong);
  } else {
    appendf(text, "identification: %d/%d frames solved\n", summary.frames_identified, summary.frames);
    appendSolvedFrames(text, run);
  }
  appendTracking(text, run);
  // Every frame that was not identified, by name and reason (summary.json keeps them all).
  constexpr std::size_t kListed = 20;
  const auto& missed = summary.not_identified;
  for (std::size_t k = 0; k < std::min(kListed, missed.size()); ++k) {
    text += "  " + missed[k].image + ": not identified: " + missed[k].text + "\n";
  }
  if (missed.size() > kListed) appendf(text, "  ... and %zu more (summary.json lists them)\n", missed.size() - kListed);
}

void appendTimes(std::string& text, const RunResult& run) {
  const RunTimings& t = run.timings;
  if (run.summary.calibrations_combined_from_shards > 0) {
    appendf(text, "merged from %d shards without reading their frames (calibrations combined through their normal equations); "
                  "wall %.2f s, CPU %.2f s\n",
            run.summary.calibrations_combined_from_shards, t.wall_s, t.process_cpu_s);
    return;
  }
  appendf(text, "time: render/load+write %.2f s, detect %.2f s, identify %.2f s (per-frame wall clock summed over frames, "
                "%d at a time), calibrate %.2f s; wall %.2f s, CPU %.2f s\n",
          t.render_or_load_and_write_s, t.detect_s, t.identify_s, t.threads, t.calibrate_s, t.wall_s, t.process_cpu_s);
}

}  // namespace

void writeRunOutputs(RunResult& result, const std::string& out) {
  stopTheClock(result);
  writeFileAtomically(joinPath(out, "report.html"), runReportHtml(result));
  writeTimings(result, out);
}

std::string runSummaryText(const RunResult& run, const std::string& out) {
  const RunSummary& summary = run.summary;
  std::string text;
  appendf(text, "starcal run: %d frames (%s) into %s/\n", summary.frames, run.simulate ? "rendered" : "from images", out.c_str());
  appendIdentification(text, run);
  for (const auto& outcome : summary.calibrations) appendCalibration(text, outcome, summary.truth_camera);
  if (run.simulate) {
    const CameraModel& t = run.sensor.truth;
    char lens[96];
    if (t.distortion_model == DistortionModel::kRadial) {
      std::snprintf(lens, sizeof lens, "q1 %.4e", t.q1);
    } else if (t.distortion_model == DistortionModel::kFisheye) {
      std::snprintf(lens, sizeof lens, "fisheye k1 %.4g k2 %.4g k3 %.3g k4 %.3g", t.fisheye.k1, t.fisheye.k2, t.fisheye.k3, t.fisheye.k4);
    } else {
      std::snprintf(lens, sizeof lens, "Brown-Conrady k1 %.4g p1 %.3g p2 %.3g", t.brown.k1, t.brown.p1, t.brown.p2);
    }
    appendf(text, "  truth: f %.5f  cx %+.5f  cy %+.5f mm  %s; centroid-noise floor %.2f\"\n", t.focal_mm, t.cx_mm, t.cy_mm, lens,
            summary.residual_rms_true_camera_arcsec);
  }
  text += "report: " + joinPath(out, "report.html") + "\n";
  appendTimes(text, run);
  return text;
}

RunVerdict verdictOf(const RunResult& result) {
  const RunSummary& summary = result.summary;
  const int attempted = summary.frames - static_cast<int>(summary.failures.size());
  if (summary.frames_identified > 0 || attempted <= 0) {
    return {summary.failures.empty() ? 0 : static_cast<int>(ExitCode::kBadInput), {}};
  }
  RunVerdict verdict{static_cast<int>(ExitCode::kNoSolution), {}};
  verdict.messages.push_back("no solution: no frame was identified (" + std::to_string(attempted) +
                             " frames; most common reason: " + mostCommonReason(summary.not_identified) + ")");
  const bool reason_names_the_focal = std::any_of(summary.not_identified.begin(), summary.not_identified.end(),
                                                  [](const FrameNote& note) { return note.kind == IdentifyFailure::kFocalBeyondTolerance; });
  if (!result.simulate && !reason_names_the_focal) {
    char hint[320];
    std::snprintf(hint, sizeof hint, "hint: if the camera's focal length (field of view) may be further off than "
                                     "--focal-tolerance allows (default %.0f %%), widen it (up to %.0f) or give the field of view more closely",
                  100.0 * kDefaultFocalTolerance, 100.0 * kWidestFocalTolerance);
    verdict.messages.push_back(hint);
  }
  return verdict;
}

std::string runExperimentRequested(const ExperimentRequest& request, const std::function<void(const std::string&)>& progress) {
  request.validate();
  const Sensor sensor = loadSensor(request.sensor);
  const std::string out = request.outFolder();
  createDirectories(out);
  const StarCatalog sky = catalogFor(request.catalog, sensor.nominal, defaultPatternCacheDir());
  if (request.name == "ground") {
    const SkyOptions night = request.groundTestSky();
    const auto rows = runGroundTestExperiment(sensor, sky, night, request.frames, request.seeds, request.seed, progress);
    const std::string markdown = groundTestTableMarkdown(rows, night, sensor, request.frames);
    writeFileAtomically(joinPath(out, "table.md"), markdown);
    writeJsonFile(joinPath(out, "table.json"), toJson(rows, night, sensor));
    return markdown;
  }
  if (request.name == "decentering") {
    const auto rows = runDecenteringExperiment(sensor, sky, request.frames, request.seeds, request.seed, progress);
    const std::string markdown = decenteringTableMarkdown(rows, decentredSensor(sensor), request.frames);
    writeFileAtomically(joinPath(out, "table.md"), markdown);
    writeJsonFile(joinPath(out, "table.json"), toJson(rows, decentredSensor(sensor)));
    return markdown;
  }
  const auto rows = runHe2016Experiment(sensor, sky, request.frames, request.seeds, request.seed, progress);
  const std::string markdown = he2016TableMarkdown(rows, sensor);
  writeFileAtomically(joinPath(out, "table.md"), markdown);
  writeJsonFile(joinPath(out, "table.json"), toJson(rows));
  const PaperComputationOptions paper_options{request.frames, request.seeds, request.seed, request.deep_magnitude};
  const auto paper = runHe2016PaperComputation(sensor, sky, catalogFor(kDeepCatalog, sensor.nominal, defaultPatternCacheDir()),
                                               paper_options, progress);
  const std::string paper_markdown = he2016PaperMarkdown(paper, sensor);
  const std::string curve = he2016BandCurveSvg(paper), joint_curve = he2016JointBandCurveSvg(paper);
  writeFileAtomically(joinPath(out, "paper.md"), paper_markdown);
  writeJsonFile(joinPath(out, "paper.json"), toJson(paper));
  writeFileAtomically(joinPath(out, "bands.svg"), curve);
  writeFileAtomically(joinPath(out, "bands-joint.svg"), joint_curve);
  writeFileAtomically(joinPath(out, "report.html"), he2016ExperimentHtml(paper_markdown, curve + joint_curve));
  return markdown + "\n" + paper_markdown;
}

ProgressLine::ProgressLine(std::string label, int total, bool quiet)
    : label_(std::move(label)), total_(total), quiet_(quiet), terminal_(::isatty(STDERR_FILENO) != 0) {}

void ProgressLine::step() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++done_;
  if (quiet_ || total_ <= 0) return;
  const int percent = 100 * done_ / total_;
  if (terminal_) {
    if (percent == last_percent_) return;
    const int filled = percent / 4;
    std::fprintf(stderr, "\r%-10s [%s%s] %3d%% (%d/%d)", label_.c_str(), std::string(filled, '#').c_str(),
                 std::string(25 - filled, '.').c_str(), percent, done_, total_);
    std::fflush(stderr);
  } else if (percent / 25 != last_percent_ / 25 || done_ == total_) {
    std::fprintf(stderr, "%s: %d/%d\n", label_.c_str(), done_, total_);
  }
  last_percent_ = percent;
}

void ProgressLine::finish() {
  if (!quiet_ && terminal_ && total_ > 0) std::fprintf(stderr, "\n");
}

}  // namespace starcal
