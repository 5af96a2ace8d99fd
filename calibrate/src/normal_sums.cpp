#include "normal_sums.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace starcal::calib {
namespace {

// One frame's measured and catalog directions as coordinate arrays, and the per-star sums
// q_i = sum_j weight r_ij w_j of its pairs.
class StarArrays {
 public:
  template <int N>
  StarArrays(const CalibrationFrame& frame, const std::vector<Measured<N>>& m) : n_(m.size()), data_(12 * m.size(), 0.0) {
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
    for (std::size_t j = i + 1; j < n_; ++j) r[j] = cosineResidual(vxi, vyi, vzi, vx[j], vy[j], vz[j], wxi, wyi, wzi, wx[j], wy[j], wz[j]);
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

}  // namespace

// One frame's pairs added to `sums` with work that grows with its n stars, not its n(n-1)/2
// pairs. With a_ij = J_i^T w_j a pair's gradient is g_ij = -(a_ij + a_ji), so over the pairs
//   sum g g^T = sum_i J_i^T W J_i + (C + C^T)/2 - 2 sum_i e_i e_i^T,
// W = sum_j w_j w_j^T, e_i = a_ii, C = sum_ij a_ij a_ji^T = sum_ab t_ab t_ba^T with
// t_ab = sum_i w_i[b] J_i[a,:]; and sum weight r g = -sum_i J_i^T q_i, q_i = sum_j weight r_ij w_j.
// Per pair only its residual is computed; the few pairs that the Huber weights down-weight are
// taken out of the unit-weight normal matrix one by one.
template <int N>
void addFrameNormals(const CalibrationFrame& frame, const std::vector<Measured<N>>& m, double robust_scale, const MedianWindow& window,
                     bool keep_values, NormalSums<N>& sums) {
  const std::size_t n = m.size();
  Eigen::Matrix3d w_outer = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, N, 9> t = Eigen::Matrix<double, N, 9>::Zero();  // column 3a+b: t_ab
  Matrix<N> self = Matrix<N>::Zero();                                  // sum e e^T
  for (const Measured<N>& star : m) {
    w_outer.noalias() += star.w * star.w.transpose();
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) t.col(3 * a + b).noalias() += star.w[b] * star.jacobian.row(a).transpose();
    }
    const Vector<N> e = star.jacobian.transpose() * star.w;
    self.noalias() += e * e.transpose();
  }
  // The pair loops run over coordinate arrays, so that the compiler can vectorise them.
  StarArrays stars(frame, m);
  std::vector<double> residual(n), size(n), weighted(n), scratch(n);
  std::vector<std::size_t> beyond(n);       // the pairs of a row that the Huber weights bound
  Matrix<N> down_weighted = Matrix<N>::Zero();  // sum (1 - weight) g g^T
  std::size_t below = 0;                    // a local: a counter in `sums` is a store per pair
  const double huber_limit = huberLimit(robust_scale);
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
      const Vector<N> g = -(m[i].jacobian.transpose() * m[j].w + m[j].jacobian.transpose() * m[i].w);
      down_weighted.noalias() += (1.0 - weight) * g * g.transpose();
    }
    stars.spreadWeighted(i, weighted);
  }
  sums.below_window += below;
  Matrix<N> cross = Matrix<N>::Zero();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) cross.noalias() += t.col(3 * a + b) * t.col(3 * b + a).transpose();
  }
  Matrix<N> normal = 0.5 * (cross + cross.transpose()) - 2.0 * self - down_weighted;
  for (std::size_t i = 0; i < n; ++i) {
    normal.noalias() += m[i].jacobian.transpose() * w_outer * m[i].jacobian;
    sums.rhs.noalias() -= m[i].jacobian.transpose() * stars.q(i);
  }
  sums.normal += normal;
}

// The models' layouts: the radial model's six slots, Brown-Conrady's fifteen.
template void addFrameNormals<6>(const CalibrationFrame&, const std::vector<Measured<6>>&, double, const MedianWindow&, bool,
                                 NormalSums<6>&);
template void addFrameNormals<15>(const CalibrationFrame&, const std::vector<Measured<15>>&, double, const MedianWindow&, bool,
                                  NormalSums<15>&);
template void addFrameNormals<7>(const CalibrationFrame&, const std::vector<Measured<7>>&, double, const MedianWindow&, bool,
                                 NormalSums<7>&);

}  // namespace starcal::calib
