// `starcal experiment ground`: what the atmosphere does to a night-sky calibration, and that
// fitting the observed sky takes it out (ground_test.hpp).
#include <cmath>
#include <cstdio>

#include "starcal/error.hpp"
#include "starcal/ground_test.hpp"
#include "starcal/json_io.hpp"
#include "starcal/parallel.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

struct FitsOverSeeds {
  std::vector<double> f_um, cx_um, cy_um, rms, f_se_um;
  std::string reason;
};

// The joint radial model, as Table 2's joint row: the paper's camera, its own model, so that the
// two skies are compared by one fit.
CalibrationOptions jointRadial() {
  CalibrationOptions options;
  options.model = CalibrationModel::kJoint;
  options.distortion_model = DistortionModel::kRadial;
  return options;
}

void addFit(const std::vector<CalibrationFrame>& frames, const Sensor& sensor, FitsOverSeeds& fits) {
  try {
    const CalibrationResult r = calibrateWithPolicy(frames, sensor.nominal, jointRadial());
    fits.f_um.push_back((r.camera.focal_mm - sensor.truth.focal_mm) * 1e3);
    fits.cx_um.push_back((r.camera.cx_mm - sensor.truth.cx_mm) * 1e3);
    fits.cy_um.push_back((r.camera.cy_mm - sensor.truth.cy_mm) * 1e3);
    fits.rms.push_back(r.rms_after_arcsec);
    fits.f_se_um.push_back(standardErrorOf(r, CameraParameter::kFocal) * 1e3);
  } catch (const NoSolutionError& error) {
    if (fits.reason.empty()) fits.reason = error.what();
  }
}

GroundTestFit fitOf(const FitsOverSeeds& fits) {
  GroundTestFit fit;
  fit.determined_seeds = static_cast<int>(fits.f_um.size());
  fit.reason = fits.reason;
  fit.f_error_um = overSeeds(fits.f_um);
  fit.cx_error_um = overSeeds(fits.cx_um);
  fit.cy_error_um = overSeeds(fits.cy_um);
  fit.rms_after_arcsec = overSeeds(fits.rms);
  fit.f_standard_error_um = overSeeds(fits.f_se_um).mean;
  return fit;
}

nlohmann::json toJson(const GroundTestFit& fit) {
  return {{"determined_seeds", fit.determined_seeds}, {"reason", fit.reason},
          {"f_error_um", toJson(fit.f_error_um)},     {"f_standard_error_um", fit.f_standard_error_um},
          {"cx_error_um", toJson(fit.cx_error_um)},   {"cy_error_um", toJson(fit.cy_error_um)},
          {"rms_after_arcsec", toJson(fit.rms_after_arcsec)}};
}

std::string cellsOf(const GroundTestFit& fit) {
  if (fit.determined_seeds == 0) return "not determined: " + fit.reason + " | | | |";
  char text[256];
  std::snprintf(text, sizeof text, "%+.3f +- %.3f | %.3f | %+.2f, %+.2f | %.2f", fit.f_error_um.mean, fit.f_error_um.spread,
                fit.f_standard_error_um, fit.cx_error_um.mean, fit.cy_error_um.mean, fit.rms_after_arcsec.mean);
  return text;
}

}  // namespace

SkyOptions defaultGroundTestSky() {
  SkyOptions sky;
  sky.where.site = Site{40.0, -105.0, 1600.0};
  sky.time_utc = "2024-03-20T06:00:00";
  return sky;
}

std::vector<GroundTestRow> runGroundTestExperiment(const Sensor& sensor, const StarCatalog& catalog, const SkyOptions& sky,
                                                   int frame_count, int seeds, std::uint64_t first_seed,
                                                   const std::function<void(const std::string&)>& progress) {
  const std::optional<Observation> night = sky.everyFrame();
  if (!night || !night->where.site) throw UsageError("experiment ground: give --time and --site (or neither, for its own night)");
  const ObservedSky observed(*night);
  const FieldDatabases databases(catalog, sensor.nominal, kRenderedFocalTolerance, "");
  FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  stages.sky = sky.where;
  stages.time_utc = sky.time_utc;
  std::vector<GroundTestRow> rows;
  for (double altitude : kGroundTestAltitudesDeg) {
    GroundTestRow row;
    row.altitude_deg = altitude;
    FitsOverSeeds with, without;
    for (int s = 0; s < seeds; ++s) {
      const std::uint64_t seed = first_seed + s;
      if (progress) {
        char text[96];
        std::snprintf(text, sizeof text, "altitude %.0f deg, seed %llu (%d of %d)", altitude, static_cast<unsigned long long>(seed),
                      s + 1, seeds);
        progress(text);
      }
      const std::vector<Attitude> attitudes = groundTestAttitudes(frame_count, seed, observed, altitude);
      std::vector<Identification> ids(attitudes.size());
      parallelFor(frame_count, defaultThreadCount(), [&](int i) {
        ids[i] = simulateFrame(stages, attitudes[i], frameSeed(seed, i)).identification;
        ids[i].image = frameStem(i);
      });
      for (const auto& id : ids) row.frames_identified += id.solved;
      row.frames += frame_count;
      addFit(calibrationFrames(ids, catalog, SkyModel::kObserved), sensor, with);
      addFit(calibrationFrames(ids, catalog, SkyModel::kCatalog), sensor, without);
    }
    row.observed = fitOf(with);
    row.catalog = fitOf(without);
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json toJson(const std::vector<GroundTestRow>& rows, const SkyOptions& sky, const Sensor& sensor) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : rows) {
    out.push_back({{"altitude_deg", r.altitude_deg},
                   {"frames", r.frames},
                   {"frames_identified", r.frames_identified},
                   {"observed_sky", toJson(r.observed)},
                   {"catalog_places", toJson(r.catalog)}});
  }
  return {{"sky", toJson(sky)}, {"corrections", skyCorrectionsText(sky.everyFrame())}, {"true_camera", toJson(sensor.truth)},
          {"rows", out}};
}

std::string groundTestTableMarkdown(const std::vector<GroundTestRow>& rows, const SkyOptions& sky, const Sensor& sensor,
                                    int frames) {
  std::string md;
  char text[2048];
  std::snprintf(text, sizeof text,
                "# The sky a ground test sees (he2016 camera, %d frames per seed)\n\n"
                "Rendered through the atmosphere: %s. Boresights at each altitude, azimuths and rolls random. Each set is "
                "calibrated with the joint radial model twice: against each frame's observed sky (the corrections), and "
                "against the catalog places (none). Errors are the fit minus the truth (f %.4f mm), mean +- spread over "
                "the seeds; the paper's Table 2 gives the focal error of its calibration stars as 11.6 um at best "
                "(case 1), which an uncorrected sky adds to.\n\n"
                "| altitude | identified | f error with (um) | f standard error (um) | principal point error with (cx, cy um) | "
                "rms after (\") | f error without (um) | f standard error (um) | principal point error without (cx, cy um) | "
                "rms after (\") |\n|---|---|---|---|---|---|---|---|---|---|\n",
                frames, skyCorrectionsText(sky.everyFrame()).c_str(), sensor.truth.focal_mm);
  md += text;
  for (const auto& r : rows) {
    std::snprintf(text, sizeof text, "| %.0f deg | %d of %d | ", r.altitude_deg, r.frames_identified, r.frames);
    md += text + cellsOf(r.observed) + " | " + cellsOf(r.catalog) + " |\n";
  }
  return md;
}

}  // namespace starcal
