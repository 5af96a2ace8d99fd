#include "starcal/experiment.hpp"

#include <cmath>

#include "starcal/files.hpp"
#include "starcal/frames.hpp"
#include "starcal/parallel.hpp"

namespace starcal {
namespace {

// The fits of every seed of one variant, per fit of kTable2Fits.
struct VariantFits {
  std::vector<std::vector<CalibrationResult>> results = std::vector<std::vector<CalibrationResult>>(std::size(kTable2Fits));
  std::vector<std::string> reasons = std::vector<std::string>(std::size(kTable2Fits));
  std::vector<double> floor_arcsec = std::vector<double>(std::size(kTable2Fits), 0.0);
};

std::vector<CalibrationFrame> simulateCalibrationFrames(const FrameStages& stages, const std::vector<Attitude>& attitudes,
                                                        std::uint64_t seed) {
  std::vector<Identification> ids(attitudes.size());
  parallelFor(static_cast<int>(attitudes.size()), defaultThreadCount(), [&](int i) {
    ids[i] = simulateFrame(stages, attitudes[i], frameSeed(seed, i)).identification;
    ids[i].image = frameStem(i);
  });
  return calibrationFrames(ids, stages.catalog);
}

void addSeed(const std::vector<CalibrationFrame>& frames, const Sensor& sensor, int repetitions, VariantFits& fits) {
  const auto outcomes = calibrateTable2Fits(frames, sensor.nominal);
  for (std::size_t k = 0; k < outcomes.size(); ++k) {
    if (!outcomes[k].result) {
      fits.reasons[k] = outcomes[k].reason;
      continue;
    }
    fits.results[k].push_back(*outcomes[k].result);
    if (kTable2Fits[k].selection == StarSelection::kAll) {
      fits.floor_arcsec[k] += pairAngleRmsArcsec(frames, sensor.truth) / repetitions;
    }
  }
}

// The spread over seeds, everywhere: the sample standard deviation (n - 1; with 20 seeds the
// plain one reads 2.5 % low). 0 for fewer than two values.
double sampleStandardDeviation(const std::vector<double>& values) {
  if (values.size() < 2) return 0.0;
  double mean = 0.0, mean_square = 0.0;
  for (double v : values) {
    mean += v / values.size();
    mean_square += v * v / values.size();
  }
  return std::sqrt(std::max(0.0, mean_square - mean * mean) * values.size() / (values.size() - 1.0));
}

// Standard deviation over the fits of each parameter, beside its mean standard error.
std::vector<TableRow::ParameterCheck> parameterChecks(const std::vector<CalibrationResult>& fits) {
  std::vector<TableRow::ParameterCheck> checks;
  if (fits.size() < 2) return checks;
  for (std::size_t a = 0; a < fits.front().parameters.size(); ++a) {
    TableRow::ParameterCheck check{fits.front().parameters[a], 0.0, 0.0};
    std::vector<double> values;
    for (const auto& fit : fits) {
      const auto index = static_cast<Eigen::Index>(a);
      values.push_back(fit.values[index]);
      check.mean_standard_error += fit.standard_errors[index] / fits.size();
    }
    check.spread = sampleStandardDeviation(values);
    checks.push_back(check);
  }
  return checks;
}

// Means over the seeds of one fit.
void averageFits(const std::vector<CalibrationResult>& fits, const Sensor& sensor, TableRow& row) {
  const double true_df = sensor.truth.focal_mm - sensor.nominal.focal_mm;
  std::vector<double> errors;
  for (const auto& fit : fits) {
    const double df = fit.camera.focal_mm - sensor.nominal.focal_mm;
    row.df_mm += df / fits.size();
    row.error_mm += (df - true_df) / fits.size();
    errors.push_back(df - true_df);
    row.standard_error_mm += fit.standard_errors[0] / fits.size();
    row.q1 += fit.camera.q1 / fits.size();
    row.cx_error_mm += (fit.camera.cx_mm - sensor.truth.cx_mm) / fits.size();
    row.cy_error_mm += (fit.camera.cy_mm - sensor.truth.cy_mm) / fits.size();
    row.rms_after_arcsec += fit.rms_after_arcsec / fits.size();
    row.frames += fit.frames;
    row.pairs += fit.pairs;
  }
  row.spread_mm = sampleStandardDeviation(errors);
  row.parameters = parameterChecks(fits);
  row.frames /= static_cast<int>(fits.size());
  row.pairs /= static_cast<int>(fits.size());
}

TableRow rowOf(const std::string& variant, std::size_t k, const VariantFits& fits, const Sensor& sensor) {
  TableRow row;
  row.variant = variant;
  row.selection = toString(kTable2Fits[k].selection);
  row.model = toString(kTable2Fits[k].model);
  for (const auto& p : kPaperTable2) {
    if (p.selection == kTable2Fits[k].selection && kTable2Fits[k].model == CalibrationModel::kPaper) {
      row.paper_df_mm = p.df_mm;
      row.paper_accuracy_mm = p.accuracy_mm;
    }
  }
  const auto& results = fits.results[k];
  row.seeds = static_cast<int>(results.size());
  row.determined = !results.empty() && fits.reasons[k].empty();
  row.reason = fits.reasons[k];
  row.rms_true_camera_arcsec = fits.floor_arcsec[k];
  if (!results.empty()) averageFits(results, sensor, row);
  return row;
}

}  // namespace

std::vector<TableRow> runHe2016Experiment(const Sensor& sensor, const StarCatalog& catalog, int frame_count, int seeds,
                                          std::uint64_t first_seed,
                                          const std::function<void(const std::string&)>& progress) {
  const FieldDatabases databases(catalog, sensor.nominal, kRenderedFocalTolerance, "");
  const FrameStages stages = FrameStages::forSensor(sensor, catalog, databases, CentroidMethod::kGaussianFit, kRenderedFocalTolerance);
  std::vector<TableRow> rows;
  auto run_variant = [&](const std::string& variant, int repetitions, auto attitudes_for_seed) {
    VariantFits fits;
    for (int s = 0; s < repetitions; ++s) {
      const std::uint64_t seed = first_seed + s;
      if (progress) {
        progress(variant + ", seed " + std::to_string(seed) + " (" + std::to_string(s + 1) + " of " +
                 std::to_string(repetitions) + ")");
      }
      addSeed(simulateCalibrationFrames(stages, attitudes_for_seed(seed), seed), sensor, repetitions, fits);
    }
    for (std::size_t k = 0; k < std::size(kTable2Fits); ++k) rows.push_back(rowOf(variant, k, fits, sensor));
  };
  run_variant("A: fixed RA 10, Dec 35", 1,
              [&](std::uint64_t) { return std::vector<Attitude>(frame_count, Attitude{10.0, 35.0, 0.0}); });
  run_variant("B: random attitudes", seeds, [&](std::uint64_t seed) { return randomAttitudes(frame_count, seed); });
  return rows;
}

nlohmann::json toJson(const std::vector<TableRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& r : rows) {
    nlohmann::json parameters = nlohmann::json::array();
    for (const auto& p : r.parameters) {
      parameters.push_back({{"name", p.name},
                            {"mean_standard_error", p.mean_standard_error},
                            {"spread_over_seeds", p.spread},
                            {"spread_over_standard_error", p.ratio()}});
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

}  // namespace starcal
