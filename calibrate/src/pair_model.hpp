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

// A fit's parameters are its camera model's layout (parametersOfModel): N slots, six for the
// radial model (f, cx, cy, q1, q2, q3), fifteen for Brown-Conrady, seven for the fisheye. Everything below that sums
// over pairs is written once for any N; only the measurement of a star depends on the model.
template <DistortionModel M>
inline constexpr int kSlots = static_cast<int>(parametersOfModel(M).size());
template <int N>
using Vector = Eigen::Matrix<double, N, 1>;
template <int N>
using Matrix = Eigen::Matrix<double, N, N>;
using Vector6 = Vector<6>;
using Matrix6 = Matrix<6>;

// Measurement vector of one star (eq. 1, after removing the current distortion estimate) and
// its exact derivatives d w / d (the model's slots), by implicit differentiation of the model.
template <int N>
struct Measured {
  Eigen::Vector3d w;
  Eigen::Matrix<double, 3, N> jacobian;
};

inline Eigen::Vector2d distortedMm(const CameraModel& camera, const CalibrationStar& star) {
  return principalMmFromPixel(camera, {star.x_px, star.y_px});
}

template <DistortionModel M>
Measured<kSlots<M>> measureAt(const CameraModel& camera, const Eigen::Vector2d& p);

// The radial model: a star at ideal image-plane position p (mm from the principal point),
// distorted = ideal * factor(|ideal|^2).
template <>
inline Measured<6> measureAt<DistortionModel::kRadial>(const CameraModel& camera, const Eigen::Vector2d& p) {
  const double r2 = p.squaredNorm();
  const double factor = radialDistortionFactor(camera, r2);
  const double slope = camera.q1 + r2 * (2.0 * camera.q2 + 3.0 * r2 * camera.q3);
  const Eigen::Matrix2d a = factor * Eigen::Matrix2d::Identity() + 2.0 * slope * p * p.transpose();
  const Eigen::Matrix2d a_inv = a.inverse();
  // dp/dc = -A^-1 (its x column negated in a mirror image, whose x runs the other way), dp/dq_k = -A^-1 p r^(2k).
  Eigen::Matrix<double, 2, 6> dp = Eigen::Matrix<double, 2, 6>::Zero();
  dp.block<2, 2>(0, 1) = -a_inv;
  if (camera.parity < 0) dp.col(1) = -dp.col(1);
  dp.col(3) = -a_inv * p * r2;
  dp.col(4) = -a_inv * p * r2 * r2;
  dp.col(5) = -a_inv * p * r2 * r2 * r2;
  const Eigen::Vector3d u(-p.x(), -p.y(), camera.focal_mm);
  const double norm = u.norm();
  Measured<6> m;
  m.w = u / norm;
  Eigen::Matrix<double, 3, 6> du = Eigen::Matrix<double, 3, 6>::Zero();
  du(2, 0) = 1.0;
  du.row(0) = -dp.row(0);
  du.row(1) = -dp.row(1);
  du(2, 0) = 1.0;
  m.jacobian = (Eigen::Matrix3d::Identity() - m.w * m.w.transpose()) / norm * du;
  return m;
}

// Brown-Conrady: in normalised coordinates n = p / f the model g(n) equals the measured
// distorted point d / f; so dn = G^-1 (d(d/f) - dg/dk dk), G = dg/dn, and w = (-n, 1) / |(-n, 1)|.
template <>
inline Measured<15> measureAt<DistortionModel::kBrownConrady>(const CameraModel& camera, const Eigen::Vector2d& p) {
  const double f = camera.focal_mm;
  const Eigen::Vector2d n = p / f;
  const BrownConradyPoint at = brownConradyAt(camera.brown, n);
  const Eigen::Matrix2d g_inv = at.jacobian.inverse();
  const BrownConrady& d = camera.brown;
  const double x = n.x(), y = n.y(), r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double denominator = 1.0 + r2 * (d.k4 + r2 * (d.k5 + r2 * d.k6));
  const double ratio = (1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))) / denominator;
  // d(d/f)/dtheta minus dg/dtheta, slot by slot (kBrownConradyParameters' order).
  Eigen::Matrix<double, 2, 15> rhs = Eigen::Matrix<double, 2, 15>::Zero();
  rhs.col(0) = -at.distorted / f;
  rhs(0, 1) = -camera.parity / f;
  rhs(1, 2) = -1.0 / f;
  rhs.col(3) = -n * r2 / denominator;                      // k1
  rhs.col(4) = -n * r4 / denominator;                      // k2
  rhs.col(5) = -Eigen::Vector2d(2.0 * x * y, r2 + 2.0 * y * y);  // p1
  rhs.col(6) = -Eigen::Vector2d(r2 + 2.0 * x * x, 2.0 * x * y);  // p2
  rhs.col(7) = -n * r6 / denominator;                      // k3
  rhs.col(8) = n * ratio * r2 / denominator;               // k4
  rhs.col(9) = n * ratio * r4 / denominator;               // k5
  rhs.col(10) = n * ratio * r6 / denominator;              // k6
  rhs.col(11) = -Eigen::Vector2d(r2, 0.0);                 // s1
  rhs.col(12) = -Eigen::Vector2d(r4, 0.0);                 // s2
  rhs.col(13) = -Eigen::Vector2d(0.0, r2);                 // s3
  rhs.col(14) = -Eigen::Vector2d(0.0, r4);                 // s4
  const Eigen::Matrix<double, 2, 15> dn = g_inv * rhs;
  const Eigen::Vector3d u(-x, -y, 1.0);
  const double norm = u.norm();
  Measured<15> m;
  m.w = u / norm;
  Eigen::Matrix<double, 3, 15> du = Eigen::Matrix<double, 3, 15>::Zero();
  du.row(0) = -dn.row(0);
  du.row(1) = -dn.row(1);
  m.jacobian = (Eigen::Matrix3d::Identity() - m.w * m.w.transpose()) / norm * du;
  return m;
}

// The fisheye: in normalised coordinates n = p / f, |n| = theta, the model g(n) = n F(theta^2)
// (F = theta_d / theta) equals d / f; so dn = G^-1 (d(d/f) - dg/dk dk) as for Brown-Conrady, and
// w = (-sin(theta) n / theta, cos(theta)).
template <>
inline Measured<7> measureAt<DistortionModel::kFisheye>(const CameraModel& camera, const Eigen::Vector2d& p) {
  const double f = camera.focal_mm;
  const Eigen::Vector2d n = p / f;
  const Fisheye& k = camera.fisheye;
  const double t = n.squaredNorm(), theta = std::sqrt(t);
  const double factor = 1.0 + t * (k.k1 + t * (k.k2 + t * (k.k3 + t * k.k4)));
  const double slope = k.k1 + t * (2.0 * k.k2 + t * (3.0 * k.k3 + t * 4.0 * k.k4));  // dF/d(theta^2)
  const Eigen::Matrix2d g = factor * Eigen::Matrix2d::Identity() + 2.0 * slope * n * n.transpose();
  Eigen::Matrix<double, 2, 7> rhs = Eigen::Matrix<double, 2, 7>::Zero();
  rhs.col(0) = -n * factor / f;  // d(d/f)/df = -(d/f) / f, and d/f = g(n)
  rhs(0, 1) = -camera.parity / f;
  rhs(1, 2) = -1.0 / f;
  for (int term = 0; term < 4; ++term) rhs.col(3 + term) = -n * std::pow(t, term + 1);  // k1..k4
  const Eigen::Matrix<double, 2, 7> dn = g.inverse() * rhs;
  // sinc(theta) = sin(theta) / theta and (d sinc / d theta) / theta, by their series near 0.
  const double sinc = theta < 1e-4 ? 1.0 - t / 6.0 : std::sin(theta) / theta;
  const double sinc_slope = theta < 1e-4 ? -1.0 / 3.0 + t / 30.0 : (theta * std::cos(theta) - std::sin(theta)) / (t * theta);
  Measured<7> m;
  m.w = Eigen::Vector3d(-sinc * n.x(), -sinc * n.y(), std::cos(theta));
  Eigen::Matrix<double, 3, 2> dw;
  dw.topRows<2>() = -(sinc * Eigen::Matrix2d::Identity() + sinc_slope * n * n.transpose());
  dw.row(2) = -sinc * n.transpose();  // d cos(theta) / dn = -sin(theta) n / theta
  m.jacobian = dw * dn;
  return m;
}

template <DistortionModel M>
Measured<kSlots<M>> measure(const CameraModel& camera, const CalibrationStar& star) {
  return measureAt<M>(camera, idealFromDistorted(camera, distortedMm(camera, star)));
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
template <int N>
struct PairTerm {
  double residual;
  Vector<N> gradient;
};
template <int N>
PairTerm<N> pairTerm(const Measured<N>& a, const Measured<N>& b, const Eigen::Vector3d& reference_a, const Eigen::Vector3d& reference_b) {
  return {cosineResidual(reference_a, reference_b, a.w, b.w), -(b.w.transpose() * a.jacobian + a.w.transpose() * b.jacobian).transpose()};
}

// The calibration's loss on a pair's residual (core/robust.hpp): full weight within 3 robust
// sigmas, the robust sigma kMadToSigma times the median |residual|.
inline constexpr HuberLoss kPairLoss{};
inline double huberWeight(double residual, double robust_scale) { return kPairLoss.weight(residual, robust_scale); }
// Beyond this |r| a pair is down-weighted (huberWeight); none is without a robust scale.
inline double huberLimit(double robust_scale) { return kPairLoss.limit(robust_scale); }

// The fit's parameter vector theta, in its model's layout, and a camera set to one.
template <DistortionModel M>
Vector<kSlots<M>> parametersOf(const CameraModel& camera) {
  Vector<kSlots<M>> theta;
  const auto layout = parametersOfModel(M);
  for (int k = 0; k < kSlots<M>; ++k) theta[k] = parameterValue(camera, layout[k]);
  return theta;
}

template <DistortionModel M>
CameraModel withParameters(const CameraModel& base, const Vector<kSlots<M>>& theta) {
  CameraModel c = base;
  const auto layout = parametersOfModel(M);
  for (int k = 0; k < kSlots<M>; ++k) setParameter(c, layout[k], theta[k]);
  return c;
}

}  // namespace starcal::calib
