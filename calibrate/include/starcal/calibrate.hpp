#pragma once
// The calibrate stage: focal length, principal point and radial distortion from inter-star
// angular distances (He et al. 2016, eqs. 1-6), with the paper's incidence-angle star selection
// (eq. 15) and a joint model that estimates the distortion instead of avoiding it.
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "starcal/camera.hpp"
#include "starcal/catalog.hpp"
#include "starcal/types.hpp"

namespace starcal {

// One identified star: where it was measured and where the catalog says it is.
struct CalibrationStar {
  StarId catalog_id;
  double x_px = 0.0, y_px = 0.0;
  Eigen::Vector3d reference;  // eq. 2, inertial unit vector
};
struct CalibrationFrame {
  std::string name;
  std::vector<CalibrationStar> stars;
  // The identification's own position residual (px per axis, 0 when unknown): the noise its
  // spots showed, against which the calibration's residual is judged.
  double residual_rms_px = 0.0;
  // The identification's focal length over the nominal one (1 when unknown): the field it found,
  // through which the residual before the calibration is measured.
  double identified_focal_scale = 1.0;
  // 1, or -1 when the frame is a mirror image (its identification's camera): the calibration
  // fits the camera of the frames' parity, whatever the nominal camera says.
  int parity = 1;
  // The time and place whose observed sky the stars' directions are of; unset: catalog places.
  std::optional<Observation> sky = std::nullopt;
};

// Builds calibration frames from identifications (unsolved ones are skipped). A star's direction
// is its catalog place at the identification's epoch, or, for an identification with a time
// and a place (Identification::sky) and the observed sky model, its observed place.
std::vector<CalibrationFrame> calibrationFrames(const std::vector<Identification>& identifications,
                                                const StarCatalog& catalog, SkyModel sky_model = SkyModel::kObserved);

enum class CalibrationModel { kPaper, kJoint };
enum class StarSelection { kCase1, kCase2, kCase3, kAll };
std::string toString(CalibrationModel model);
std::string toString(StarSelection selection);
CalibrationModel calibrationModelFromString(const std::string& name);  // throws InputError
StarSelection starSelectionFromString(const std::string& name);        // throws InputError

// Eq. 15: beta_max = atan(sqrt(epsilon / (q1 f^3))), radians.
double betaMaxRad(double q1_per_mm2, double focal_mm, double epsilon_mm);

// The joint model's radial terms: q1, up to q1..q3.
inline constexpr int kMostDistortionTerms = 3;

struct CalibrationOptions {
  CalibrationModel model = CalibrationModel::kJoint;
  StarSelection selection = StarSelection::kAll;
  double epsilon_mm = 0.05;     // tolerated equivalent focal error for beta_max
  double gamma_deg = 1.0;       // half-width of the case-2 band
  double q1_for_beta = 5e-4;    // q1 used in eq. 15 (the paper's assumed distortion)
  int distortion_terms = 1;     // joint model: q1, or q1..q2, or q1..q3 (Brown-Conrady: k1.., with p1, p2)
  // The camera model fitted: empty for the nominal camera's own (radial unless it says otherwise).
  std::optional<DistortionModel> distortion_model;
  // Parameters kept at their nominal values (f cannot be held: it is what is calibrated).
  CameraParameterSet held;
  // Parameters calibrateWhatTheDataDetermine leaves free whatever the data say (--free).
  CameraParameterSet kept_free;
  bool robust = true;           // Huber weights against the odd bad match
  int max_iterations = 50;
  // The places the frames' stars are taken at (calibrationFrames), said in the result's `sky`.
  SkyModel sky_model = SkyModel::kObserved;
  // Up to this many star pairs, a pass keeps every pair's value (8 bytes each) so that exact
  // medians need no further passes; beyond it they are selected in passes over the pairs.
  // Either way the result is the same, to the bit.
  std::size_t pair_values_kept_at_most = std::size_t{1} << 23;
};
// The options' rules, in the words of their names (distortion_terms, epsilon_mm, gamma_deg,
// hold/free): InputError for a value out of range, UsageError for held and free both naming one
// parameter. Every door checks its options so before a fit.
void validate(const CalibrationOptions& options);

// The names a user chooses the fit by (--model, Python's model=): "paper" (f, cx, cy), "joint"
// (with distortion, in the nominal camera's model), and "radial" or "brown_conrady" (joint, in
// that model).
inline constexpr const char* kCalibrationModelNames[] = {"paper", "joint", "radial", "brown_conrady", "fisheye"};
// Sets options.model and options.distortion_model from one of those names; InputError otherwise.
void chooseModelByName(CalibrationOptions& options, const std::string& name);

// A star's incidence angle (radians) as the paper selects stars by it: through the nominal
// camera, from where the star was measured.
double incidenceAngleRad(const CameraModel& nominal, const CalibrationStar& star);
// Whether options.selection keeps the star (beta_max by eq. 15 from options, gamma from options):
// the rule calibrate() applies, for callers that select or count stars themselves.
bool selectionKeeps(const CalibrationOptions& options, const CameraModel& nominal, const CalibrationStar& star);

struct CalibrationResult {
  CalibrationModel model = CalibrationModel::kJoint;
  StarSelection selection = StarSelection::kAll;
  double beta_max_deg = 0.0;
  CameraModel camera;                    // the estimate (starts from the nominal camera)
  std::vector<CameraParameter> parameters;  // the free parameters, in the order of values
  Eigen::VectorXd values, standard_errors;
  std::string standard_errors_method;  // how the standard errors account for pairs sharing stars
  int covariance_negative_eigenvalues = 0;  // set to zero in the sandwich covariance (0: none)
  Eigen::MatrixXd correlations;
  // The information the pairs carry on the free parameters at the estimate (the sandwich's bread,
  // A = sum psi'(r) g g^T, in the parameters' own units): what `merge` combines shards' fits by.
  Eigen::MatrixXd information;
  int frames = 0, stars = 0, pairs = 0, iterations = 0;
  double rms_before_arcsec = 0.0, rms_after_arcsec = 0.0;
  // The pair-angle RMS the spots' own noise predicts (sqrt(2) x the identifications' position
  // residual, at the nominal pixel scale); 0 when the frames do not say. A residual after the
  // fit far above it means a wrong model or wrong matches, never a good calibration.
  double rms_expected_arcsec = 0.0;
  struct Outlier {
    std::string frame;
    StarId catalog_id;
    double median_residual_arcsec;
  };
  std::vector<Outlier> outliers;
  std::string note;  // set when fewer parameters were fitted than asked for, and why
  // The robust sigma of the pairs' angle errors after the fit (kMadToSigma x their median |error|,
  // arcsec): the residual a model choice compares, untouched by the odd bad match.
  double robust_sigma_after_arcsec = 0.0;
  // How the data chose the camera model, when they were asked to (calibrateWhatTheDataDetermine
  // with no model named): each candidate fitted, the test between them, the one chosen and why.
  struct ModelCandidate {
    std::string model;     // "radial", "brown_conrady"
    int parameters = 0;    // free camera parameters
    double robust_sigma_arcsec = 0.0, rms_after_arcsec = 0.0;
    std::string refused;   // "not determined: ..." or "not tried: ..." (then no residuals)
  };
  struct ModelChoice {
    std::string chosen;
    std::string reason;
    std::vector<ModelCandidate> candidates;
    // The Wald statistic of the terms the larger model adds (p1, p2), with the sandwich
    // covariance, and the threshold it must pass: Schwarz's penalty, (terms) x ln(n), n the
    // measured star coordinates. 0 when the larger model was not fitted.
    double statistic = 0.0, threshold = 0.0;
  };
  std::optional<ModelChoice> model_choice;
  // The sky the frames' star directions are of: "observed sky (12 frames): <corrections>", or
  // kUncorrectedSkyNote and why.
  std::string sky;
  // What its maker knows makes it weak (fits combined that disagree): quality warnings.
  std::vector<std::string> known_problems;
};

// Gauss-Newton from the nominal camera. Throws NoSolutionError (with the reason) when the data
// do not determine the free parameters: too few pairs, degenerate geometry, or divergence.
CalibrationResult calibrate(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                            const CalibrationOptions& options = {});

// RMS inter-star angle error (arcsec) of all in-frame pairs seen through `camera`. Through the
// true camera this is what the centroid errors alone produce: the floor for any calibration.
double pairAngleRmsArcsec(const std::vector<CalibrationFrame>& frames, const CameraModel& camera);

// Every in-frame pair's angle error (arcsec) through `camera`, with the two stars' distances from
// the detector centre (px), for residual-versus-radius plots.
struct PairAngleError {
  double radius_a_px, radius_b_px, error_arcsec;
};
std::vector<PairAngleError> pairAngleErrors(const std::vector<CalibrationFrame>& frames, const CameraModel& camera);

// Like calibrate(), but when the data cannot determine every requested parameter (a narrow field
// with a dozen stars, say) it fits fewer: first without the principal point, then without the
// distortion; a fit that does not converge falls back the same way. Parameters in
// options.kept_free are never dropped, those in options.held never fitted. The result's note
// says what was left out and why. Throws when even f is not determined.
CalibrationResult calibrateWhatTheDataDetermine(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                                const CalibrationOptions& options = {});

// What `frames` say of their sky (CalibrationResult::sky) under `sky_model`.
std::string skyOfFrames(const std::vector<CalibrationFrame>& frames, SkyModel sky_model);

// The calibration policy of every command (run, calibrate, eval-real, experiment): the joint
// model fits what the data determine; the paper's model fits f, cx, cy as the paper does
// (less only where options.held says).
CalibrationResult calibrateWithPolicy(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                      const CalibrationOptions& options = {});

// Residual R_ij = v_i.v_j - w_i.w_j of one pair and its gradient (eq. 4-5): the solver's own
// pair term, for tests.
struct PairResidual {
  double residual;
  Eigen::VectorXd gradient;  // d residual / d (f, cx, cy, q1, q2, q3)
};
PairResidual pairResidual(const CameraModel& camera, const CalibrationStar& a, const CalibrationStar& b);
// The solver's own linearisation of every in-frame pair at `camera`, all six parameters (f, cx,
// cy, q1, q2, q3), Huber-weighted at robust_scale (0: unit weights): the residuals, J^T W r and
// J^T W J, for tests. The solver sums them per star, not per pair.
struct PairLinearisation {
  std::vector<double> residuals;
  Eigen::VectorXd gradient_rhs;  // J^T W r: at unit weights the gradient of (1/2) sum r^2
  Eigen::MatrixXd normal;        // J^T W J
};
PairLinearisation lineariseAllPairs(const std::vector<CalibrationFrame>& frames, const CameraModel& camera,
                                     double robust_scale = 0.0);

// How far a calibration can be trusted: what was held fixed, the standard errors in pixels (f,
// cx, cy; q1 as its displacement at the detector corner) and micrometres, the largest
// correlation, and warnings. Weak: focal length known no better than 0.1 %, a principal point
// no better than 1 % of the diagonal, two parameters correlated beyond 0.98, a sandwich
// covariance that was not positive semi-definite, or fewer than 15 stars.
struct CalibrationQuality {
  std::vector<std::string> held;
  std::vector<std::pair<std::string, double>> standard_errors_px;
  double largest_correlation = 0.0;
  std::string most_correlated;  // "f_mm/q1"
  bool weak = false;
  std::vector<std::string> warnings;
};
CalibrationQuality assessCalibration(const CalibrationResult& result);
// The standard error of a parameter; 0 when it was held.
double standardErrorOf(const CalibrationResult& result, CameraParameter parameter);
nlohmann::json toJson(const CalibrationQuality& quality);
// "quality: good; standard errors f_mm 0.15 px (0.8 um), ...; largest correlation 0.41 (f_mm/q1);
// held: cx_mm", then one "WARNING: ..." line per warning, each line starting with `indent`.
std::string describeQuality(const CalibrationQuality& quality, const CameraModel& camera, const std::string& indent = "");

// Exports: the project's JSON and OpenCV's YAML (readable by cv::FileStorage).
nlohmann::json toJson(const CalibrationResult& result);
nlohmann::json toJson(const CalibrationResult::ModelChoice& choice);
// "model: brown_conrady, chosen by the data: p1, p2 differ from 0 by a Wald statistic of 41.3, above
// 2 ln n = 17.9 (robust residual 3.392" against radial's 3.400")"; empty when no choice was made.
std::string describeModelChoice(const CalibrationResult& result);
// Reads what toJson writes; InputError naming the file and field otherwise.
CalibrationResult calibrationResultFromJson(const nlohmann::json& json, const std::string& file);

// Fits of the same model and selection on disjoint sets of frames (the shards of a campaign),
// combined through their normal equations without the frames: the information-weighted mean of
// their estimates, x = (sum A_k)^-1 sum A_k x_k, with the covariance (sum A_k)^-1 (sum M_k)
// (sum A_k)^-1 from each part's sandwich M_k = A_k C_k A_k (the parts as independent clusters).
// Counts add; residual RMS combine over the pairs. The parts must fit the same parameters
// (NoSolutionError naming the first that does not); the result's note says it was combined.
CalibrationResult combineCalibrations(const std::vector<CalibrationResult>& parts);
// What combining trusts of a part read from a file, checked first: its standard errors positive,
// its information matrix symmetric, positive definite and consistent with those standard errors.
// InputError "<where>: information_matrix is not positive definite ..." naming the field.
void requireCombinable(const CalibrationResult& part, const std::string& where);
// How far each part's fit lies from the other parts' combined (as combineCalibrations combines
// them, so that one wrong part does not move what it is compared with): the chi-square of the
// difference over the sum of the two covariances (its degrees of freedom that sum's rank), the
// probability of a larger one were they fits of one camera, and the parameter furthest off, in
// the difference's standard errors. One part alone agrees (p = 1).
struct PartAgreement {
  double chi_square = 0.0;
  int degrees_of_freedom = 0;
  double p_value = 1.0;
  std::string most_off;  // "f_mm"
  double most_off_standard_errors = 0.0;
};
std::vector<PartAgreement> agreementOfParts(const std::vector<CalibrationResult>& parts);
// Honest parts are refused as disagreeing with probability kDisagreementProbability at most
// whatever their number: each part is tested at kDisagreementProbability / parts (Bonferroni).
inline constexpr double kDisagreementProbability = 1e-3;
bool disagreesBeyondChance(const PartAgreement& agreement, std::size_t parts);
void writeOpenCvYaml(const std::string& path, const CameraModel& camera);

}  // namespace starcal
