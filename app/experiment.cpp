#include "experiment.hpp"

#include <cmath>
#include <cstdio>
#include <random>

#include "pipeline.hpp"
#include "starcal/error.hpp"
#include "starcal/parallel.hpp"
#include "starcal/render.hpp"

namespace starcal::cli {
namespace {

struct PaperRow {
  StarSelection selection;
  double df, accuracy;
};
const PaperRow kPaperTable2[] = {{StarSelection::kCase1, 0.8816, 0.0116},
                                 {StarSelection::kCase2, 0.9261, 0.0561},
                                 {StarSelection::kCase3, 0.9924, 0.1224}};

std::vector<Identification> identificationsOf(const std::vector<SimulatedFrame>& frames) {
  std::vector<Identification> ids;
  for (const auto& f : frames) ids.push_back(f.identification);
  return ids;
}

// Standard deviation over the fits of each parameter, beside its mean standard error.
std::vector<TableRow::ParameterCheck> parameterChecks(const std::vector<CalibrationResult>& fits) {
  std::vector<TableRow::ParameterCheck> checks;
  if (fits.size() < 2) return checks;
  for (std::size_t a = 0; a < fits.front().parameters.size(); ++a) {
    TableRow::ParameterCheck check{fits.front().parameters[a], 0.0, 0.0};
    double mean = 0.0, mean_square = 0.0;
    for (const auto& fit : fits) {
      const auto index = static_cast<Eigen::Index>(a);
      mean += fit.values[index] / fits.size();
      mean_square += fit.values[index] * fit.values[index] / fits.size();
      check.mean_standard_error += fit.standard_errors[index] / fits.size();
    }
    // Sample standard deviation (n - 1): with 20 seeds the plain one reads 2.5 % low.
    check.spread = std::sqrt(std::max(0.0, mean_square - mean * mean) * fits.size() / (fits.size() - 1.0));
    checks.push_back(check);
  }
  return checks;
}

}  // namespace

std::vector<SimulatedFrame> simulateFrames(const Sensor& sensor, const StarCatalog& catalog,
                                           const FieldDatabases& databases, const std::vector<Attitude>& attitudes,
                                           std::uint64_t seed, CentroidMethod method) {
  const DetectOptions detect_options = detectOptionsFor(sensor, method);
  std::vector<SimulatedFrame> frames(attitudes.size());
  parallelFor(static_cast<int>(attitudes.size()), defaultThreadCount(), [&](int i) {
    RenderedFrame frame = renderFrame(sensor, catalog, attitudes[i], frameSeed(seed, i));
    frames[i].spots = detectSpots(countsFromFrame(frame), detect_options);
    frames[i].identification =
        identifyStars(frames[i].spots, sensor.nominal, catalog, databases, identifyOptionsFor(sensor.nominal, 0.10));
    frames[i].identification.image = frameStem(i);
    frames[i].truth = std::move(frame.truth);
  });
  return frames;
}

std::vector<TableRow> runHe2016Experiment(const Sensor& sensor, const StarCatalog& catalog, int frame_count, int seeds,
                                          std::uint64_t first_seed,
                                          const std::function<void(const std::string&)>& progress) {
  const FieldDatabases databases(catalog, sensor.nominal, 0.10, "");
  std::vector<TableRow> rows;
  const double true_df = sensor.truth.focal_mm - sensor.nominal.focal_mm;
  auto run_variant = [&](const std::string& variant, int repetitions, auto attitudes_for_seed) {
    std::vector<std::vector<CalibrationResult>> results(std::size(kTable2Fits));
    std::vector<std::string> reasons(std::size(kTable2Fits));
    std::vector<double> floor_arcsec(std::size(kTable2Fits), 0.0);
    for (int s = 0; s < repetitions; ++s) {
      const std::uint64_t seed = first_seed + s;
      if (progress) {
        progress(variant + ", seed " + std::to_string(seed) + " (" + std::to_string(s + 1) + " of " + std::to_string(repetitions) +
                 ")");
      }
      const auto frames = simulateFrames(sensor, catalog, databases, attitudes_for_seed(seed), seed,
                                         CentroidMethod::kGaussianFit);
      const auto calibration_frames = calibrationFrames(identificationsOf(frames), catalog);
      for (std::size_t k = 0; k < std::size(kTable2Fits); ++k) {
        CalibrationOptions options;
        options.model = kTable2Fits[k].model;
        options.selection = kTable2Fits[k].selection;
        try {
          results[k].push_back(calibrate(calibration_frames, sensor.nominal, options));
          if (kTable2Fits[k].selection == StarSelection::kAll) {
            floor_arcsec[k] += pairAngleRmsArcsec(calibration_frames, sensor.truth) / repetitions;
          }
        } catch (const NoSolutionError& error) {
          reasons[k] = error.what();
        }
      }
    }
    for (std::size_t k = 0; k < std::size(kTable2Fits); ++k) {
      TableRow row;
      row.variant = variant;
      row.selection = toString(kTable2Fits[k].selection);
      row.model = toString(kTable2Fits[k].model);
      for (const auto& p : kPaperTable2) {
        if (p.selection == kTable2Fits[k].selection && kTable2Fits[k].model == CalibrationModel::kPaper) {
          row.paper_df_mm = p.df;
          row.paper_accuracy_mm = p.accuracy;
        }
      }
      const auto& fits = results[k];
      row.seeds = static_cast<int>(fits.size());
      row.determined = !fits.empty() && reasons[k].empty();
      row.reason = reasons[k];
      row.rms_true_camera_arcsec = floor_arcsec[k];
      if (!fits.empty()) {
        double sum_error2 = 0;
        for (const auto& fit : fits) {
          const double df = fit.camera.focal_mm - sensor.nominal.focal_mm;
          row.df_mm += df / fits.size();
          row.error_mm += (df - true_df) / fits.size();
          sum_error2 += (df - true_df) * (df - true_df);
          row.standard_error_mm += fit.standard_errors[0] / fits.size();
          row.q1 += fit.camera.q1 / fits.size();
          row.cx_error_mm += (fit.camera.cx_mm - sensor.truth.cx_mm) / fits.size();
          row.cy_error_mm += (fit.camera.cy_mm - sensor.truth.cy_mm) / fits.size();
          row.rms_after_arcsec += fit.rms_after_arcsec / fits.size();
          row.frames += fit.frames;
          row.pairs += fit.pairs;
        }
        row.spread_mm = fits.size() > 1 ? std::sqrt(std::max(0.0, sum_error2 / fits.size() - row.error_mm * row.error_mm)) : 0.0;
        row.parameters = parameterChecks(fits);
        row.frames /= static_cast<int>(fits.size());  // means over the seeds
        row.pairs /= static_cast<int>(fits.size());
      }
      rows.push_back(row);
    }
  };
  run_variant("A: fixed RA 10, Dec 35", 1, [&](std::uint64_t) {
    return std::vector<Attitude>(frame_count, Attitude{10.0, 35.0, 0.0});
  });
  run_variant("B: random attitudes", seeds, [&](std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<Attitude> attitudes;
    for (int i = 0; i < frame_count; ++i) attitudes.push_back(randomAttitude(rng));
    return attitudes;
  });
  return rows;
}

std::string tableMarkdown(const std::vector<TableRow>& rows, const Sensor& sensor) {
  std::string md;
  char line[1024];
  std::snprintf(line, sizeof line,
                "# He et al. 2016, Table 2, reproduced through render -> detect -> identify -> calibrate\n\n"
                "True df = %.4f mm (nominal f %.2f mm, true f %.2f mm), true principal point (%.3f, %.3f) mm, "
                "true q1 = %.2e mm^-2. beta_max = %.3f deg (eq. 15, epsilon 0.05 mm).\n"
                "Errors are estimate minus truth; values are means over the seeds, spread is the standard deviation "
                "of the error over seeds; standard errors account for pairs sharing stars (see below).\n\n",
                sensor.truth.focal_mm - sensor.nominal.focal_mm, sensor.nominal.focal_mm, sensor.truth.focal_mm,
                sensor.truth.cx_mm, sensor.truth.cy_mm, sensor.truth.q1,
                betaMaxRad(5e-4, sensor.nominal.focal_mm, 0.05) * 180.0 / 3.14159265358979);
  md += line;
  md += "| variant | selection | model | seeds | frames | pairs | est. df (mm) | error (mm) | std. error (mm) | spread (mm) | "
        "cx, cy error (um) | q1 | rms after (\") | rms, true camera (\") | paper df / accuracy (mm) |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    const std::string paper = r.paper_df_mm > 0 ? std::to_string(r.paper_df_mm).substr(0, 6) + " / " +
                                                      std::to_string(r.paper_accuracy_mm).substr(0, 6)
                                                : "-";
    if (!r.determined) {
      std::snprintf(line, sizeof line, "| %s | %s | %s | - | - | - | not determined | - | - | - | - | - | - | - | %s |\n",
                    r.variant.c_str(), r.selection.c_str(), r.model.c_str(), paper.c_str());
      md += line;
      md += "|  | | | | | | *" + r.reason + "* | | | | | | | | |\n";
      continue;
    }
    std::snprintf(line, sizeof line,
                  "| %s | %s | %s | %d | %d | %d | %.4f | %+.5f | %.5f | %.5f | %+.2f, %+.2f | %s | %.2f | %s | %s |\n",
                  r.variant.c_str(), r.selection.c_str(), r.model.c_str(), r.seeds, r.frames, r.pairs, r.df_mm,
                  r.error_mm, r.standard_error_mm, r.spread_mm, r.cx_error_mm * 1e3, r.cy_error_mm * 1e3,
                  r.model == "joint" ? (std::to_string(r.q1 * 1e4).substr(0, 6) + "e-4").c_str() : "(0)",
                  r.rms_after_arcsec,
                  r.rms_true_camera_arcsec > 0 ? std::to_string(r.rms_true_camera_arcsec).substr(0, 5).c_str() : "-",
                  paper.c_str());
    md += line;
  }
  md += "\nStandard errors against the spread over seeds (spread / mean standard error; near 1 when the standard "
        "errors are right):\n\n| variant | selection | model | parameter | mean std. error | spread | ratio |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    for (const auto& p : r.parameters) {
      std::snprintf(line, sizeof line, "| %s | %s | %s | %s | %.4g | %.4g | %.2f |\n", r.variant.c_str(), r.selection.c_str(),
                    r.model.c_str(), p.name.c_str(), p.mean_standard_error, p.spread,
                    p.mean_standard_error > 0 ? p.spread / p.mean_standard_error : 0.0);
      md += line;
    }
  }
  return md;
}

nlohmann::json tableJson(const std::vector<TableRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : rows) {
    nlohmann::json parameters = nlohmann::json::array();
    for (const auto& p : r.parameters) {
      parameters.push_back({{"name", p.name},
                            {"mean_standard_error", p.mean_standard_error},
                            {"spread_over_seeds", p.spread},
                            {"spread_over_standard_error", p.mean_standard_error > 0 ? p.spread / p.mean_standard_error : 0.0}});
    }
    out.push_back({{"parameters", parameters},
                   {"variant", r.variant},
                   {"selection", r.selection},
                   {"model", r.model},
                   {"determined", r.determined},
                   {"reason", r.reason},
                   {"seeds", r.seeds},
                   {"frames", r.frames},
                   {"pairs", r.pairs},
                   {"estimated_df_mm", r.df_mm},
                   {"error_mm", r.error_mm},
                   {"standard_error_mm", r.standard_error_mm},
                   {"spread_over_seeds_mm", r.spread_mm},
                   {"q1", r.q1},
                   {"cx_error_mm", r.cx_error_mm},
                   {"cy_error_mm", r.cy_error_mm},
                   {"residual_rms_after_arcsec", r.rms_after_arcsec},
                   {"residual_rms_true_camera_arcsec", r.rms_true_camera_arcsec},
                   {"paper_df_mm", r.paper_df_mm},
                   {"paper_accuracy_mm", r.paper_accuracy_mm}});
  }
  return out;
}

}  // namespace starcal::cli
