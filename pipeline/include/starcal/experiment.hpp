#pragma once
// He et al. 2016, Table 2, reproduced through render -> detect -> identify -> calibrate:
// `starcal experiment he2016`. Variant A: the paper's fixed pointing; variant B: random
// attitudes, repeated over seeds. Then the paper's own computation of the table: per-frame fits
// at its pointing, averaged, with the incidence-angle curve behind them.
#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/calibrations.hpp"
#include "starcal/catalog.hpp"
#include "starcal/frames.hpp"
#include "starcal/sensor.hpp"

namespace starcal {

// The paper's Table 2 (df and accuracy in mm) for its three selections.
struct PaperTable2Row {
  StarSelection selection;
  double df_mm, accuracy_mm;
};
inline constexpr PaperTable2Row kPaperTable2[] = {{StarSelection::kCase1, 0.8816, 0.0116},
                                                  {StarSelection::kCase2, 0.9261, 0.0561},
                                                  {StarSelection::kCase3, 0.9924, 0.1224}};

struct TableRow {
  std::string variant, selection, model;
  int seeds = 0, frames = 0, pairs = 0;
  bool determined = false;
  std::string reason;  // when not determined
  double df_mm = 0, error_mm = 0, standard_error_mm = 0, spread_mm = 0;  // means over seeds
  double q1 = 0, cx_error_mm = 0, cy_error_mm = 0, rms_after_arcsec = 0;
  double rms_true_camera_arcsec = 0;  // the centroid-noise floor on the same stars
  double paper_df_mm = -1, paper_accuracy_mm = -1;
  // Each free parameter's spread over the seeds against its mean reported standard error: a
  // ratio near 1 means the standard errors are right.
  struct ParameterCheck {
    std::string name;
    double mean_standard_error = 0, spread = 0;
    double ratio() const { return mean_standard_error > 0 ? spread / mean_standard_error : 0.0; }
  };
  std::vector<ParameterCheck> parameters;
};

// `progress` hears one line per simulated run ("B: random attitudes, seed 3 (2 of 5)").
std::vector<TableRow> runHe2016Experiment(const Sensor& sensor, const StarCatalog& catalog, int frames, int seeds,
                                          std::uint64_t first_seed,
                                          const std::function<void(const std::string&)>& progress = {});
nlohmann::json toJson(const std::vector<TableRow>& rows);

// ---------------------------------------------------------------------------------------------
// The paper's own computation of its Table 2 (section 3): frames at one pointing, each frame
// calibrated alone by least squares (eqs. 1-6) on the stars a case selects, the per-frame focal
// lengths averaged. (The table above pools every frame into one fit instead.)

// Section 3's boresight, RA 10 deg, Dec 35 deg (the paper gives no roll).
inline constexpr Attitude kPaperPointing{10.0, 35.0, 0.0};

// What a per-frame fit frees. The paper's eqs. 4-6 free f, cx and cy, while its Table 2 reports f
// alone, so the fit of f alone (cx, cy held at the nominal values) is computed beside it. The
// joint model frees q1 too, where a frame determines it (calibrateWhatTheDataDetermine).
enum class PerFrameFit { kPaperFocal, kPaperFocalAndPrincipalPoint, kJoint };
inline constexpr PerFrameFit kPerFrameFits[] = {PerFrameFit::kPaperFocal, PerFrameFit::kPaperFocalAndPrincipalPoint,
                                                PerFrameFit::kJoint};
std::string toString(PerFrameFit fit);  // "paper (f)", "paper (f, cx, cy)", "joint"
// Every per-frame fit is plain least squares, as eq. 6 (no robust weights), on the stars given.
CalibrationOptions perFrameOptions(PerFrameFit fit);

// Which stars of a frame a per-frame fit uses.
using StarFilter = std::function<bool(const CalibrationStar&)>;
// The stars of one of the paper's cases, by the rule calibrate() applies (selectionKeeps).
StarFilter caseStars(StarSelection selection, const CameraModel& nominal);
// The stars with from_deg <= incidence angle < to_deg (through the nominal camera, as the cases).
StarFilter incidenceBand(double from_deg, double to_deg, const CameraModel& nominal);

// Per-frame fits of one set of frames, summarised as the paper summarises them.
struct PerFrameAverage {
  int frames = 0;      // frames offered
  int determined = 0;  // frames whose fit was determined: only these are averaged
  std::string reason;  // why the first undetermined frame was not
  int reduced = 0;     // frames fitted with fewer parameters than asked (the joint model's policy)
  std::string note;    // the first such frame's note
  double mean_focal_mm = 0.0;    // the mean of the per-frame focal lengths
  double frame_spread_mm = 0.0;  // their sample standard deviation
  double mean_stars = 0.0;       // stars kept per frame, over every frame offered
  int fewest_stars = 0, most_stars = 0;
};
// Fits every frame alone with `options` on the stars `keep` accepts (on threads; the result does
// not depend on their number).
PerFrameAverage averagePerFrameFits(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                    const CalibrationOptions& options, const StarFilter& keep);

// A mean over seeds and the sample standard deviation (n - 1) around it.
struct OverSeeds {
  int seeds = 0;  // values it is made of
  double mean = 0.0, spread = 0.0;
};
OverSeeds overSeeds(const std::vector<double>& values);
nlohmann::json toJson(const OverSeeds& over_seeds);  // {"seeds", "mean", "spread"}, in every table.json
// The spread over seeds, everywhere: the sample standard deviation (n - 1). 0 for fewer than two.
double sampleStandardDeviation(const std::vector<double>& values);

// Frames rendered, detected and identified at `attitudes` (frame k seeded frameSeed(seed, k)),
// as calibration frames: what every experiment fits.
std::vector<CalibrationFrame> simulateCalibrationFrames(const FrameStages& stages, const std::vector<Attitude>& attitudes,
                                                        std::uint64_t seed);

// Catalog stars no fainter than `magnitude` that land on the detector at `pointing`, per case
// (1, 2, 3 of the paper; selected as calibrate() selects them, from where the true camera puts them).
std::array<int, 3> catalogStarsPerCase(const StarCatalog& catalog, const Sensor& sensor, const Attitude& pointing,
                                       double magnitude);
// The stars each case should hold for the deep-catalog variant. The paper's Fig. 3 shows its
// selected stars, but our copy of the paper has only the figure's caption; its text asks n >= 3
// (eq. 5). Ten is twice what the least squares of f, cx, cy needs (three pairs a parameter: five
// stars).
inline constexpr int kStarsPerCaseWanted = 10;
// The shallowest magnitude, in steps of 0.5 from the sensor's magnitude_limit to where the
// catalog is complete, at which every case holds kStarsPerCaseWanted catalog stars at `pointing`;
// the catalog's completeness when no magnitude does.
double deepMagnitudeForCases(const StarCatalog& deep, const Sensor& sensor, const Attitude& pointing);

struct PaperComputationOptions {
  int frames = 100, seeds = 5;
  std::uint64_t first_seed = 1;
  std::optional<double> deep_magnitude;  // unset: deepMagnitudeForCases (a result's options hold the one used)
  double band_width_deg = 1.0;           // of the incidence-angle curve
};

// One of the paper's cases with one fit, per seed, beside the paper's number for it.
struct PaperCaseResult {
  StarSelection selection = StarSelection::kCase1;
  PerFrameFit fit = PerFrameFit::kPaperFocal;
  std::vector<PerFrameAverage> per_seed;
  OverSeeds error_mm;  // per seed: mean per-frame focal length minus the true one
  double paper_df_mm = 0.0, paper_accuracy_mm = 0.0;
};
// The abstract's and section 3's claim: case 1 is "about 5 times and 10 times" more accurate
// than cases 2 and 3.
inline constexpr double kPaperClaimedRatioCase2 = 5.0;
inline constexpr double kPaperClaimedRatioCase3 = 10.0;
// Case 2 or 3's error over case 1's (absolute values), per seed, beside the paper's claim.
struct PaperRatio {
  PerFrameFit fit = PerFrameFit::kPaperFocal;
  StarSelection numerator = StarSelection::kCase2;
  OverSeeds ratio;
  double paper_claim = 0.0;  // "about 5 times and 10 times" (abstract, section 3)
  double paper_table = 0.0;  // the same ratio of Table 2's own accuracies
};
// One point of the incidence-angle curve: stars with from_deg <= alpha < to_deg.
struct BandResult {
  double from_deg = 0.0, to_deg = 0.0;
  PerFrameFit fit = PerFrameFit::kPaperFocal;
  std::vector<PerFrameAverage> per_seed;
  OverSeeds error_mm;
};
// Where one of the paper's accuracies falls on a fit's curve: the band whose error is nearest it,
// and the incidence angle (band centres joined by straight lines) where the curve first reaches it.
struct PaperPointOnCurve {
  StarSelection selection = StarSelection::kCase1;
  PerFrameFit fit = PerFrameFit::kPaperFocal;
  double paper_accuracy_mm = 0.0;
  double nearest_from_deg = 0.0, nearest_to_deg = 0.0, nearest_error_mm = 0.0;
  double reached_at_deg = -1.0;  // -1: the curve never reaches it
};
struct PaperVariantResult {
  std::string name, catalog;
  double magnitude_limit = 0.0;          // the faintest star the calibration uses
  double identified_to_magnitude = 0.0;  // the faintest the identifier verifies (at least magnitude_limit)
  int frames_offered = 0, frames_solved = 0;  // over all seeds
  std::array<int, 3> catalog_stars_per_case{};
  std::vector<PaperCaseResult> cases;   // per case, per fit
  std::vector<PaperRatio> ratios;       // per paper fit
  std::vector<BandResult> bands;        // empty when the curve is not computed for the variant
  std::vector<PaperPointOnCurve> paper_points;
};
struct PaperTable2Reproduction {
  PaperComputationOptions options;
  double true_df_mm = 0.0, beta_max_deg = 0.0, gamma_deg = 0.0;
  std::vector<PaperVariantResult> variants;
};

// Variant A at the paper's pointing twice: with `catalog` and the stars the sensor's
// magnitude_limit admits; with `deep` to options.deep_magnitude, with the incidence-angle curve.
PaperTable2Reproduction runHe2016PaperComputation(const Sensor& sensor, const StarCatalog& catalog, const StarCatalog& deep,
                                                  const PaperComputationOptions& options,
                                                  const std::function<void(const std::string&)>& progress = {});
nlohmann::json toJson(const PaperTable2Reproduction& reproduction);

}  // namespace starcal
