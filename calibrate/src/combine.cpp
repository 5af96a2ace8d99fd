// Fits on disjoint frames combined through their normal equations: what `merge` does for a
// campaign too large to fit again from its frames.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

std::string parameterList(const std::vector<CameraParameter>& parameters) {
  std::string list;
  for (CameraParameter p : parameters) {
    if (!list.empty()) list += ", ";
    list += parameterName(p);
  }
  return list;
}

// The same fit on every part: model, selection and the parameters it left free.
void requireSameFit(const std::vector<CalibrationResult>& parts) {
  const CalibrationResult& first = parts.front();
  for (std::size_t k = 1; k < parts.size(); ++k) {
    const CalibrationResult& part = parts[k];
    if (part.model != first.model || part.selection != first.selection) {
      throw NoSolutionError("part " + std::to_string(k + 1) + " is a " + toString(part.model) + " " + toString(part.selection) +
                            " fit, part 1 a " + toString(first.model) + " " + toString(first.selection) + " one");
    }
    if (part.parameters != first.parameters) {
      throw NoSolutionError("part " + std::to_string(k + 1) + " fitted " + parameterList(part.parameters) + ", part 1 " +
                            parameterList(first.parameters) + ": their normal equations do not add");
    }
  }
}

// A part's covariance C_k from its standard errors and correlations (as its JSON carries them).
Eigen::MatrixXd covarianceOf(const CalibrationResult& part) {
  const Eigen::VectorXd& se = part.standard_errors;
  return se.asDiagonal() * part.correlations * se.asDiagonal();
}

// sqrt(sum weight_k value_k^2 / sum weight_k): RMS values over their pairs (or frames).
double pooledRms(const std::vector<CalibrationResult>& parts, double CalibrationResult::*value, int CalibrationResult::*weight) {
  double sum = 0.0, total = 0.0;
  for (const auto& part : parts) {
    sum += static_cast<double>(part.*weight) * (part.*value) * (part.*value);
    total += static_cast<double>(part.*weight);
  }
  return total > 0.0 ? std::sqrt(sum / total) : 0.0;
}

void setCovariance(const Eigen::MatrixXd& covariance, CalibrationResult& result) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (covariance + covariance.transpose()));
  Eigen::VectorXd values = eigen.eigenvalues();
  result.covariance_negative_eigenvalues = 0;
  for (Eigen::Index k = 0; k < values.size(); ++k) {
    if (values[k] < 0.0) {
      values[k] = 0.0;
      ++result.covariance_negative_eigenvalues;
    }
  }
  const Eigen::MatrixXd cleaned = eigen.eigenvectors() * values.asDiagonal() * eigen.eigenvectors().transpose();
  const Eigen::Index n = cleaned.rows();
  result.standard_errors.resize(n);
  result.correlations.resize(n, n);
  for (Eigen::Index a = 0; a < n; ++a) result.standard_errors[a] = std::sqrt(cleaned(a, a));
  for (Eigen::Index a = 0; a < n; ++a) {
    for (Eigen::Index b = 0; b < n; ++b) {
      const double scale = result.standard_errors[a] * result.standard_errors[b];
      result.correlations(a, b) = scale > 0.0 ? cleaned(a, b) / scale : (a == b ? 1.0 : 0.0);
    }
  }
}

// Q(a, x), the regularised upper incomplete gamma function (Numerical Recipes' gammq): its
// series below x = a + 1, Lentz's continued fraction above.
double upperGammaRegularised(double a, double x) {
  if (x <= 0.0) return 1.0;
  const double prefactor = std::exp(a * std::log(x) - x - std::lgamma(a));
  if (x < a + 1.0) {
    double term = 1.0 / a, sum = term;
    for (int n = 1; n < 10000 && std::abs(term) > 1e-17 * sum; ++n) {
      term *= x / (a + n);
      sum += term;
    }
    return std::clamp(1.0 - sum * prefactor, 0.0, 1.0);
  }
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / kTiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    c = b + an / c;
    d = 1.0 / (std::abs(d) < kTiny ? kTiny : d);
    c = std::abs(c) < kTiny ? kTiny : c;
    h *= d * c;
    if (std::abs(d * c - 1.0) < 1e-16) break;
  }
  return std::clamp(prefactor * h, 0.0, 1.0);
}

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", value);
  return text;
}

// An information matrix scaled to a unit diagonal with an eigenvalue below this is singular to
// the precision of its entries.
constexpr double kSingularEigenvalue = 1e-12;

// The sandwich's standard errors against the information matrix's own, s_a^2 / (A^-1)_aa: one
// variance scale for every parameter were the errors the model's; the sandwich departs from it
// by the pairs sharing stars, up to a factor 400 between parameters in honest fits with a
// repaired covariance. Beyond kScaleSpread the matrix is not the one these errors came from.
constexpr double kScaleSpread = 1e6;

void requireConsistentWithStandardErrors(const CalibrationResult& part, const std::string& where) {
  const Eigen::VectorXd inverse = part.information.inverse().diagonal();
  const Eigen::ArrayXd scale = part.standard_errors.array().square() / inverse.array();
  if (!scale.allFinite() || !(scale.minCoeff() > 0.0) || scale.maxCoeff() > kScaleSpread * scale.minCoeff()) {
    Eigen::Index low = 0, high = 0;
    scale.minCoeff(&low);
    scale.maxCoeff(&high);
    throw InputError(where + ": information_matrix is not consistent with the standard errors (squared standard error over the " +
                     "inverse's diagonal " + number(scale[low]) + " for " + parameterName(part.parameters[static_cast<std::size_t>(low)]) + ", " +
                     number(scale[high]) + " for " + parameterName(part.parameters[static_cast<std::size_t>(high)]) + "; one scale expected)");
  }
}

}  // namespace

void requireCombinable(const CalibrationResult& part, const std::string& where) {
  const Eigen::Index n = static_cast<Eigen::Index>(part.parameters.size());
  const Eigen::MatrixXd& a = part.information;
  for (Eigen::Index k = 0; k < n; ++k) {
    const std::string name = parameterName(part.parameters[static_cast<std::size_t>(k)]);
    if (!(part.standard_errors[k] > 0.0)) {
      throw InputError(where + ": parameters." + name + ".standard_error " + number(part.standard_errors[k]) + " is not positive");
    }
    if (!(a(k, k) > 0.0)) {
      throw InputError(where + ": information_matrix is not positive definite (its diagonal entry for " + name + " is " +
                       number(a(k, k)) + ")");
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = i + 1; j < n; ++j) {
      if (std::abs(a(i, j) - a(j, i)) > 1e-9 * std::sqrt(a(i, i) * a(j, j))) {
        throw InputError(where + ": information_matrix is not symmetric (row " + std::to_string(i) + " column " + std::to_string(j) +
                         " " + number(a(i, j)) + ", row " + std::to_string(j) + " column " + std::to_string(i) + " " + number(a(j, i)) + ")");
      }
    }
  }
  // Scaled to a unit diagonal, its smallest eigenvalue says how near singular it is, whatever
  // the parameters' units.
  const Eigen::VectorXd scale = a.diagonal().cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd unit = scale.asDiagonal() * a * scale.asDiagonal();
  const double smallest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (unit + unit.transpose())).eigenvalues().minCoeff();
  if (!(smallest > kSingularEigenvalue)) {
    throw InputError(where + ": information_matrix is not positive definite (smallest eigenvalue " + number(smallest) +
                     " at a unit diagonal): singular, or not the fit's");
  }
  requireConsistentWithStandardErrors(part, where);
}

namespace {

// The chi-square of `difference` over `covariance`; directions it does not bound (eigenvalues
// set to zero by the covariance repair) carry no test.
PartAgreement chiSquareOf(const Eigen::VectorXd& difference, const Eigen::MatrixXd& covariance, const std::vector<CameraParameter>& parameters) {
  PartAgreement agreement;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (covariance + covariance.transpose()));
  const Eigen::VectorXd& variances = eigen.eigenvalues();
  const Eigen::VectorXd along = eigen.eigenvectors().transpose() * difference;
  for (Eigen::Index k = 0; k < variances.size(); ++k) {
    if (variances[k] > 1e-12 * variances.maxCoeff()) {
      agreement.chi_square += along[k] * along[k] / variances[k];
      ++agreement.degrees_of_freedom;
    }
  }
  for (Eigen::Index k = 0; k < difference.size(); ++k) {
    const double off = std::abs(difference[k]) / std::sqrt(covariance(k, k));
    if (off >= agreement.most_off_standard_errors) {
      agreement.most_off_standard_errors = off;
      agreement.most_off = parameterName(parameters[static_cast<std::size_t>(k)]);
    }
  }
  if (agreement.degrees_of_freedom > 0) {
    agreement.p_value = upperGammaRegularised(0.5 * agreement.degrees_of_freedom, 0.5 * agreement.chi_square);
  }
  return agreement;
}

}  // namespace

std::vector<PartAgreement> agreementOfParts(const std::vector<CalibrationResult>& parts) {
  std::vector<PartAgreement> agreements(parts.size());
  if (parts.size() < 2) return agreements;
  requireSameFit(parts);
  const Eigen::Index n = static_cast<Eigen::Index>(parts.front().parameters.size());
  Eigen::MatrixXd information = Eigen::MatrixXd::Zero(n, n), meat = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd weighted_values = Eigen::VectorXd::Zero(n);
  for (const auto& part : parts) {
    information += part.information;
    weighted_values += part.information * part.values;
    meat += part.information * covarianceOf(part) * part.information;
  }
  // The others' combination: the sums without the part (as combineCalibrations forms them).
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const CalibrationResult& part = parts[k];
    const Eigen::LDLT<Eigen::MatrixXd> others(information - part.information);
    const Eigen::VectorXd others_values = others.solve(weighted_values - part.information * part.values);
    const Eigen::MatrixXd inverse = others.solve(Eigen::MatrixXd::Identity(n, n));
    const Eigen::MatrixXd others_covariance = inverse * (meat - part.information * covarianceOf(part) * part.information) * inverse;
    agreements[k] = chiSquareOf(part.values - others_values, covarianceOf(part) + others_covariance, part.parameters);
  }
  return agreements;
}

bool disagreesBeyondChance(const PartAgreement& agreement, std::size_t parts) {
  return agreement.p_value < kDisagreementProbability / static_cast<double>(std::max<std::size_t>(parts, 1));
}

CalibrationResult combineCalibrations(const std::vector<CalibrationResult>& parts) {
  if (parts.empty()) throw NoSolutionError("no fits to combine");
  requireSameFit(parts);
  const CalibrationResult& first = parts.front();
  const Eigen::Index n = static_cast<Eigen::Index>(first.parameters.size());
  Eigen::MatrixXd information = Eigen::MatrixXd::Zero(n, n), meat = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd weighted_values = Eigen::VectorXd::Zero(n);
  CalibrationResult result;
  result.model = first.model;
  result.selection = first.selection;
  result.beta_max_deg = first.beta_max_deg;
  result.parameters = first.parameters;
  for (const auto& part : parts) {
    if (part.information.rows() != n || part.information.cols() != n) {
      throw NoSolutionError("a part carries no information matrix over its " + std::to_string(n) + " parameters");
    }
    information += part.information;
    weighted_values += part.information * part.values;
    meat += part.information * covarianceOf(part) * part.information;
    result.frames += part.frames;
    result.stars += part.stars;
    result.pairs += part.pairs;
    result.iterations = std::max(result.iterations, part.iterations);
    result.outliers.insert(result.outliers.end(), part.outliers.begin(), part.outliers.end());
  }
  const Eigen::LDLT<Eigen::MatrixXd> solver(information);
  if (solver.info() != Eigen::Success) throw NoSolutionError("the parts' summed information matrix is singular");
  result.values = solver.solve(weighted_values);
  const Eigen::MatrixXd inverse = solver.solve(Eigen::MatrixXd::Identity(n, n));
  if (!result.values.allFinite() || !inverse.allFinite()) throw NoSolutionError("the parts' summed information matrix is singular");
  setCovariance(inverse * meat * inverse, result);
  result.information = information;
  result.camera = first.camera;  // the parameters not fitted are the same in every part
  for (Eigen::Index a = 0; a < n; ++a) setParameter(result.camera, result.parameters[a], result.values[a]);
  result.rms_before_arcsec = pooledRms(parts, &CalibrationResult::rms_before_arcsec, &CalibrationResult::pairs);
  result.rms_after_arcsec = pooledRms(parts, &CalibrationResult::rms_after_arcsec, &CalibrationResult::pairs);
  // Unknown (0) in any part is unknown for the whole, as for frames that do not say.
  const bool expected_known = std::all_of(parts.begin(), parts.end(), [](const auto& part) { return part.rms_expected_arcsec > 0.0; });
  result.rms_expected_arcsec = expected_known ? pooledRms(parts, &CalibrationResult::rms_expected_arcsec, &CalibrationResult::frames) : 0.0;
  result.standard_errors_method = "the parts' dyadic sandwiches summed, each part an independent cluster (" + first.standard_errors_method + ")";
  result.note = "combined from " + std::to_string(parts.size()) +
                " fits on disjoint frames through their normal equations, not fitted again over all frames; the residuals are each part's at its own estimate" +
                (first.note.empty() ? "" : "; part 1: " + first.note);
  return result;
}

}  // namespace starcal
