#include "starcal/experiment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/frames.hpp"
#include "starcal/parallel.hpp"

namespace starcal {

std::vector<CalibrationFrame> simulateCalibrationFrames(const FrameStages& stages, const std::vector<Attitude>& attitudes,
                                                        std::uint64_t seed) {
  std::vector<Identification> ids(attitudes.size());
  parallelFor(static_cast<int>(attitudes.size()), defaultThreadCount(), [&](int i) {
    ids[i] = simulateFrame(stages, attitudes[i], frameSeed(seed, i)).identification;
    ids[i].image = frameStem(i);
  });
  return calibrationFrames(ids, stages.catalog);
}

nlohmann::json toJson(const OverSeeds& over_seeds) {
  return {{"seeds", over_seeds.seeds}, {"mean", over_seeds.mean}, {"spread", over_seeds.spread}};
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

OverSeeds overSeeds(const std::vector<double>& values) {
  OverSeeds summary;
  summary.seeds = static_cast<int>(values.size());
  for (double v : values) summary.mean += v / values.size();
  summary.spread = sampleStandardDeviation(values);
  return summary;
}

namespace {

// The fits of every seed of one variant, per fit of kTable2Fits.
struct VariantFits {
  std::vector<std::vector<CalibrationResult>> results = std::vector<std::vector<CalibrationResult>>(std::size(kTable2Fits));
  std::vector<std::string> reasons = std::vector<std::string>(std::size(kTable2Fits));
  std::vector<double> floor_arcsec = std::vector<double>(std::size(kTable2Fits), 0.0);
};

void addSeed(const std::vector<CalibrationFrame>& frames, const Sensor& sensor, int repetitions, VariantFits& fits) {
  const auto outcomes = calibrateTable2Fits(frames, sensor.nominal, DistortionModel::kRadial);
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

// Standard deviation over the fits of each parameter, beside its mean standard error.
std::vector<TableRow::ParameterCheck> parameterChecks(const std::vector<CalibrationResult>& fits) {
  std::vector<TableRow::ParameterCheck> checks;
  if (fits.size() < 2) return checks;
  for (std::size_t a = 0; a < fits.front().parameters.size(); ++a) {
    TableRow::ParameterCheck check{parameterName(fits.front().parameters[a]), 0.0, 0.0};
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

// ---------------------------------------------------------------------------------------------
// The paper's own computation of Table 2: per-frame fits at its pointing, averaged.

namespace starcal {
namespace {

// The paper's model, as Table 2 names it (f) and as eqs. 4-6 fit it (f, cx, cy).
constexpr PerFrameFit kPaperFits[] = {PerFrameFit::kPaperFocal, PerFrameFit::kPaperFocalAndPrincipalPoint};

// One frame's fit on the stars `keep` accepts: the focal length, or the reason there is none.
struct FrameFit {
  int stars = 0;
  std::optional<CalibrationResult> result;
  std::string reason;
};
FrameFit fitOneFrame(const CalibrationFrame& frame, const CameraModel& nominal, const CalibrationOptions& options,
                     const StarFilter& keep) {
  CalibrationFrame kept{frame.name, {}, frame.residual_rms_px, frame.identified_focal_scale, frame.parity, frame.sky};
  for (const auto& star : frame.stars) {
    if (keep(star)) kept.stars.push_back(star);
  }
  FrameFit fit;
  fit.stars = static_cast<int>(kept.stars.size());
  try {
    fit.result = calibrateWithPolicy({kept}, nominal, options);
  } catch (const NoSolutionError& error) {
    // The fit's own reason begins by naming its model and selection ("paper model, all stars: "),
    // and its selection here is every star it was given: the caller names the stars instead.
    const std::string reason = error.what();
    const std::size_t named = reason.find(": ");
    fit.reason = named == std::string::npos ? reason : reason.substr(named + 2);
  }
  return fit;
}

// Frames at one pointing through render -> detect -> identify, their stars cut at the magnitude
// the variant calibrates with (the identification may match fainter ones).
std::vector<CalibrationFrame> framesAtPointing(const FrameStages& stages, const Attitude& pointing, int count,
                                               std::uint64_t seed, double magnitude_limit) {
  std::vector<CalibrationFrame> frames =
      simulateCalibrationFrames(stages, std::vector<Attitude>(count, pointing), seed);
  for (auto& frame : frames) {
    std::erase_if(frame.stars, [&](const CalibrationStar& star) {
      return stages.catalog.stars()[stages.catalog.indexOf(star.catalog_id)].vmag > magnitude_limit;
    });
  }
  return frames;
}

// The incidence angle (deg) of the detector's farthest corner through the nominal camera.
double cornerIncidenceDeg(const CameraModel& nominal) {
  double widest = 0.0;
  for (double x : {0.0, static_cast<double>(nominal.width_px)}) {
    for (double y : {0.0, static_cast<double>(nominal.height_px)}) {
      widest = std::max(widest, principalMmFromPixel(nominal, {x, y}).norm());
    }
  }
  return std::atan2(widest, nominal.focal_mm) * kRadToDeg;
}

// The seeds' per-frame averages of one selection, with the error of each seed's mean.
OverSeeds errorOverSeeds(const std::vector<PerFrameAverage>& per_seed, double true_focal_mm) {
  std::vector<double> errors;
  for (const auto& seed : per_seed) {
    if (seed.determined > 0) errors.push_back(seed.mean_focal_mm - true_focal_mm);
  }
  return overSeeds(errors);
}

const PaperCaseResult& caseResult(const PaperVariantResult& variant, StarSelection selection, PerFrameFit fit) {
  for (const auto& c : variant.cases) {
    if (c.selection == selection && c.fit == fit) return c;
  }
  throw std::logic_error("no such case");
}

PaperRatio ratioToCase1(const PaperVariantResult& variant, PerFrameFit fit, StarSelection numerator, double paper_claim,
                        double true_focal_mm) {
  const auto& top = caseResult(variant, numerator, fit).per_seed;
  const auto& bottom = caseResult(variant, StarSelection::kCase1, fit).per_seed;
  std::vector<double> ratios;
  for (std::size_t s = 0; s < top.size(); ++s) {
    if (top[s].determined == 0 || bottom[s].determined == 0) continue;
    const double case1_error = std::abs(bottom[s].mean_focal_mm - true_focal_mm);
    if (case1_error > 0.0) ratios.push_back(std::abs(top[s].mean_focal_mm - true_focal_mm) / case1_error);
  }
  double paper_table = 0.0, paper_case1 = 0.0;
  for (const auto& p : kPaperTable2) {
    if (p.selection == numerator) paper_table = p.accuracy_mm;
    if (p.selection == StarSelection::kCase1) paper_case1 = p.accuracy_mm;
  }
  return {fit, numerator, overSeeds(ratios), paper_claim, paper_table / paper_case1};
}

// Where a paper accuracy falls on one fit's band curve.
PaperPointOnCurve placeOnCurve(const std::vector<BandResult>& bands, PerFrameFit fit, const PaperTable2Row& paper) {
  PaperPointOnCurve point{paper.selection, fit, paper.accuracy_mm};
  std::vector<const BandResult*> curve;
  for (const auto& band : bands) {
    if (band.fit == fit && band.error_mm.seeds > 0) curve.push_back(&band);
  }
  double nearest = 1e300;
  for (const BandResult* band : curve) {
    if (std::abs(band->error_mm.mean - paper.accuracy_mm) < nearest) {
      nearest = std::abs(band->error_mm.mean - paper.accuracy_mm);
      point.nearest_from_deg = band->from_deg;
      point.nearest_to_deg = band->to_deg;
      point.nearest_error_mm = band->error_mm.mean;
    }
  }
  for (std::size_t k = 0; k + 1 < curve.size() && point.reached_at_deg < 0; ++k) {
    const double e0 = curve[k]->error_mm.mean, e1 = curve[k + 1]->error_mm.mean;
    if ((e0 - paper.accuracy_mm) * (e1 - paper.accuracy_mm) > 0.0 || e0 == e1) continue;
    const double c0 = 0.5 * (curve[k]->from_deg + curve[k]->to_deg), c1 = 0.5 * (curve[k + 1]->from_deg + curve[k + 1]->to_deg);
    point.reached_at_deg = c0 + (paper.accuracy_mm - e0) / (e1 - e0) * (c1 - c0);
  }
  return point;
}

// One set of frames at the paper's pointing: its cases per paper fit, and optionally the curve.
class PaperVariantRun {
 public:
  PaperVariantRun(const Sensor& sensor, const StarCatalog& catalog, double magnitude_limit, std::string name)
      : sensor_(sensor),
        databases_(catalog, sensor.nominal, kRenderedFocalTolerance, ""),
        stages_(FrameStages::forSensor(sensor, catalog, databases_, CentroidMethod::kGaussianFit, kRenderedFocalTolerance)) {
    // The identifier verifies down to the magnitude the calibration uses, so that every star
    // the variant counts on can be matched (the catalog's own depth may be shallower).
    stages_.identify_options.verify_magnitude = std::max(stages_.identify_options.verify_magnitude, magnitude_limit);
    result_.name = std::move(name);
    result_.catalog = catalog.description();
    result_.magnitude_limit = magnitude_limit;
    result_.identified_to_magnitude = stages_.identify_options.verify_magnitude;
    result_.catalog_stars_per_case = catalogStarsPerCase(catalog, sensor, kPaperPointing, magnitude_limit);
  }

  void addSeed(const PaperComputationOptions& options, std::uint64_t seed, bool with_bands) {
    const auto frames = framesAtPointing(stages_, kPaperPointing, options.frames, seed, result_.magnitude_limit);
    result_.frames_offered += options.frames;
    result_.frames_solved += static_cast<int>(frames.size());
    addCases(frames);
    if (with_bands) addBands(frames, options.band_width_deg);
  }

  PaperVariantResult finish() {
    const double true_focal = sensor_.truth.focal_mm;
    for (auto& c : result_.cases) c.error_mm = errorOverSeeds(c.per_seed, true_focal);
    for (auto& b : result_.bands) b.error_mm = errorOverSeeds(b.per_seed, true_focal);
    for (PerFrameFit fit : kPaperFits) {
      result_.ratios.push_back(ratioToCase1(result_, fit, StarSelection::kCase2, kPaperClaimedRatioCase2, true_focal));
      result_.ratios.push_back(ratioToCase1(result_, fit, StarSelection::kCase3, kPaperClaimedRatioCase3, true_focal));
      if (result_.bands.empty()) continue;
      for (const auto& paper : kPaperTable2) result_.paper_points.push_back(placeOnCurve(result_.bands, fit, paper));
    }
    return result_;
  }

 private:
  // The paper's model on its three cases, with f alone and with f, cx, cy.
  void addCases(const std::vector<CalibrationFrame>& frames) {
    std::size_t k = 0;
    for (const auto& paper : kPaperTable2) {
      for (PerFrameFit fit : kPaperFits) {
        if (k == result_.cases.size()) result_.cases.push_back({paper.selection, fit, {}, {}, paper.df_mm, paper.accuracy_mm});
        result_.cases[k++].per_seed.push_back(
            averagePerFrameFits(frames, sensor_.nominal, perFrameOptions(fit), caseStars(paper.selection, sensor_.nominal)));
      }
    }
  }

  // The incidence-angle curve: bands of band_width_deg from the centre to the farthest corner,
  // each starting at least half a band inside the corner (a sliver beyond it holds no star).
  void addBands(const std::vector<CalibrationFrame>& frames, double band_width_deg) {
    const double corner = cornerIncidenceDeg(sensor_.nominal);
    std::size_t k = 0;
    for (double from = 0.0; from + 0.5 * band_width_deg < corner; from += band_width_deg) {
      for (PerFrameFit fit : kPerFrameFits) {
        if (k == result_.bands.size()) result_.bands.push_back({from, from + band_width_deg, fit, {}, {}});
        result_.bands[k++].per_seed.push_back(
            averagePerFrameFits(frames, sensor_.nominal, perFrameOptions(fit), incidenceBand(from, from + band_width_deg, sensor_.nominal)));
      }
    }
  }

  const Sensor& sensor_;
  const FieldDatabases databases_;
  FrameStages stages_;
  PaperVariantResult result_;
};

std::string magnitudeText(double magnitude) {
  char text[16];
  std::snprintf(text, sizeof text, "%.1f", magnitude);
  return text;
}

nlohmann::json toJson(const PerFrameAverage& a) {
  return {{"frames", a.frames},
          {"determined", a.determined},
          {"reason", a.reason},
          {"reduced", a.reduced},
          {"note", a.note},
          {"mean_focal_mm", a.mean_focal_mm},
          {"frame_spread_mm", a.frame_spread_mm},
          {"mean_stars", a.mean_stars},
          {"fewest_stars", a.fewest_stars},
          {"most_stars", a.most_stars}};
}

nlohmann::json perSeedJson(const std::vector<PerFrameAverage>& per_seed) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& a : per_seed) out.push_back(toJson(a));
  return out;
}

nlohmann::json toJson(const PaperVariantResult& v) {
  nlohmann::json cases = nlohmann::json::array(), ratios = nlohmann::json::array(), bands = nlohmann::json::array(),
                 points = nlohmann::json::array();
  for (const auto& c : v.cases) {
    cases.push_back({{"selection", toString(c.selection)},
                     {"fit", toString(c.fit)},
                     {"error_mm", toJson(c.error_mm)},
                     {"paper_df_mm", c.paper_df_mm},
                     {"paper_accuracy_mm", c.paper_accuracy_mm},
                     {"per_seed", perSeedJson(c.per_seed)}});
  }
  for (const auto& r : v.ratios) {
    ratios.push_back({{"fit", toString(r.fit)},
                      {"numerator", toString(r.numerator)},
                      {"ratio", toJson(r.ratio)},
                      {"paper_claim", r.paper_claim},
                      {"paper_table", r.paper_table}});
  }
  for (const auto& b : v.bands) {
    bands.push_back({{"from_deg", b.from_deg},
                     {"to_deg", b.to_deg},
                     {"fit", toString(b.fit)},
                     {"error_mm", toJson(b.error_mm)},
                     {"per_seed", perSeedJson(b.per_seed)}});
  }
  for (const auto& p : v.paper_points) {
    points.push_back({{"selection", toString(p.selection)},
                      {"fit", toString(p.fit)},
                      {"paper_accuracy_mm", p.paper_accuracy_mm},
                      {"nearest_band_deg", {p.nearest_from_deg, p.nearest_to_deg}},
                      {"nearest_band_error_mm", p.nearest_error_mm},
                      {"reached_at_deg", p.reached_at_deg}});
  }
  return {{"name", v.name},
          {"catalog", v.catalog},
          {"magnitude_limit", v.magnitude_limit},
          {"identified_to_magnitude", v.identified_to_magnitude},
          {"frames_offered", v.frames_offered},
          {"frames_solved", v.frames_solved},
          {"catalog_stars_per_case", v.catalog_stars_per_case},
          {"cases", cases},
          {"ratios", ratios},
          {"bands", bands},
          {"paper_points_on_curve", points}};
}

}  // namespace

std::string toString(PerFrameFit fit) {
  switch (fit) {
    case PerFrameFit::kPaperFocal: return "paper (f)";
    case PerFrameFit::kPaperFocalAndPrincipalPoint: return "paper (f, cx, cy)";
    case PerFrameFit::kJoint: return "joint";
  }
  return "";
}

CalibrationOptions perFrameOptions(PerFrameFit fit) {
  CalibrationOptions options;
  options.model = fit == PerFrameFit::kJoint ? CalibrationModel::kJoint : CalibrationModel::kPaper;
  options.distortion_model = DistortionModel::kRadial;  // the paper's camera: its joint model is radial
  options.robust = false;
  if (fit == PerFrameFit::kPaperFocal) options.held = kPrincipalPoint;
  return options;
}

StarFilter caseStars(StarSelection selection, const CameraModel& nominal) {
  CalibrationOptions options;
  options.selection = selection;
  return [options, nominal](const CalibrationStar& star) { return selectionKeeps(options, nominal, star); };
}

StarFilter incidenceBand(double from_deg, double to_deg, const CameraModel& nominal) {
  return [=](const CalibrationStar& star) {
    const double alpha_deg = incidenceAngleRad(nominal, star) * kRadToDeg;
    return alpha_deg >= from_deg && alpha_deg < to_deg;
  };
}

PerFrameAverage averagePerFrameFits(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                    const CalibrationOptions& options, const StarFilter& keep) {
  std::vector<FrameFit> fits(frames.size());
  parallelFor(static_cast<int>(frames.size()), defaultThreadCount(),
              [&](int i) { fits[i] = fitOneFrame(frames[i], nominal, options, keep); });
  PerFrameAverage average;
  average.frames = static_cast<int>(frames.size());
  if (frames.empty()) return average;
  average.fewest_stars = fits.front().stars;
  std::vector<double> focal_mm;
  const std::size_t asked = 1 + (options.held.has(CameraParameter::kCx) ? 0 : 2) +
                            (options.model == CalibrationModel::kJoint ? static_cast<std::size_t>(options.distortion_terms) : 0);
  for (const auto& fit : fits) {
    average.mean_stars += static_cast<double>(fit.stars) / frames.size();
    average.fewest_stars = std::min(average.fewest_stars, fit.stars);
    average.most_stars = std::max(average.most_stars, fit.stars);
    if (!fit.result) {
      if (average.reason.empty()) average.reason = fit.reason;
      continue;
    }
    focal_mm.push_back(fit.result->camera.focal_mm);
    if (fit.result->parameters.size() < asked && average.reduced++ == 0) average.note = fit.result->note;
  }
  average.determined = static_cast<int>(focal_mm.size());
  for (double f : focal_mm) average.mean_focal_mm += f / focal_mm.size();
  average.frame_spread_mm = sampleStandardDeviation(focal_mm);
  return average;
}

std::array<int, 3> catalogStarsPerCase(const StarCatalog& catalog, const Sensor& sensor, const Attitude& pointing,
                                       double magnitude) {
  std::array<int, 3> counts{};
  const StarSelection cases[] = {StarSelection::kCase1, StarSelection::kCase2, StarSelection::kCase3};
  for (const auto& visible : catalog.starsOnDetector(sensor.truth, pointing, magnitude)) {
    const CatalogStar& star = catalog.stars()[visible.catalog_index];
    const CalibrationStar at{star.id, visible.pixel.x(), visible.pixel.y(), star.unit};
    for (std::size_t c = 0; c < counts.size(); ++c) counts[c] += caseStars(cases[c], sensor.nominal)(at) ? 1 : 0;
  }
  return counts;
}

double deepMagnitudeForCases(const StarCatalog& deep, const Sensor& sensor, const Attitude& pointing) {
  for (double m = sensor.magnitude_limit; m <= deep.completeToMagnitude(); m += 0.5) {
    const auto counts = catalogStarsPerCase(deep, sensor, pointing, m);
    if (*std::min_element(counts.begin(), counts.end()) >= kStarsPerCaseWanted) return m;
  }
  return deep.completeToMagnitude();
}

PaperTable2Reproduction runHe2016PaperComputation(const Sensor& sensor, const StarCatalog& catalog, const StarCatalog& deep,
                                                  const PaperComputationOptions& options,
                                                  const std::function<void(const std::string&)>& progress) {
  PaperTable2Reproduction out;
  out.options = options;
  const CalibrationOptions defaults;
  out.true_df_mm = sensor.truth.focal_mm - sensor.nominal.focal_mm;
  out.beta_max_deg = betaMaxRad(defaults.q1_for_beta, sensor.nominal.focal_mm, defaults.epsilon_mm) * kRadToDeg;
  out.gamma_deg = defaults.gamma_deg;
  const double deep_magnitude = options.deep_magnitude.value_or(deepMagnitudeForCases(deep, sensor, kPaperPointing));
  out.options.deep_magnitude = deep_magnitude;
  auto run_variant = [&](const StarCatalog& variant_catalog, double magnitude, const std::string& name, bool with_bands) {
    PaperVariantRun run(sensor, variant_catalog, magnitude, name);
    for (int s = 0; s < options.seeds; ++s) {
      if (progress) {
        progress(name + ", seed " + std::to_string(options.first_seed + s) + " (" + std::to_string(s + 1) + " of " +
                 std::to_string(options.seeds) + ")");
      }
      run.addSeed(options, options.first_seed + s, with_bands);
    }
    out.variants.push_back(run.finish());
  };
  run_variant(catalog, sensor.magnitude_limit, "A: RA 10, Dec 35, stars to V " + magnitudeText(sensor.magnitude_limit), false);
  run_variant(deep, deep_magnitude, "A deep: RA 10, Dec 35, deep catalog to V " + magnitudeText(deep_magnitude), true);
  return out;
}

nlohmann::json toJson(const PaperTable2Reproduction& r) {
  nlohmann::json variants = nlohmann::json::array();
  for (const auto& v : r.variants) variants.push_back(toJson(v));
  return {{"frames", r.options.frames},
          {"seeds", r.options.seeds},
          {"first_seed", r.options.first_seed},
          {"deep_magnitude", r.options.deep_magnitude.value_or(0.0)},
          {"band_width_deg", r.options.band_width_deg},
          {"true_df_mm", r.true_df_mm},
          {"beta_max_deg", r.beta_max_deg},
          {"gamma_deg", r.gamma_deg},
          {"pointing", {{"ra_deg", kPaperPointing.ra_deg}, {"dec_deg", kPaperPointing.dec_deg}, {"roll_deg", kPaperPointing.roll_deg}}},
          {"variants", variants}};
}

}  // namespace starcal
