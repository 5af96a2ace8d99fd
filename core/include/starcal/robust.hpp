#pragma once
// Robust statistics shared by the stages: the one scale a median absolute deviation gives, and
// the Huber loss the calibration weights its pairs with. Named once here, used by detect's
// background and calibrate's fits alike.
#include <cmath>
#include <limits>

namespace starcal {

// A normal distribution's standard deviation per median absolute deviation (1 / Phi^-1(3/4)):
// a robust sigma from a median |value|.
inline constexpr double kMadToSigma = 1.4826;

// Huber's loss, as a weight on a residual (iteratively reweighted least squares, as Ceres'
// HuberLoss is used): full weight within `threshold_sigmas` robust sigmas, falling as 1/|r|
// beyond, so that the odd bad match pulls the fit with a bounded force.
struct HuberLoss {
  double threshold_sigmas = 3.0;

  // Beyond this |r| a residual is down-weighted; none is without a robust scale.
  double limit(double robust_scale) const {
    return robust_scale > 0.0 ? threshold_sigmas * robust_scale : std::numeric_limits<double>::infinity();
  }
  double weight(double residual, double robust_scale) const {
    if (robust_scale > 0.0 && std::abs(residual) > threshold_sigmas * robust_scale) {
      return threshold_sigmas * robust_scale / std::abs(residual);
    }
    return 1.0;
  }
};

}  // namespace starcal
