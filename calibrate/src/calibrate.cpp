#include "starcal/calibrate.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <limits>
#include <unordered_map>
#include <optional>

#include "starcal/error.hpp"
#include "selection.hpp"
#include "starcal/parallel.hpp"

namespace starcal {
namespace {

using selection::FrameRange;
using selection::kthSmallest;
using selection::kthSmallestKept;
using selection::MedianWindow;
using selection::OctaveHistogram;
using selection::overChunks;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Jacobian = Eigen::Matrix<double, 3, 6>;  // d w / d (f, cx, cy, q1, q2, q3)
const char* const kParameterNames[6] = {"f_mm", "cx_mm", "cy_mm", "q1", "q2", "q3"};

// Measurement vector of one star (eq. 1, after removing the current distortion estimate) and
// its exact derivatives, by implicit differentiation of distorted = ideal * factor(|ideal|^2).
struct Measured {
  Eigen::Vector3d w;
  Jacobian jacobian;
};

Eigen::Vector2d distortedMm(const CameraModel& camera, const CalibrationStar& star) {
  return mmFromPixel(camera, {star.x_px, star.y_px}) - Eigen::Vector2d(camera.cx_mm, camera.cy_mm);
}

// A star at ideal image-plane position p (mm from the principal point).
Measured measureAt(const CameraModel& camera, const Eigen::Vector2d& p) {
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

Measured measure(const CameraModel& camera, const CalibrationStar& star) {
  return measureAt(camera, idealFromDistorted(camera, distortedMm(camera, star)));
}

double incidenceAngle(const CameraModel& nominal, const CalibrationStar& star) {
  const Eigen::Vector2d m = mmFromPixel(nominal, {star.x_px, star.y_px}) - Eigen::Vector2d(nominal.cx_mm, nominal.cy_mm);
  return std::atan2(m.norm(), nominal.focal_mm);
}

bool selected(StarSelection selection, double alpha, double beta, double gamma) {
  switch (selection) {
    case StarSelection::kCase1: return alpha < beta;
    case StarSelection::kCase2: return std::abs(alpha - beta) <= gamma;
    case StarSelection::kCase3: return alpha > beta;
    case StarSelection::kAll: return true;
  }
  return false;
}

// A pair's measured minus catalog angle (arcsec), from the sine and cosine of the difference:
// asin by its series where the difference is below 0.1 rad (5.7 deg), as it is for every pair of
// a camera that is anywhere near its nominal model (the terms left out are below 1e-20 of it,
// far below rounding), atan2 beyond. Every pair is evaluated twice per calibration, and atan2
// calls were a third of that, before the fit as much as after it.
// The formulas are written out, in one order, so that the vectorised rows of a frame
// (frameAngleErrors) and a single pair give the same bits.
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

double pairAngleErrorArcsec(const Eigen::Vector3d& wi, const Eigen::Vector3d& wj, const Eigen::Vector3d& vi,
                            const Eigen::Vector3d& vj) {
  double cos_m, sin_m, cos_r, sin_r;
  cosineAndSine(wi.x(), wi.y(), wi.z(), wj.x(), wj.y(), wj.z(), cos_m, sin_m);
  cosineAndSine(vi.x(), vi.y(), vi.z(), vj.x(), vj.y(), vj.z(), cos_r, sin_r);
  return angleArcsec(angleDifference(cos_m, sin_m, cos_r, sin_r));
}

Vector6 parametersOf(const CameraModel& camera) {
  Vector6 theta;
  theta << camera.focal_mm, camera.cx_mm, camera.cy_mm, camera.q1, camera.q2, camera.q3;
  return theta;
}

CameraModel withParameters(const CameraModel& base, const Vector6& theta) {
  CameraModel c = base;
  c.focal_mm = theta[0];
  c.cx_mm = theta[1];
  c.cy_mm = theta[2];
  c.q1 = theta[3];
  c.q2 = theta[4];
  c.q3 = theta[5];
  return c;
}

double medianInPlace(std::vector<double>& values) {
  if (values.empty()) return 0.0;
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

}  // namespace

std::string toString(CalibrationModel model) { return model == CalibrationModel::kPaper ? "paper" : "joint"; }

std::string toString(StarSelection selection) {
  switch (selection) {
    case StarSelection::kCase1: return "case1";
    case StarSelection::kCase2: return "case2";
    case StarSelection::kCase3: return "case3";
    case StarSelection::kAll: return "all";
  }
  return "?";
}

CalibrationModel calibrationModelFromString(const std::string& name) {
  if (name == "paper") return CalibrationModel::kPaper;
  if (name == "joint") return CalibrationModel::kJoint;
  throw InputError("unknown calibration model '" + name + "' (use paper or joint)");
}

StarSelection starSelectionFromString(const std::string& name) {
  if (name == "case1") return StarSelection::kCase1;
  if (name == "case2") return StarSelection::kCase2;
  if (name == "case3") return StarSelection::kCase3;
  if (name == "all") return StarSelection::kAll;
  throw InputError("unknown star selection '" + name + "' (use case1, case2, case3 or all)");
}

double betaMaxRad(double q1, double focal_mm, double epsilon_mm) {
  return std::atan(std::sqrt(epsilon_mm / (q1 * focal_mm * focal_mm * focal_mm)));
}

std::vector<CalibrationFrame> calibrationFrames(const std::vector<Identification>& identifications,
                                                const StarCatalog& catalog) {
  std::vector<CalibrationFrame> frames;
  for (const auto& id : identifications) {
    if (!id.solved) continue;
    CalibrationFrame frame;
    frame.name = id.image.empty() ? id.spots_file : id.image;
    for (const auto& match : id.matches) {
      const int index = catalog.indexOfHr(match.catalog_id);
      if (index < 0) throw InputError(frame.name + ": HR " + std::to_string(match.catalog_id) + " is not in the catalog");
      frame.stars.push_back({match.catalog_id, match.x_px, match.y_px, catalog.stars()[index].unit});
    }
    frames.push_back(std::move(frame));
  }
  return frames;
}

std::vector<PairAngleError> pairAngleErrors(const std::vector<CalibrationFrame>& frames, const CameraModel& camera) {
  std::vector<PairAngleError> out;
  const Eigen::Vector2d centre(0.5 * (camera.width_px - 1), 0.5 * (camera.height_px - 1));
  for (const auto& frame : frames) {
    std::vector<Eigen::Vector3d> w;
    std::vector<double> radius;
    for (const auto& star : frame.stars) {
      w.push_back(measure(camera, star).w);
      radius.push_back((Eigen::Vector2d(star.x_px, star.y_px) - centre).norm());
    }
    for (std::size_t i = 0; i < w.size(); ++i) {
      for (std::size_t j = i + 1; j < w.size(); ++j) {
        out.push_back({radius[i], radius[j],
                       pairAngleErrorArcsec(w[i], w[j], frame.stars[i].reference, frame.stars[j].reference)});
      }
    }
  }
  return out;
}

namespace {

// r_ij = v_i.v_j - w_i.w_j, in the order of operations of StarArrays::residualsWith, so that a
// median is the same value whichever path selects it.
double cosineResidual(const Eigen::Vector3d& vi, const Eigen::Vector3d& vj, const Eigen::Vector3d& wi, const Eigen::Vector3d& wj) {
  return (vi.x() * vj.x() + vi.y() * vj.y() + vi.z() * vj.z()) - (wi.x() * wj.x() + wi.y() * wj.y() + wi.z() * wj.z());
}

// One pair's residual R_ij = v_i.v_j - w_i.w_j (eq. 4) and its gradient (eq. 5): what the solver
// linearises, and what pairResidual() hands to tests.
struct PairTerm {
  double residual;
  Vector6 gradient;
};
PairTerm pairTerm(const Measured& a, const Measured& b, const Eigen::Vector3d& reference_a, const Eigen::Vector3d& reference_b) {
  return {cosineResidual(reference_a, reference_b, a.w, b.w), -(b.w.transpose() * a.jacobian + a.w.transpose() * b.jacobian).transpose()};
}

// Huber weights: full weight within 3 robust sigmas.
double huberWeight(double residual, double robust_scale) {
  if (robust_scale > 0.0 && std::abs(residual) > 3.0 * robust_scale) return 3.0 * robust_scale / std::abs(residual);
  return 1.0;
}

// The stars a selection keeps (incidence angle measured with the nominal camera, as the paper
// does); frames left with fewer than two stars are dropped.
std::vector<CalibrationFrame> selectStars(const std::vector<CalibrationFrame>& input_frames, const CameraModel& nominal,
                                          const CalibrationOptions& options, double beta) {
  const double gamma = options.gamma_deg * kDegToRad;
  std::vector<CalibrationFrame> frames;
  for (const auto& frame : input_frames) {
    CalibrationFrame kept{frame.name, {}};
    for (const auto& star : frame.stars) {
      if (selected(options.selection, incidenceAngle(nominal, star), beta, gamma)) kept.stars.push_back(star);
    }
    if (kept.stars.size() >= 2) frames.push_back(std::move(kept));
  }
  return frames;
}

// Indices into (f, cx, cy, q1, q2, q3) of the parameters the options free.
std::vector<int> freeParameters(const CalibrationOptions& options) {
  std::vector<int> free = {0};
  if (options.fit_principal_point) free.insert(free.end(), {1, 2});
  if (options.model == CalibrationModel::kJoint) {
    for (int k = 0; k < std::clamp(options.distortion_terms, 1, 3); ++k) free.push_back(3 + k);
  }
  return free;
}

// Too few distinct stars or pairs determine nothing: said before any iteration.
void requireEnoughData(const std::vector<CalibrationFrame>& frames, const CalibrationResult& result, const std::string& what) {
  std::vector<int> distinct;
  for (const auto& f : frames) {
    for (const auto& star : f.stars) distinct.push_back(star.catalog_id);
  }
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (!frames.empty() && distinct.size() < 3) {
    throw NoSolutionError(what + ": degenerate geometry, the selection holds only " + std::to_string(distinct.size()) +
                          " distinct stars (" + std::to_string(result.pairs) + " pairs of the same stars in " +
                          std::to_string(result.frames) + " frames cannot separate f, cx and cy)");
  }
  const int n_free = static_cast<int>(result.parameters.size());
  if (result.pairs < 3 * n_free) {
    throw NoSolutionError(what + ": only " + std::to_string(result.pairs) + " star pairs in " + std::to_string(result.frames) +
                          " frames, too few to determine " + std::to_string(n_free) + " parameters");
  }
}

// Degenerate geometry shows as a (near-)singular normal matrix once it is scaled to unit
// diagonal: e.g. one star pair seen 100 times fixes one combination of f, cx, cy only.
void requireWellConditioned(const Eigen::MatrixXd& normal, const CalibrationResult& result, const std::string& what) {
  const Eigen::VectorXd scale = normal.diagonal().cwiseSqrt();
  if ((scale.array() <= 0.0).any()) throw NoSolutionError(what + ": the star positions carry no information on some parameters");
  const Eigen::MatrixXd scaled = scale.cwiseInverse().asDiagonal() * normal * scale.cwiseInverse().asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(scaled);
  const double ratio = eigen.eigenvalues().minCoeff() / eigen.eigenvalues().maxCoeff();
  if (!(ratio > 1e-8)) {
    throw NoSolutionError(what + ": degenerate geometry (" + std::to_string(result.pairs) + " pairs from " +
                          std::to_string(result.stars) + " star images cannot separate " +
                          std::to_string(result.parameters.size()) + " parameters; normal-matrix conditioning " +
                          std::to_string(ratio) + ")");
  }
}

// Every star of a frame measured, their distortion inverted together (several times faster).
std::vector<Measured> measuredStars(const CameraModel& camera, const CalibrationFrame& frame) {
  const std::size_t n = frame.stars.size();
  std::vector<Eigen::Vector2d> distorted(n), ideal(n);
  for (std::size_t i = 0; i < n; ++i) distorted[i] = distortedMm(camera, frame.stars[i]);
  idealFromDistorted(camera, distorted.data(), ideal.data(), n);
  std::vector<Measured> measured;
  measured.reserve(n);
  for (std::size_t i = 0; i < n; ++i) measured.push_back(measureAt(camera, ideal[i]));
  return measured;
}

// The normal equations of the pairs of some frames, J^T W J and J^T W r, and where their median
// |residual| is (when it is where it was expected).
struct NormalSums {
  Matrix6 normal = Matrix6::Zero();
  Vector6 rhs = Vector6::Zero();
  std::vector<double> in_window;  // the |residuals| inside the window where the median is expected
  std::size_t below_window = 0;
  std::vector<double> kept;  // every |residual|, when the pairs are few enough to keep
};

// One frame's measured and catalog directions as coordinate arrays, and the per-star sums
// q_i = sum_j weight r_ij w_j of its pairs.
class StarArrays {
 public:
  StarArrays(const CalibrationFrame& frame, const std::vector<Measured>& m) : n_(m.size()), data_(12 * m.size(), 0.0) {
    for (std::size_t i = 0; i < n_; ++i) {
      for (int c = 0; c < 3; ++c) {
        data_[c * n_ + i] = m[i].w[c];
        data_[(3 + c) * n_ + i] = frame.stars[i].reference[c];
      }
    }
  }
  // r_ij = v_i.v_j - w_i.w_j for j > i, into residual[j].
  void residualsWith(std::size_t i, std::vector<double>& residual) const {
    const double *wx = row(0), *wy = row(1), *wz = row(2), *vx = row(3), *vy = row(4), *vz = row(5);
    const double wxi = wx[i], wyi = wy[i], wzi = wz[i], vxi = vx[i], vyi = vy[i], vzi = vz[i];
    double* r = residual.data();
#pragma omp simd
    for (std::size_t j = i + 1; j < n_; ++j) r[j] = (vxi * vx[j] + vyi * vy[j] + vzi * vz[j]) - (wxi * wx[j] + wyi * wy[j] + wzi * wz[j]);
  }
  // q_i += sum_j weighted[j] w_j and q_j += weighted[j] w_i, for j > i.
  void spreadWeighted(std::size_t i, const std::vector<double>& weighted) {
    const double *wx = row(0), *wy = row(1), *wz = row(2);
    double *qx = row(6), *qy = row(7), *qz = row(8);
    const double wxi = wx[i], wyi = wy[i], wzi = wz[i];
    const double* c = weighted.data();
#pragma omp simd
    for (std::size_t j = i + 1; j < n_; ++j) {
      qx[j] += c[j] * wxi;
      qy[j] += c[j] * wyi;
      qz[j] += c[j] * wzi;
    }
    // Summed in order, not as a vector reduction: a reordered sum would make builds that
    // vectorise differently (-O2, sanitizers) disagree in the last bits, which an
    // ill-conditioned fit magnifies beyond 1e-9.
    double sx = 0.0, sy = 0.0, sz = 0.0;
    for (std::size_t j = i + 1; j < n_; ++j) {
      sx += c[j] * wx[j];
      sy += c[j] * wy[j];
      sz += c[j] * wz[j];
    }
    qx[i] += sx;
    qy[i] += sy;
    qz[i] += sz;
  }
  Eigen::Vector3d q(std::size_t i) const { return {row(6)[i], row(7)[i], row(8)[i]}; }

 private:
  const double* row(int k) const { return data_.data() + k * n_; }
  double* row(int k) { return data_.data() + k * n_; }
  std::size_t n_;
  std::vector<double> data_;  // rows: w x, y, z; v x, y, z; q x, y, z
};

// One frame's pairs added to `sums` with work that grows with its n stars, not its n(n-1)/2
// pairs. With a_ij = J_i^T w_j a pair's gradient is g_ij = -(a_ij + a_ji), so over the pairs
//   sum g g^T = sum_i J_i^T W J_i + (C + C^T)/2 - 2 sum_i e_i e_i^T,
// W = sum_j w_j w_j^T, e_i = a_ii, C = sum_ij a_ij a_ji^T = sum_ab t_ab t_ba^T with
// t_ab = sum_i w_i[b] J_i[a,:]; and sum weight r g = -sum_i J_i^T q_i, q_i = sum_j weight r_ij w_j.
// Per pair only its residual is computed; the few pairs that the Huber weights down-weight are
// taken out of the unit-weight normal matrix one by one.
void addFrameNormals(const CalibrationFrame& frame, const std::vector<Measured>& m, double robust_scale, const MedianWindow& window,
                     bool keep_values, NormalSums& sums) {
  const std::size_t n = m.size();
  Eigen::Matrix3d w_outer = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 6, 9> t = Eigen::Matrix<double, 6, 9>::Zero();  // column 3a+b: t_ab
  Matrix6 self = Matrix6::Zero();                                      // sum e e^T
  for (const Measured& star : m) {
    w_outer.noalias() += star.w * star.w.transpose();
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) t.col(3 * a + b).noalias() += star.w[b] * star.jacobian.row(a).transpose();
    }
    const Vector6 e = star.jacobian.transpose() * star.w;
    self.noalias() += e * e.transpose();
  }
  // The pair loops run over coordinate arrays, so that the compiler can vectorise them.
  StarArrays stars(frame, m);
  std::vector<double> residual(n), size(n), weighted(n), scratch(n);
  std::vector<std::size_t> beyond(n);       // the pairs of a row that the Huber weights bound
  Matrix6 down_weighted = Matrix6::Zero();  // sum (1 - weight) g g^T
  std::size_t below = 0;                    // a local: a counter in `sums` is a store per pair
  // Beyond this |r| a pair is down-weighted (huberWeight); none is without a robust scale.
  const double huber_limit = robust_scale > 0.0 ? 3.0 * robust_scale : std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    stars.residualsWith(i, residual);
    const std::size_t first = i + 1;
    // One pass over the row's |r|: below and inside the median's window, and beyond the Huber
    // threshold, all without a branch on the value (near the median that is a coin toss).
    std::size_t in_window = 0, down = 0;
    for (std::size_t j = first; j < n; ++j) {
      const double value = std::abs(residual[j]);
      size[j] = value;
      below += static_cast<std::size_t>(window.isBelow(value));
      scratch[in_window] = value;
      in_window += static_cast<std::size_t>(window.isInside(value));
      beyond[down] = j;
      down += static_cast<std::size_t>(value > huber_limit);
    }
    if (keep_values) sums.kept.insert(sums.kept.end(), size.begin() + static_cast<std::ptrdiff_t>(first), size.end());
    sums.in_window.insert(sums.in_window.end(), scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(in_window));
    if (down == 0) {
      stars.spreadWeighted(i, residual);
      continue;
    }
    std::copy(residual.begin() + static_cast<std::ptrdiff_t>(first), residual.end(), weighted.begin() + static_cast<std::ptrdiff_t>(first));
    for (std::size_t d = 0; d < down; ++d) {
      const std::size_t j = beyond[d];
      const double weight = huberWeight(residual[j], robust_scale);
      weighted[j] = weight * residual[j];
      const Vector6 g = -(m[i].jacobian.transpose() * m[j].w + m[j].jacobian.transpose() * m[i].w);
      down_weighted.noalias() += (1.0 - weight) * g * g.transpose();
    }
    stars.spreadWeighted(i, weighted);
  }
  sums.below_window += below;
  Matrix6 cross = Matrix6::Zero();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) cross.noalias() += t.col(3 * a + b) * t.col(3 * b + a).transpose();
  }
  Matrix6 normal = 0.5 * (cross + cross.transpose()) - 2.0 * self - down_weighted;
  for (std::size_t i = 0; i < n; ++i) {
    normal.noalias() += m[i].jacobian.transpose() * w_outer * m[i].jacobian;
    sums.rhs.noalias() -= m[i].jacobian.transpose() * stars.q(i);
  }
  sums.normal += normal;
}

// Every in-frame pair's residual of frames [first, last), in order, from the star directions of
// a linearisation (one per star, frame by frame).
template <class Take>
void forEachResidual(const std::vector<CalibrationFrame>& frames, const std::vector<std::vector<Eigen::Vector3d>>& directions,
                     FrameRange range, const Take& take) {
  for (std::size_t f = range.first; f < range.last; ++f) {
    const auto& stars = frames[f].stars;
    const auto& w = directions[f];
    for (std::size_t i = 0; i < w.size(); ++i) {
      for (std::size_t j = i + 1; j < w.size(); ++j) take(cosineResidual(stars[i].reference, stars[j].reference, w[i], w[j]));
    }
  }
}

// The pair sums of the covariance's sandwich: the pair terms themselves, needed once per fit.
struct SandwichSums {
  Matrix6 pair_dyadic = Matrix6::Zero();       // - sum over pairs of s s^T
  Matrix6 bread = Matrix6::Zero();             // lower triangle of sum psi'(r) g g^T
  std::unordered_map<int, Vector6> catalog_star_scores;  // sum of s over the pairs of each catalog star
};

// One frame's pairs added to the sandwich sums, from its stars measured at the fit. Each row's
// pair terms (residual r, weight, gradient g, score s = weight r g) are computed over coordinate
// arrays, in the operation order of pairTerm, so that the compiler vectorises them; they are
// then summed pair by pair, in order.
void addFrameSandwich(const CalibrationFrame& frame, const std::vector<Measured>& measured, double robust_scale, SandwichSums& sums) {
  const std::size_t n = frame.stars.size();
  // Rows: w x, y, z; v x, y, z; the Jacobian entries (k, c) at 6 + 6k + c; a row's weights,
  // gradients and scores.
  std::vector<double> arrays(38 * n);
  auto row = [&](int k) { return arrays.data() + static_cast<std::size_t>(k) * n; };
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      row(k)[i] = measured[i].w[k];
      row(3 + k)[i] = frame.stars[i].reference[k];
      for (int c = 0; c < 6; ++c) row(6 + 6 * k + c)[i] = measured[i].jacobian(k, c);
    }
  }
  const double *wx = row(0), *wy = row(1), *wz = row(2), *vx = row(3), *vy = row(4), *vz = row(5);
  double* weights = row(24);
  double* gradients = row(25);  // 6 rows
  double* scores = row(31);     // 6 rows
  const double huber_limit = robust_scale > 0.0 ? 3.0 * robust_scale : std::numeric_limits<double>::infinity();
  std::vector<Vector6> star_scores(n, Vector6::Zero());
  // The lower triangles of the bread and of the pair dyadic, carried on from earlier frames.
  double bread[21], dyadic[21];
  for (int a = 0, e = 0; a < 6; ++a) {
    for (int b = 0; b <= a; ++b, ++e) {
      bread[e] = sums.bread(a, b);
      dyadic[e] = sums.pair_dyadic(a, b);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double wxi = wx[i], wyi = wy[i], wzi = wz[i], vxi = vx[i], vyi = vy[i], vzi = vz[i];
    double jacobian_i[18];
    for (int e = 0; e < 18; ++e) jacobian_i[e] = row(6 + e)[i];
#pragma omp simd
    for (std::size_t j = i + 1; j < n; ++j) {
      const double r = (vxi * vx[j] + vyi * vy[j] + vzi * vz[j]) - (wxi * wx[j] + wyi * wy[j] + wzi * wz[j]);
      const double size = std::abs(r);
      const double weight = size > huber_limit ? huber_limit / size : 1.0;  // huberWeight
      weights[j] = weight;
      const double weighted = weight * r;
      for (int c = 0; c < 6; ++c) {
        const double from_i = wx[j] * jacobian_i[c] + wy[j] * jacobian_i[6 + c] + wz[j] * jacobian_i[12 + c];
        const double from_j = wxi * row(6 + c)[j] + wyi * row(12 + c)[j] + wzi * row(18 + c)[j];
        const double g = -(from_i + from_j);
        gradients[c * n + j] = g;
        scores[c * n + j] = weighted * g;
      }
    }
    for (std::size_t j = i + 1; j < n; ++j) {
      double g[6], score[6];
      for (int c = 0; c < 6; ++c) {
        g[c] = gradients[c * n + j];
        score[c] = scores[c * n + j];
      }
      // Huber's psi(r) = w r has slope 1 inside the threshold and 0 beyond: a down-weighted
      // pair moves the estimate by a bounded amount, so it adds nothing to the bread.
      if (weights[j] == 1.0) {
        for (int a = 0, e = 0; a < 6; ++a) {
          for (int b = 0; b <= a; ++b, ++e) bread[e] += g[b] * g[a];
        }
      }
      for (int a = 0, e = 0; a < 6; ++a) {
        for (int b = 0; b <= a; ++b, ++e) dyadic[e] -= score[a] * score[b];  // counted twice below (once per star), once is right
      }
      for (int c = 0; c < 6; ++c) {
        star_scores[i][c] += score[c];
        star_scores[j][c] += score[c];
      }
    }
  }
  // Both triangles of the pair sums hold the same products, so the lower one is summed and copied.
  for (int a = 0, e = 0; a < 6; ++a) {
    for (int b = 0; b <= a; ++b, ++e) {
      sums.bread(a, b) = bread[e];
      sums.pair_dyadic(a, b) = sums.pair_dyadic(b, a) = dyadic[e];
    }
  }
  for (std::size_t k = 0; k < n; ++k) {
    auto [it, added] = sums.catalog_star_scores.try_emplace(frame.stars[k].catalog_id, Vector6::Zero());
    it->second += star_scores[k];
  }
}

// Every pair's angle error (arcsec) of one frame, in pair order, from its star directions: row
// by row over coordinate arrays, so that the compiler vectorises the pairs, with the few pairs
// whose difference is too large for the series redone with atan2.
void frameAngleErrors(const CalibrationFrame& frame, const std::vector<Eigen::Vector3d>& w, std::vector<double>& errors) {
  const std::size_t n = w.size();
  std::vector<double> arrays(8 * n);
  double *wx = arrays.data(), *wy = wx + n, *wz = wy + n, *vx = wz + n, *vy = vx + n, *vz = vy + n, *sine = vz + n, *cosine = sine + n;
  for (std::size_t i = 0; i < n; ++i) {
    wx[i] = w[i].x(), wy[i] = w[i].y(), wz[i] = w[i].z();
    const Eigen::Vector3d& v = frame.stars[i].reference;
    vx[i] = v.x(), vy[i] = v.y(), vz[i] = v.z();
  }
  errors.resize(n * (n - 1) / 2);
  double* error = errors.data();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t first = i + 1;
#pragma omp simd
    for (std::size_t j = first; j < n; ++j) {
      double cos_m, sin_m, cos_r, sin_r;
      cosineAndSine(wx[i], wy[i], wz[i], wx[j], wy[j], wz[j], cos_m, sin_m);
      cosineAndSine(vx[i], vy[i], vz[i], vx[j], vy[j], vz[j], cos_r, sin_r);
      const AngleDifference d = angleDifference(cos_m, sin_m, cos_r, sin_r);
      sine[j] = d.sine;
      cosine[j] = d.cosine;
      error[j - first] = smallAngleArcsec(d.sine);
    }
    for (std::size_t j = first; j < n; ++j) {
      const AngleDifference d{sine[j], cosine[j]};
      if (!seriesHolds(d)) error[j - first] = angleArcsec(d);
    }
    error += n - first;
  }
}

// The after-fit diagnostics of one chunk of frames: the sum of squared angle errors, their
// octave histogram, and either the |errors| themselves (when few enough to keep) or the median
// |error| of each star's pairs in its frame.
struct AngleErrorSums {
  double sum_of_squares = 0.0;
  OctaveHistogram octaves;
  std::vector<double> kept;
  std::vector<std::vector<double>> star_medians;  // per frame of the chunk, when not kept
};

void addFrameAngleErrors(const std::vector<double>& errors, std::size_t n, bool keep, AngleErrorSums& sums,
                         std::vector<std::vector<double>>& per_star) {
  for (double e : errors) {
    sums.sum_of_squares += e * e;
    sums.octaves.add(std::abs(e));
  }
  if (keep) {
    for (double e : errors) sums.kept.push_back(std::abs(e));
    return;
  }
  if (per_star.size() < n) per_star.resize(n);
  for (auto& values : per_star) values.clear();
  std::size_t pair = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j, ++pair) {
      per_star[i].push_back(std::abs(errors[pair]));
      per_star[j].push_back(std::abs(errors[pair]));
    }
  }
  std::vector<double> medians;
  for (std::size_t i = 0; i < n; ++i) medians.push_back(medianInPlace(per_star[i]));
  sums.star_medians.push_back(std::move(medians));
}

// Index of pair (i, j), i < j, of n stars in pair order.
std::size_t pairIndex(std::size_t n, std::size_t i, std::size_t j) { return i * n - i * (i + 1) / 2 + (j - i - 1); }

// The stars of one frame whose median |angle error| over their pairs exceeds `threshold`, with
// that median, from the frame's |errors| in pair order. A star's median exceeds the threshold
// exactly when no more values than the median's index are at or below it, so medians are
// selected only for the few stars that do.
void addFrameOutliers(const CalibrationFrame& frame, const double* sizes, double threshold,
                      std::vector<CalibrationResult::Outlier>& outliers) {
  const std::size_t n = frame.stars.size(), median_index = (n - 1) / 2;
  std::vector<std::size_t> not_above(n, 0);
  std::size_t pair = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j, ++pair) {
      const auto within = static_cast<std::size_t>(sizes[pair] <= threshold);
      not_above[i] += within;
      not_above[j] += within;
    }
  }
  std::vector<double> values;
  for (std::size_t i = 0; i < n; ++i) {
    if (not_above[i] > median_index) continue;
    values.clear();
    for (std::size_t j = 0; j < n; ++j) {
      if (j != i) values.push_back(sizes[pairIndex(n, std::min(i, j), std::max(i, j))]);
    }
    outliers.push_back({frame.name, frame.stars[i].catalog_id, medianInPlace(values)});
  }
}

// The pair equations of one calibration: every in-frame pair of the selected stars.
class PairSystem {
 public:
  PairSystem(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal, std::vector<int> free,
             std::size_t keep_values_at_most = CalibrationOptions{}.pair_values_kept_at_most)
      : frames_(frames), nominal_(nominal), free_(std::move(free)), keep_values_at_most_(keep_values_at_most) {
    for (const auto& f : frames_) pairs_ += f.stars.size() * (f.stars.size() - 1) / 2;
  }

  struct Linearised {
    Eigen::MatrixXd normal;  // J^T W J of the free parameters
    Eigen::VectorXd rhs;     // J^T W r
    std::optional<double> median_abs_residual;             // when it fell into the window
    std::vector<std::vector<Eigen::Vector3d>> directions;  // w of every star, frame by frame
    std::vector<std::vector<double>> kept_abs_residuals;   // per chunk, when asked to keep them
  };
  // One pass over all pairs at parameters theta, Huber-weighted at robust_scale, looking for the
  // median |residual| near expected_median (0: nowhere in particular). With keep_values, every
  // |residual| is kept as well when there are few enough, for a median that missed the window.
  Linearised linearise(const Vector6& theta, double robust_scale, double expected_median = 0.0, bool keep_values = false) const;
  // The median |residual| of the pairs where `step` was linearised (exact).
  double medianAbsoluteResidual(const Linearised& step) const;
  // RMS of the pairs' angle errors (arcsec) at theta.
  double angleErrorRms(const Vector6& theta) const;
  // The same from the star directions of a linearisation (at its parameters).
  double angleErrorRms(const std::vector<std::vector<Eigen::Vector3d>>& directions) const;
  // What is known once the fit is at theta, from one measurement of every star: the covariance's
  // sandwich (at the final robust scale), the RMS angle error, and the stars whose pairs
  // disagree with the fit far more than the rest.
  struct AfterFit {
    Eigen::MatrixXd bread;  // sum of psi'(r) g g^T of the free parameters
    Matrix6 dyadic = Matrix6::Zero();
    double rms_arcsec = 0.0;
    std::vector<CalibrationResult::Outlier> outliers;
  };
  AfterFit afterFit(const Vector6& theta, double robust_scale) const;

 private:
  Eigen::MatrixXd freeBlock(const Matrix6& lower) const;  // the free parameters' rows and columns
  std::size_t pairsIn(FrameRange range) const {
    std::size_t pairs = 0;
    for (std::size_t f = range.first; f < range.last; ++f) pairs += frames_[f].stars.size() * (frames_[f].stars.size() - 1) / 2;
    return pairs;
  }
  // Every pair's angle error (arcsec) of the frames in range, frame by frame: visit(f, errors).
  template <class Visit>
  void forEachFrameAngleErrors(const CameraModel& camera, FrameRange range, const Visit& visit) const;

  const std::vector<CalibrationFrame>& frames_;
  const CameraModel& nominal_;
  std::vector<int> free_;
  std::size_t keep_values_at_most_;
  std::size_t pairs_ = 0;
};

PairSystem::Linearised PairSystem::linearise(const Vector6& theta, double robust_scale, double expected_median, bool keep_values) const {
  const CameraModel camera = withParameters(nominal_, theta);
  const MedianWindow window = MedianWindow::around(expected_median, pairs_);
  const bool keep = keep_values && pairs_ <= keep_values_at_most_;
  Linearised out;
  out.directions.resize(frames_.size());
  auto parts = overChunks<NormalSums>(frames_.size(), [&](FrameRange range) {
    NormalSums sums;
    if (keep) sums.kept.reserve(pairsIn(range));
    for (std::size_t f = range.first; f < range.last; ++f) {
      const std::vector<Measured> measured = measuredStars(camera, frames_[f]);
      addFrameNormals(frames_[f], measured, robust_scale, window, keep, sums);
      for (const Measured& star : measured) out.directions[f].push_back(star.w);
    }
    return sums;
  });
  Matrix6 normal = Matrix6::Zero();
  Vector6 rhs = Vector6::Zero();
  std::size_t below = 0;
  std::vector<double> in_window;
  for (auto& part : parts) {
    normal += part.normal;
    rhs += part.rhs;
    below += part.below_window;
    in_window.insert(in_window.end(), part.in_window.begin(), part.in_window.end());
    if (keep) out.kept_abs_residuals.push_back(std::move(part.kept));
  }
  const std::size_t k = pairs_ / 2;
  if (k >= below && k - below < in_window.size()) {
    const auto kth = in_window.begin() + static_cast<std::ptrdiff_t>(k - below);
    std::nth_element(in_window.begin(), kth, in_window.end());
    out.median_abs_residual = *kth;
  }
  out.normal = freeBlock(normal);
  out.rhs.resize(static_cast<Eigen::Index>(free_.size()));
  for (std::size_t a = 0; a < free_.size(); ++a) out.rhs[a] = rhs[free_[a]];
  return out;
}

double PairSystem::medianAbsoluteResidual(const Linearised& step) const {
  if (step.median_abs_residual) return *step.median_abs_residual;
  if (pairs_ == 0) return 0.0;
  if (!step.kept_abs_residuals.empty()) return kthSmallestKept(step.kept_abs_residuals, pairs_ / 2);
  return kthSmallest(frames_.size(), pairs_ / 2, [&](FrameRange range, const auto& take) {
    forEachResidual(frames_, step.directions, range, [&](double r) { take(std::abs(r)); });
  });
}

Eigen::MatrixXd PairSystem::freeBlock(const Matrix6& lower) const {
  const Matrix6 symmetric = lower.selfadjointView<Eigen::Lower>();
  const int n_free = static_cast<int>(free_.size());
  Eigen::MatrixXd block(n_free, n_free);
  for (int a = 0; a < n_free; ++a) {
    for (int b = 0; b < n_free; ++b) block(a, b) = symmetric(free_[a], free_[b]);
  }
  return block;
}

template <class Visit>
void PairSystem::forEachFrameAngleErrors(const CameraModel& camera, FrameRange range, const Visit& visit) const {
  std::vector<Eigen::Vector3d> w;
  std::vector<double> errors;
  for (std::size_t f = range.first; f < range.last; ++f) {
    const CalibrationFrame& frame = frames_[f];
    w.clear();
    for (const auto& star : frame.stars) w.push_back(measure(camera, star).w);
    frameAngleErrors(frame, w, errors);
    visit(f, errors);
  }
}

double PairSystem::angleErrorRms(const Vector6& theta) const {
  const CameraModel camera = withParameters(nominal_, theta);
  std::vector<std::vector<Eigen::Vector3d>> directions(frames_.size());
  overChunks<int>(frames_.size(), [&](FrameRange range) {
    for (std::size_t f = range.first; f < range.last; ++f) {
      for (const auto& star : frames_[f].stars) directions[f].push_back(measure(camera, star).w);
    }
    return 0;
  });
  return angleErrorRms(directions);
}

double PairSystem::angleErrorRms(const std::vector<std::vector<Eigen::Vector3d>>& directions) const {
  const auto parts = overChunks<double>(frames_.size(), [&](FrameRange range) {
    double sum = 0.0;
    std::vector<double> errors;
    for (std::size_t f = range.first; f < range.last; ++f) {
      frameAngleErrors(frames_[f], directions[f], errors);
      for (double e : errors) sum += e * e;
    }
    return sum;
  });
  double sum = 0.0;
  for (double part : parts) sum += part;
  return pairs_ ? std::sqrt(sum / static_cast<double>(pairs_)) : 0.0;
}

// A star is an outlier when the median angle error of its pairs in its frame exceeds both five
// robust sigmas of all pairs and 1 arcsec. When the |errors| are few enough to keep, the robust
// sigma and the outliers come from them; otherwise each star's median is kept (a number per
// star) and the robust sigma is selected exactly in further passes over the pairs.
PairSystem::AfterFit PairSystem::afterFit(const Vector6& theta, double robust_scale) const {
  const CameraModel camera = withParameters(nominal_, theta);
  const bool keep = pairs_ <= keep_values_at_most_;
  struct Part {
    SandwichSums sandwich;
    AngleErrorSums errors;
  };
  auto parts = overChunks<Part>(frames_.size(), [&](FrameRange range) {
    Part part;
    if (keep) part.errors.kept.reserve(pairsIn(range));
    std::vector<std::vector<double>> per_star;
    std::vector<Eigen::Vector3d> w;
    std::vector<double> errors;
    for (std::size_t f = range.first; f < range.last; ++f) {
      const std::vector<Measured> measured = measuredStars(camera, frames_[f]);
      addFrameSandwich(frames_[f], measured, robust_scale, part.sandwich);
      w.clear();
      for (const Measured& star : measured) w.push_back(star.w);
      frameAngleErrors(frames_[f], w, errors);
      addFrameAngleErrors(errors, w.size(), keep, part.errors, per_star);
    }
    return part;
  });
  AfterFit out;
  Matrix6 bread = Matrix6::Zero();
  std::unordered_map<int, Vector6> catalog_star_scores;  // the same catalog star across frames
  OctaveHistogram octaves;
  std::vector<std::vector<double>> kept;
  for (auto& part : parts) {
    bread += part.sandwich.bread;
    out.dyadic += part.sandwich.pair_dyadic;
    for (const auto& [id, score] : part.sandwich.catalog_star_scores) {
      auto [it, added] = catalog_star_scores.try_emplace(id, Vector6::Zero());
      it->second += score;
    }
    octaves.add(part.errors.octaves);
    if (keep) kept.push_back(std::move(part.errors.kept));
  }
  // In catalog order, so that the sum does not depend on how the map is laid out.
  std::vector<std::pair<int, const Vector6*>> by_star;
  by_star.reserve(catalog_star_scores.size());
  for (const auto& [id, score] : catalog_star_scores) by_star.emplace_back(id, &score);
  std::sort(by_star.begin(), by_star.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [id, score] : by_star) out.dyadic += *score * score->transpose();
  out.bread = freeBlock(bread);

  auto each_error = [&](FrameRange range, const auto& take) {
    forEachFrameAngleErrors(camera, range, [&](std::size_t, const std::vector<double>& errors) {
      for (double e : errors) take(std::abs(e));
    });
  };
  const double median = keep ? kthSmallestKept(kept, pairs_ / 2, &octaves) : kthSmallest(frames_.size(), pairs_ / 2, each_error, &octaves);
  const double typical = 1.4826 * median;
  const double outlier_threshold = std::max(5.0 * typical, 1.0);
  for (std::size_t c = 0; c < parts.size(); ++c) {
    out.rms_arcsec += parts[c].errors.sum_of_squares;
    std::size_t f = c * selection::kFramesPerChunk, offset = 0;
    if (keep) {
      for (; f < std::min(frames_.size(), (c + 1) * selection::kFramesPerChunk); ++f) {
        addFrameOutliers(frames_[f], kept[c].data() + offset, outlier_threshold, out.outliers);
        offset += frames_[f].stars.size() * (frames_[f].stars.size() - 1) / 2;
      }
      continue;
    }
    for (const auto& medians : parts[c].errors.star_medians) {
      for (std::size_t i = 0; i < medians.size(); ++i) {
        if (medians[i] > outlier_threshold) out.outliers.push_back({frames_[f].name, frames_[f].stars[i].catalog_id, medians[i]});
      }
      ++f;
    }
  }
  out.rms_arcsec = std::sqrt(out.rms_arcsec / static_cast<double>(pairs_));
  return out;
}

// Covariance of the free parameters. Pairs that share a star are not independent (a frame of n
// stars gives n(n-1)/2 pairs from only 2n measured coordinates), so the formal sigma^2 (J^T J)^-1
// is several times too small (6-7x on the he2016 experiment). The dyadic sandwich treats every
// two pairs that share a star as correlated, and the same catalog star in several frames as one
// (its catalog position error is common to them): A^-1 M A^-1 with
// M = sum_k S_k S_k^T - sum_pairs s s^T, s = w r dR/dtheta of a pair, S_k the sum of s over the
// pairs of catalog star k, and A = sum psi'(r) g g^T the slope of the Huber estimating equation
// (the pairs the fit down-weights count in M by their bounded influence, not in A).
// M is a difference, and with few stars a weakly determined direction can come out negative
// (correlations beyond 1): such eigenvalues are set to zero, as Cameron, Gelbach & Miller (2011)
// do for multi-way clustering, and the count is returned so that the quality says so.
struct Covariance {
  Eigen::MatrixXd matrix;
  int negative_eigenvalues = 0;
};
Covariance parameterCovariance(const Eigen::MatrixXd& normal, const Matrix6& dyadic, const std::vector<int>& free) {
  const int n_free = static_cast<int>(free.size());
  Eigen::MatrixXd meat(n_free, n_free);
  for (int a = 0; a < n_free; ++a) {
    for (int b = 0; b < n_free; ++b) meat(a, b) = dyadic(free[a], free[b]);
  }
  const Eigen::MatrixXd inverse = normal.inverse();
  Covariance out{inverse * meat * inverse};
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(out.matrix);
  Eigen::VectorXd values = eigen.eigenvalues();
  for (Eigen::Index k = 0; k < values.size(); ++k) {
    if (values[k] < 0.0) {
      values[k] = 0.0;
      ++out.negative_eigenvalues;
    }
  }
  if (out.negative_eigenvalues > 0) out.matrix = eigen.eigenvectors() * values.asDiagonal() * eigen.eigenvectors().transpose();
  return out;
}

// Gauss-Newton from the nominal camera, with Huber weights from the second iteration on. The
// robust scale returned is the one the last step ended with: the final weights. The first step's
// star directions, at the nominal camera, also give the RMS angle error before the fit.
struct Solution {
  Vector6 theta;
  double robust_scale = 0.0;
};
Solution solve(const PairSystem& system, const CameraModel& nominal, const std::vector<int>& free, const CalibrationOptions& options,
              CalibrationResult& result, const std::string& what) {
  Vector6 theta;
  theta << nominal.focal_mm, nominal.cx_mm, nominal.cy_mm, 0.0, 0.0, 0.0;
  const int n_free = static_cast<int>(free.size());
  double robust_scale = 0.0;
  // While the median moves by more than its window (the first steps), the residuals are kept so
  // that it is selected from them without another pass; a median found in its window predicts
  // that the next one will be too.
  bool median_moving = true;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    const bool median_needed = options.robust && iteration >= 1;
    const PairSystem::Linearised step = system.linearise(theta, robust_scale, robust_scale / 1.4826, median_needed && median_moving);
    if (iteration == 0) {
      requireWellConditioned(step.normal, result, what);
      result.rms_before_arcsec = system.angleErrorRms(step.directions);  // at the nominal camera
    }
    const Eigen::VectorXd delta = -step.normal.ldlt().solve(step.rhs);
    if (!delta.allFinite()) throw NoSolutionError(what + ": the least-squares step is not finite");
    // The next step's weights come from the residuals this step was linearised at.
    if (median_needed) {
      robust_scale = 1.4826 * system.medianAbsoluteResidual(step);
      median_moving = !step.median_abs_residual.has_value();
    }
    for (int a = 0; a < n_free; ++a) theta[free[a]] += delta[a];
    result.iterations = iteration + 1;
    if (!(theta[0] > 0.5 * nominal.focal_mm && theta[0] < 2.0 * nominal.focal_mm) || !std::isfinite(theta[0])) {
      throw NoSolutionError(what + ": diverged (focal length " + std::to_string(theta[0]) + " mm)");
    }
    const bool small = std::abs(delta[0]) < 1e-9 && (n_free < 3 || delta.segment(1, std::min(2, n_free - 1)).norm() < 1e-9);
    if (small && iteration >= 2) break;
    if (iteration == options.max_iterations - 1) throw NoSolutionError(what + ": did not converge");
  }
  return {theta, robust_scale};
}

void setEstimate(const Covariance& estimated, const Vector6& theta, const std::vector<int>& free, CalibrationResult& result) {
  const Eigen::MatrixXd& covariance = estimated.matrix;
  result.covariance_negative_eigenvalues = estimated.negative_eigenvalues;
  const int n_free = static_cast<int>(free.size());
  result.standard_errors_method = "dyadic sandwich: pairs that share a star, in any frame, are correlated; Huber-bounded pairs by their influence";
  result.values.resize(n_free);
  result.standard_errors.resize(n_free);
  result.correlations.resize(n_free, n_free);
  for (int a = 0; a < n_free; ++a) {
    result.values[a] = theta[free[a]];
    result.standard_errors[a] = std::sqrt(covariance(a, a));
    for (int b = 0; b < n_free; ++b) {
      const double scale = std::sqrt(covariance(a, a) * covariance(b, b));
      result.correlations(a, b) = scale > 0.0 ? covariance(a, b) / scale : (a == b ? 1.0 : 0.0);
    }
  }
}

}  // namespace

PairResidual pairResidual(const CameraModel& camera, const CalibrationStar& a, const CalibrationStar& b) {
  const PairTerm term = pairTerm(measure(camera, a), measure(camera, b), a.reference, b.reference);
  return {term.residual, term.gradient};
}

PairLinearisation lineariseAllPairs(const std::vector<CalibrationFrame>& frames, const CameraModel& camera, double robust_scale) {
  const PairSystem system(frames, camera, {0, 1, 2, 3, 4, 5});
  const Vector6 theta = parametersOf(camera);
  const PairSystem::Linearised linearised = system.linearise(theta, robust_scale);
  PairLinearisation out{{}, linearised.rhs, linearised.normal};
  forEachResidual(frames, linearised.directions, {0, frames.size()}, [&](double r) { out.residuals.push_back(r); });
  return out;
}

double pairAngleRmsArcsec(const std::vector<CalibrationFrame>& frames, const CameraModel& camera) {
  const PairSystem system(frames, camera, {});
  return system.angleErrorRms(parametersOf(camera));
}

CalibrationResult calibrate(const std::vector<CalibrationFrame>& input_frames, const CameraModel& nominal,
                            const CalibrationOptions& options) {
  CalibrationResult result;
  result.model = options.model;
  result.selection = options.selection;
  const double beta = betaMaxRad(options.q1_for_beta, nominal.focal_mm, options.epsilon_mm);
  result.beta_max_deg = beta * kRadToDeg;
  const std::vector<CalibrationFrame> frames = selectStars(input_frames, nominal, options, beta);
  const std::vector<int> free = freeParameters(options);
  for (int p : free) result.parameters.push_back(kParameterNames[p]);
  result.frames = static_cast<int>(frames.size());
  for (const auto& f : frames) {
    result.stars += static_cast<int>(f.stars.size());
    result.pairs += static_cast<int>(f.stars.size() * (f.stars.size() - 1) / 2);
  }
  const std::string what = toString(options.model) + " model, " + toString(options.selection) + " stars";
  requireEnoughData(frames, result, what);

  const PairSystem system(frames, nominal, free, options.pair_values_kept_at_most);
  const auto [theta, robust_scale] = solve(system, nominal, free, options, result, what);
  PairSystem::AfterFit after = system.afterFit(theta, robust_scale);
  setEstimate(parameterCovariance(after.bread, after.dyadic, free), theta, free, result);
  result.camera = withParameters(nominal, theta);
  result.rms_after_arcsec = after.rms_arcsec;
  result.outliers = std::move(after.outliers);
  return result;
}

double standardErrorOf(const CalibrationResult& result, const std::string& name) {
  for (std::size_t a = 0; a < result.parameters.size(); ++a) {
    if (result.parameters[a] == name) return result.standard_errors[static_cast<Eigen::Index>(a)];
  }
  return 0.0;
}

namespace {

// A principal point known no better than 1 % of the detector diagonal (a lens centred by hand
// does as well) adds only its correlation with f and q1: the data do not determine it.
std::optional<std::string> principalPointUndetermined(const CalibrationResult& result, const CameraModel& nominal) {
  const double se_px = std::max(standardErrorOf(result, "cx_mm"), standardErrorOf(result, "cy_mm")) / nominal.pitch_mm;
  const double limit_px = 0.01 * std::hypot(nominal.width_px, nominal.height_px);
  if (!(se_px > limit_px)) return std::nullopt;
  char text[160];
  std::snprintf(text, sizeof text, "its standard error would be %.1f px, more than 1 %% of the diagonal (%.1f px)", se_px,
                limit_px);
  return std::string(text);
}

// A distortion term smaller than twice its standard error is noise the fit would hand to f.
std::optional<std::string> distortionUndetermined(const CalibrationResult& result, const CalibrationOptions& options) {
  if (options.model != CalibrationModel::kJoint || options.distortion_terms != 1) return std::nullopt;
  const double q1 = result.camera.q1, se = standardErrorOf(result, "q1");
  if (!(std::abs(q1) < 2.0 * se)) return std::nullopt;
  char text[128];
  std::snprintf(text, sizeof text, "q1 = %.3g is within twice its standard error (%.3g)", q1, se);
  return std::string(text);
}

}  // namespace

CalibrationResult calibrateWhatTheDataDetermine(const std::vector<CalibrationFrame>& frames, const CameraModel& nominal,
                                                const CalibrationOptions& options) {
  try {
    CalibrationResult result = calibrate(frames, nominal, options);
    CalibrationOptions fewer = options;
    std::string note;
    if (options.fit_principal_point) {
      if (const auto why = principalPointUndetermined(result, nominal)) {
        fewer.fit_principal_point = false;
        note = "principal point held at its nominal value: " + *why;
        result = calibrate(frames, nominal, fewer);
      }
    }
    if (const auto why = distortionUndetermined(result, options)) {
      fewer.model = CalibrationModel::kPaper;
      note += std::string(note.empty() ? "" : "; ") + "distortion held at zero: " + *why;
      result = calibrate(frames, nominal, fewer);
    }
    result.note = note;
    return result;
  } catch (const NoSolutionError& first) {
    CalibrationOptions fewer = options;
    fewer.fit_principal_point = false;
    try {
      CalibrationResult result = calibrate(frames, nominal, fewer);
      result.note = std::string("principal point fixed at its nominal value: ") + first.what();
      return result;
    } catch (const NoSolutionError&) {
      fewer.model = CalibrationModel::kPaper;
      CalibrationResult result = calibrate(frames, nominal, fewer);
      result.note = std::string("focal length only (principal point and distortion fixed): ") + first.what();
      return result;
    }
  }
}

CalibrationQuality assessCalibration(const CalibrationResult& r) {
  CalibrationQuality q;
  for (const char* name : {"f_mm", "cx_mm", "cy_mm", "q1"}) {
    if (std::find(r.parameters.begin(), r.parameters.end(), name) == r.parameters.end()) q.held.push_back(name);
  }
  const CameraModel& c = r.camera;
  const double corner_mm = 0.5 * std::hypot(c.width_px, c.height_px) * c.pitch_mm;
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    const double se = r.standard_errors[static_cast<Eigen::Index>(a)];
    const std::string& name = r.parameters[a];
    if (name == "q1") {
      q.standard_errors_px.push_back({"q1_at_corner", se * corner_mm * corner_mm * corner_mm / c.pitch_mm});
    } else if (name == "f_mm" || name == "cx_mm" || name == "cy_mm") {
      q.standard_errors_px.push_back({name.substr(0, name.size() - 3), se / c.pitch_mm});  // "f", "cx", "cy": in px
    }
    for (std::size_t b = a + 1; b < r.parameters.size(); ++b) {
      const double rho = std::abs(r.correlations(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)));
      if (rho > q.largest_correlation) {
        q.largest_correlation = rho;
        q.most_correlated = r.parameters[a] + "/" + r.parameters[b];
      }
    }
  }
  char text[160];
  const double focal_relative = r.standard_errors.size() > 0 ? r.standard_errors[0] / c.focal_mm : 0.0;
  if (focal_relative > 1e-3) {
    std::snprintf(text, sizeof text, "focal length known to %.2f %% only", 100.0 * focal_relative);
    q.warnings.push_back(text);
  }
  if (q.largest_correlation > 0.98) {
    std::snprintf(text, sizeof text, "%s correlated at %.3f: the data barely separate them", q.most_correlated.c_str(),
                  q.largest_correlation);
    q.warnings.push_back(text);
  }
  const double diagonal_px = std::hypot(c.width_px, c.height_px);
  for (const auto& [name, px] : q.standard_errors_px) {
    if ((name == "cx" || name == "cy") && px > 0.01 * diagonal_px) {
      std::snprintf(text, sizeof text, "%s known to %.1f px only (more than 1 %% of the diagonal)", name.c_str(), px);
      q.warnings.push_back(text);
    }
  }
  if (r.covariance_negative_eigenvalues > 0) {
    q.warnings.push_back("standard errors rough: the sandwich covariance had " + std::to_string(r.covariance_negative_eigenvalues) +
                         " negative eigenvalue(s), set to zero");
  }
  if (r.stars < 15) q.warnings.push_back("only " + std::to_string(r.stars) + " stars");
  q.weak = !q.warnings.empty();
  return q;
}

nlohmann::json toJson(const CalibrationQuality& q) {
  nlohmann::json errors = nlohmann::json::object();
  for (const auto& [name, px] : q.standard_errors_px) errors[name] = px;
  return {{"verdict", q.weak ? "weak" : "good"},
          {"held", q.held},
          {"standard_errors_px", errors},
          {"largest_correlation", q.largest_correlation},
          {"most_correlated", q.most_correlated},
          {"warnings", q.warnings}};
}

nlohmann::json toJson(const CalibrationResult& r) {
  nlohmann::json parameters = nlohmann::json::object();
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    parameters[r.parameters[a]] = {{"value", r.values[a]}, {"standard_error", r.standard_errors[a]}};
  }
  nlohmann::json correlations = nlohmann::json::array();
  for (Eigen::Index a = 0; a < r.correlations.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < r.correlations.cols(); ++b) row.push_back(r.correlations(a, b));
    correlations.push_back(row);
  }
  nlohmann::json outliers = nlohmann::json::array();
  for (const auto& o : r.outliers) {
    outliers.push_back({{"frame", o.frame}, {"catalog_id", o.catalog_id}, {"median_residual_arcsec", o.median_residual_arcsec}});
  }
  const auto& c = r.camera;
  return {{"model", toString(r.model)},
          {"selection", toString(r.selection)},
          {"beta_max_deg", r.beta_max_deg},
          {"camera",
           {{"focal_mm", c.focal_mm}, {"cx_mm", c.cx_mm}, {"cy_mm", c.cy_mm}, {"pitch_mm", c.pitch_mm},
            {"width_px", c.width_px}, {"height_px", c.height_px}, {"q1", c.q1}, {"q2", c.q2}, {"q3", c.q3}}},
          {"parameters", parameters},
          {"parameter_order", r.parameters},
          {"correlations", correlations},
          {"frames", r.frames},
          {"stars", r.stars},
          {"pairs", r.pairs},
          {"iterations", r.iterations},
          {"residual_rms_before_arcsec", r.rms_before_arcsec},
          {"residual_rms_after_arcsec", r.rms_after_arcsec},
          {"standard_errors_method", r.standard_errors_method},
          {"covariance_negative_eigenvalues", r.covariance_negative_eigenvalues},
          {"quality", toJson(assessCalibration(r))},
          {"outliers", outliers},
          {"note", r.note}};
}

}  // namespace starcal
