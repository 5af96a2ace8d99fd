#include "sandwich.hpp"

#include <cmath>
#include <cstddef>

namespace starcal::calib {
namespace {

// One frame's coordinate arrays, row by row: w x, y, z; v x, y, z; the Jacobian entries (k, c)
// at 6 + N k + c; then room for a row's weights (6 + 3N), gradients (N rows) and scores (N rows).
template <int N>
constexpr int kWeightsRow = 6 + 3 * N;
template <int N>
std::vector<double> sandwichRows(const CalibrationFrame& frame, const std::vector<Measured<N>>& measured) {
  const std::size_t n = frame.stars.size();
  std::vector<double> arrays((kWeightsRow<N> + 1 + 2 * N) * n);
  auto row = [&](int k) { return arrays.data() + static_cast<std::size_t>(k) * n; };
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      row(k)[i] = measured[i].w[k];
      row(3 + k)[i] = frame.stars[i].reference[k];
      for (int c = 0; c < N; ++c) row(6 + N * k + c)[i] = measured[i].jacobian(k, c);
    }
  }
  return arrays;
}

// The lower triangles (N (N + 1) / 2 entries, row by row) of the bread and of the pair dyadic.
template <int N>
inline void loadLowerTriangles(const SandwichSums<N>& sums, double* bread, double* dyadic) {
  for (int a = 0, e = 0; a < N; ++a) {
    for (int b = 0; b <= a; ++b, ++e) {
      bread[e] = sums.bread(a, b);
      dyadic[e] = sums.pair_dyadic(a, b);
    }
  }
}

// Both triangles of the pair sums hold the same products, so the lower one is summed and copied.
template <int N>
inline void storeLowerTriangles(const double* bread, const double* dyadic, SandwichSums<N>& sums) {
  for (int a = 0, e = 0; a < N; ++a) {
    for (int b = 0; b <= a; ++b, ++e) {
      sums.bread(a, b) = bread[e];
      sums.pair_dyadic(a, b) = sums.pair_dyadic(b, a) = dyadic[e];
    }
  }
}

}  // namespace

template <int N>
void addFrameSandwich(const CalibrationFrame& frame, const std::vector<Measured<N>>& measured, double robust_scale, SandwichSums<N>& sums) {
  const std::size_t n = frame.stars.size();
  std::vector<double> arrays = sandwichRows<N>(frame, measured);
  auto row = [&](int k) { return arrays.data() + static_cast<std::size_t>(k) * n; };
  const double *wx = row(0), *wy = row(1), *wz = row(2), *vx = row(3), *vy = row(4), *vz = row(5);
  double* weights = row(kWeightsRow<N>);
  double* gradients = row(kWeightsRow<N> + 1);  // N rows
  double* scores = row(kWeightsRow<N> + 1 + N);  // N rows
  const double huber_limit = huberLimit(robust_scale);
  std::vector<Vector<N>> star_scores(n, Vector<N>::Zero());
  // The lower triangles of the bread and of the pair dyadic, carried on from earlier frames.
  constexpr int kTriangle = N * (N + 1) / 2;
  double bread[kTriangle], dyadic[kTriangle];
  loadLowerTriangles(sums, bread, dyadic);
  for (std::size_t i = 0; i < n; ++i) {
    const double wxi = wx[i], wyi = wy[i], wzi = wz[i], vxi = vx[i], vyi = vy[i], vzi = vz[i];
    double jacobian_i[3 * N];
    for (int e = 0; e < 3 * N; ++e) jacobian_i[e] = row(6 + e)[i];
#pragma omp simd
    for (std::size_t j = i + 1; j < n; ++j) {
      const double r = cosineResidual(vxi, vyi, vzi, vx[j], vy[j], vz[j], wxi, wyi, wzi, wx[j], wy[j], wz[j]);
      const double size = std::abs(r);
      // huberWeight(r, robust_scale) written out, with the limit hoisted (huberLimit), so that
      // the weight is one compare and select and the loop vectorises. The two agree for every r
      // and scale; keep them in step, since no test compares them directly.
      const double weight = size > huber_limit ? huber_limit / size : 1.0;
      weights[j] = weight;
      const double weighted = weight * r;
      for (int c = 0; c < N; ++c) {
        const double from_i = wx[j] * jacobian_i[c] + wy[j] * jacobian_i[N + c] + wz[j] * jacobian_i[2 * N + c];
        const double from_j = wxi * row(6 + c)[j] + wyi * row(6 + N + c)[j] + wzi * row(6 + 2 * N + c)[j];
        const double g = -(from_i + from_j);
        gradients[c * n + j] = g;
        scores[c * n + j] = weighted * g;
      }
    }
    for (std::size_t j = i + 1; j < n; ++j) {
      double g[N], score[N];
      for (int c = 0; c < N; ++c) {
        g[c] = gradients[c * n + j];
        score[c] = scores[c * n + j];
      }
      // Huber's psi(r) = w r has slope 1 inside the threshold and 0 beyond: a down-weighted
      // pair moves the estimate by a bounded amount, so it adds nothing to the bread.
      if (weights[j] == 1.0) {
        for (int a = 0, e = 0; a < N; ++a) {
          for (int b = 0; b <= a; ++b, ++e) bread[e] += g[b] * g[a];
        }
      }
      for (int a = 0, e = 0; a < N; ++a) {
        for (int b = 0; b <= a; ++b, ++e) dyadic[e] -= score[a] * score[b];  // counted twice below (once per star), once is right
      }
      for (int c = 0; c < N; ++c) {
        star_scores[i][c] += score[c];
        star_scores[j][c] += score[c];
      }
    }
  }
  storeLowerTriangles(bread, dyadic, sums);
  for (std::size_t k = 0; k < n; ++k) {
    auto [it, added] = sums.catalog_star_scores.try_emplace(frame.stars[k].catalog_id, Vector<N>::Zero());
    it->second += star_scores[k];
  }
}

// The models' layouts: the radial model's six slots, Brown-Conrady's fifteen.
template void addFrameSandwich<6>(const CalibrationFrame&, const std::vector<Measured<6>>&, double, SandwichSums<6>&);
template void addFrameSandwich<15>(const CalibrationFrame&, const std::vector<Measured<15>>&, double, SandwichSums<15>&);
template void addFrameSandwich<7>(const CalibrationFrame&, const std::vector<Measured<7>>&, double, SandwichSums<7>&);

}  // namespace starcal::calib
