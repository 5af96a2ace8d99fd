#pragma once
// The model of one star pair (He et al. 2016, eqs. 1-5): a star's measured direction and its
// derivatives, a pair's residual, gradient, angle error and Huber weight. Inline: they run per
// star and per pair inside the hot loops of the other parts.
#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"
#include "starcal/camera.hpp"
#include "starcal/robust.hpp"

namespace starcal::calib {

using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Jacobian = Eigen::Matrix<double, 3, 6>;  // d w / d (f, cx, cy, q1, q2, q3)

// Measurement vector of one star (eq. 1, after removing the current distortion estimate) and
// its exact derivatives, by implicit differentiation of distorted = ideal * factor(|ideal|^2).
struct Measured {
  Eigen::Vector3d w;
  Jacobian jacobian;
};

inline Eigen::Vector2d distortedMm(const CameraModel& camera, const CalibrationStar& star) {
  return principalMmFromPixel(camera, {star.x_px, star.y_px});
}

// A star at ideal image-plane position p (mm from the principal point).
inline Measured measureAt(const CameraModel& camera, const Eigen::Vector2d& p) {
  const double r2 = p.squaredNorm();
  const double factor = radialDistortionFactor(camera, r2);
  const double slope = camera.q1 + r2 * (2.0 * camera.q2 + 3.0 * r2 * camera.q3);
  const Eigen::Matrix2d a = factor * Eigen::Matrix2d::Identity() + 2.0 * slope * p * p.transpose();
  const Eigen::Matrix2d a_inv = a.inverse();
  // dp/dc = -A^-1, dp/dq_k = -A^-1 p r^(2k).
  Eigen::Matrix<double, 2, 6> dp = Eigen::Matrix<double, 2, 6>::Zero();
  dp.block<2, 2>(0, 1) = -a_inv;
  dp.col(3) = -a_inv * p * r2;
  dp.col(4) = -a_inv * p * r2 * r2;
  dp.col(5) = -a_inv * p * r2 * r2 * r2;
  const Eigen::Vector3d u(-p.x(), -p.y(), camera.focal_mm);
  const double norm = u.norm();
  Measured m;
  m.w = u / norm;
  Jacobian du = Jacobian::Zero();
  du(2, 0) = 1.0;
  du.row(0) = -dp.row(0);
  du.row(1) = -dp.row(1);
  du(2, 0) = 1.0;
  m.jacobian = (Eigen::Matrix3d::Identity() - m.w * m.w.transpose()) / norm * du;
  return m;
}

inline Measured measure(const CameraModel& camera, const CalibrationStar& star) {
  return measureAt(camera, idealFromDistorted(camera, distortedMm(camera, star)));
}

// A pair's measured minus catalog angle (arcsec), from the sine and cosine of the difference:
// asin by its series where the difference is below 0.1 rad (5.7 deg), as it is for every pair of
// a camera that is anywhere near its nominal model (the terms left out are below 1e-20 of it,
// far below rounding), atan2 beyond. Every pair is evaluated twice per calibration, and atan2
// calls were a third of that, before the fit as much as after it.
// The formulas are written out, in one order, so that the vectorised rows of a frame
// (frameAngleErrors, angle_errors.cpp) and a single pair give the same bits.
struct AngleDifference {
  double sine, cosine;
};
// cos and sin of the angle between unit vectors a and b: their dot product and |a x b|.
inline void cosineAndSine(double ax, double ay, double az, double bx, double by, double bz, double& cosine, double& sine) {
  cosine = ax * bx + ay * by + az * bz;
  const double cx = ay * bz - az * by, cy = az * bx - ax * bz, cz = ax * by - ay * bx;
  sine = std::sqrt(cx * cx + cy * cy + cz * cz);
}
inline AngleDifference angleDifference(double cos_m, double sin_m, double cos_r, double sin_r) {
  return {sin_m * cos_r - cos_m * sin_r, cos_m * cos_r + sin_m * sin_r};
}
// asin(x) = sum over n of (2n)! / (4^n n!^2 (2n + 1)) x^(2n+1), to n = 8.
inline double smallAngleArcsec(double sine) {
  const double s2 = sine * sine;
  const double tail = 35.0 / 1152 + s2 * (63.0 / 2816 + s2 * (231.0 / 13312 + s2 * (143.0 / 10240 + s2 * (6435.0 / 557056))));
  return sine * (1.0 + s2 * (1.0 / 6 + s2 * (3.0 / 40 + s2 * (5.0 / 112 + s2 * tail)))) * kRadToArcsec;
}
inline bool seriesHolds(const AngleDifference& d) { return std::abs(d.sine) <= 0.1 && d.cosine > 0.0; }
inline double angleArcsec(const AngleDifference& d) {
  return seriesHolds(d) ? smallAngleArcsec(d.sine) : std::atan2(d.sine, d.cosine) * kRadToArcsec;
}

inline double pairAngleErrorArcsec(const Eigen::Vector3d& wi, const Eigen::Vector3d& wj, const Eigen::Vector3d& vi,
                                   const Eigen::Vector3d& vj) {
  double cos_m, sin_m, cos_r, sin_r;
  cosineAndSine(wi.x(), wi.y(), wi.z(), wj.x(), wj.y(), wj.z(), cos_m, sin_m);
  cosineAndSine(vi.x(), vi.y(), vi.z(), vj.x(), vj.y(), vj.z(), cos_r, sin_r);
  return angleArcsec(angleDifference(cos_m, sin_m, cos_r, sin_r));
}

// r_ij = v_i.v_j - w_i.w_j, in one order of operations for every path (the vectorised rows of
// StarArrays and addFrameSandwich pass coordinates), so that a median is the same value whichever
// path selects it.
inline double cosineResidual(double vix, double viy, double viz, double vjx, double vjy, double vjz, double wix, double wiy,
                             double wiz, double wjx, double wjy, double wjz) {
  return (vix * vjx + viy * vjy + viz * vjz) - (wix * wjx + wiy * wjy + wiz * wjz);
}
inline double cosineResidual(const Eigen::Vector3d& vi, const Eigen::Vector3d& vj, const Eigen::Vector3d& wi, const Eigen::Vector3d& wj) {
  return cosineResidual(vi.x(), vi.y(), vi.z(), vj.x(), vj.y(), vj.z(), wi.x(), wi.y(), wi.z(), wj.x(), wj.y(), wj.z());
}

// One pair's residual R_ij = v_i.v_j - w_i.w_j (eq. 4) and its gradient (eq. 5): what the solver
// linearises, and what pairResidual() hands to tests.
struct PairTerm {
  double residual;
  Vector6 gradient;
};
inline PairTerm pairTerm(const Measured& a, const Measured& b, const Eigen::Vector3d& reference_a, const Eigen::Vector3d& reference_b) {
  return {cosineResidual(reference_a, reference_b, a.w, b.w), -(b.w.transpose() * a.jacobian + a.w.transpose() * b.jacobian).transpose()};
}

// The calibration's loss on a pair's residual (core/robust.hpp): full weight within 3 robust
// sigmas, the robust sigma kMadToSigma times the median |residual|.
inline constexpr HuberLoss kPairLoss{};
inline double huberWeight(double residual, double robust_scale) { return kPairLoss.weight(residual, robust_scale); }
// Beyond this |r| a pair is down-weighted (huberWeight); none is without a robust scale.
inline double huberLimit(double robust_scale) { return kPairLoss.limit(robust_scale); }

// The fit's parameter vector theta, in CameraParameter order, and a camera set to one.
inline Vector6 parametersOf(const CameraModel& camera) {
  Vector6 theta;
  for (CameraParameter p : kAllCameraParameters) theta[indexOf(p)] = parameterValue(camera, p);
  return theta;
}

inline CameraModel withParameters(const CameraModel& base, const Vector6& theta) {
  CameraModel c = base;
  for (CameraParameter p : kAllCameraParameters) setParameter(c, p, theta[indexOf(p)]);
  return c;
}

}  // namespace starcal::calib
