// Fits on disjoint frames combined through their normal equations: what `merge` does for a
// campaign too large to fit again from its frames.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

std::string parameterList(const std::vector<std::string>& names) {
  std::string list;
  for (const auto& name : names) list += (list.empty() ? "" : ", ") + name;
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

}  // namespace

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
  for (Eigen::Index a = 0; a < n; ++a) setParameter(result.camera, *parameterFromName(result.parameters[a]), result.values[a]);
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
