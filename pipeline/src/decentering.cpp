#include "starcal/decentering.hpp"

#include <cmath>
#include <cstdio>
#include <optional>

#include "starcal/error.hpp"
#include "starcal/frames.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

// The fits compared, in the table's order: a name and its options (empty model: the data's choice).
struct DecenteringFit {
  const char* name;
  CalibrationModel model;
  std::optional<DistortionModel> lens;
};
const DecenteringFit kDecenteringFits[] = {{"paper (f, cx, cy)", CalibrationModel::kPaper, std::nullopt},
                                           {"radial", CalibrationModel::kJoint, DistortionModel::kRadial},
                                           {"brown_conrady", CalibrationModel::kJoint, DistortionModel::kBrownConrady},
                                           {"chosen by the data", CalibrationModel::kJoint, std::nullopt}};

struct FitsOverSeeds {
  std::vector<double> f_um, cx_um, cy_um, p1, p2, rms, f_se_um;
  int brown = 0;
  std::string reason;
};

void addFit(const CalibrationResult& r, const CameraModel& truth, FitsOverSeeds& fits) {
  fits.f_um.push_back((r.camera.focal_mm - truth.focal_mm) * 1e3);
  fits.cx_um.push_back((r.camera.cx_mm - truth.cx_mm) * 1e3);
  fits.cy_um.push_back((r.camera.cy_mm - truth.cy_mm) * 1e3);
  fits.p1.push_back(r.camera.brown.p1);
  fits.p2.push_back(r.camera.brown.p2);
  fits.rms.push_back(r.rms_after_arcsec);
  fits.f_se_um.push_back(standardErrorOf(r, CameraParameter::kFocal) * 1e3);
  fits.brown += r.camera.distortion_model == DistortionModel::kBrownConrady;
}

DecenteringRow rowOf(const DecenteringFit& fit, const FitsOverSeeds& fits) {
  DecenteringRow row;
  row.fit = fit.name;
  row.determined_seeds = static_cast<int>(fits.f_um.size());
  row.reason = fits.reason;
  row.f_error_um = overSeeds(fits.f_um);
  row.cx_error_um = overSeeds(fits.cx_um);
  row.cy_error_um = overSeeds(fits.cy_um);
  row.p1 = overSeeds(fits.p1);
  row.p2 = overSeeds(fits.p2);
  row.rms_after_arcsec = overSeeds(fits.rms);
  row.f_standard_error_um = overSeeds(fits.f_se_um).mean;
  row.brown_conrady_chosen = fits.brown;
  return row;
}

}  // namespace

Sensor decentredSensor(const Sensor& sensor) {
  Sensor out = sensor;
  out.truth = withDistortionModel(sensor.truth, DistortionModel::kBrownConrady);
  out.truth.brown.p1 = kDecenteringP1;
  out.truth.brown.p2 = kDecenteringP2;
  return out;
}

std::vector<DecenteringRow> runDecenteringExperiment(const Sensor& given, const StarCatalog& catalog, int frame_count, int seeds,
                                                     std::uint64_t first_seed,
                                                     const std::function<void(const std::string&)>& progress) {
  const Sensor sensor = decentredSensor(given);
  const FieldDatabases databases(catalog, sensor.nominal, kRenderedFocalTolerance, "");
  const FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  std::vector<FitsOverSeeds> fits(std::size(kDecenteringFits));
  for (int s = 0; s < seeds; ++s) {
    const std::uint64_t seed = first_seed + s;
    if (progress) progress("random attitudes, seed " + std::to_string(seed) + " (" + std::to_string(s + 1) + " of " + std::to_string(seeds) + ")");
    const std::vector<CalibrationFrame> frames = simulateCalibrationFrames(stages, randomAttitudes(frame_count, seed), seed);
    for (std::size_t k = 0; k < std::size(kDecenteringFits); ++k) {
      CalibrationOptions options;
      options.model = kDecenteringFits[k].model;
      options.distortion_model = kDecenteringFits[k].lens;
      try {
        addFit(calibrateWithPolicy(frames, sensor.nominal, options), sensor.truth, fits[k]);
      } catch (const NoSolutionError& error) {
        if (fits[k].reason.empty()) fits[k].reason = error.what();
      }
    }
  }
  std::vector<DecenteringRow> rows;
  for (std::size_t k = 0; k < std::size(kDecenteringFits); ++k) rows.push_back(rowOf(kDecenteringFits[k], fits[k]));
  return rows;
}

nlohmann::json toJson(const std::vector<DecenteringRow>& rows, const Sensor& decentred) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : rows) {
    out.push_back({{"fit", r.fit},
                   {"determined_seeds", r.determined_seeds},
                   {"reason", r.reason},
                   {"f_error_um", toJson(r.f_error_um)},
                   {"f_standard_error_um", r.f_standard_error_um},
                   {"cx_error_um", toJson(r.cx_error_um)},
                   {"cy_error_um", toJson(r.cy_error_um)},
                   {"p1", toJson(r.p1)},
                   {"p2", toJson(r.p2)},
                   {"rms_after_arcsec", toJson(r.rms_after_arcsec)},
                   {"brown_conrady_chosen", r.brown_conrady_chosen}});
  }
  return {{"true_camera", toJson(decentred.truth)}, {"nominal_camera", toJson(decentred.nominal)}, {"rows", out}};
}

std::string decenteringTableMarkdown(const std::vector<DecenteringRow>& rows, const Sensor& decentred, int frames) {
  const CameraModel& t = decentred.truth;
  std::string md;
  char text[512];
  std::snprintf(text, sizeof text,
                "# An unmodelled decentering (he2016 camera, %d frames per seed)\n\n"
                "True camera: f %.4f mm, principal point (%+.4f, %+.4f) mm, Brown-Conrady k1 %.4f, p1 %.1e, p2 %.1e "
                "(OpenCV's units). Errors are the fit minus the truth, mean +- spread over the seeds.\n\n"
                "| fit | seeds | f error (um) | f standard error (um) | cx error (um) | cy error (um) | p1 | p2 | rms after (\") | Brown-Conrady chosen |\n"
                "|---|---|---|---|---|---|---|---|---|---|\n",
                frames, t.focal_mm, t.cx_mm, t.cy_mm, t.brown.k1, t.brown.p1, t.brown.p2);
  md += text;
  for (const auto& r : rows) {
    if (r.determined_seeds == 0) {
      md += "| " + r.fit + " | 0 | not determined: " + r.reason + " | | | | | | | |\n";
      continue;
    }
    const bool brown = r.fit != "paper (f, cx, cy)" && r.fit != "radial";
    char p[96] = "(0) | (0)";
    if (brown) std::snprintf(p, sizeof p, "%.2e +- %.1e | %.2e +- %.1e", r.p1.mean, r.p1.spread, r.p2.mean, r.p2.spread);
    std::snprintf(text, sizeof text, "| %s | %d | %+.3f +- %.3f | %.3f | %+.2f +- %.2f | %+.2f +- %.2f | %s | %.3f | %d of %d |\n", r.fit.c_str(),
                  r.determined_seeds, r.f_error_um.mean, r.f_error_um.spread, r.f_standard_error_um, r.cx_error_um.mean, r.cx_error_um.spread,
                  r.cy_error_um.mean, r.cy_error_um.spread, p, r.rms_after_arcsec.mean, r.brown_conrady_chosen, r.determined_seeds);
    md += text;
  }
  return md;
}

}  // namespace starcal
