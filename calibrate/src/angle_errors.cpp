#include "angle_errors.hpp"

#include <algorithm>
#include <cmath>

#include "pair_model.hpp"

namespace starcal::calib {
namespace {

double medianInPlace(std::vector<double>& values) {
  if (values.empty()) return 0.0;
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

// Index of pair (i, j), i < j, of n stars in pair order.
std::size_t pairIndex(std::size_t n, std::size_t i, std::size_t j) { return i * n - i * (i + 1) / 2 + (j - i - 1); }

}  // namespace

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

}  // namespace starcal::calib
