#include "pair_system.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <utility>

#include "angle_errors.hpp"
#include "normal_sums.hpp"
#include "sandwich.hpp"

namespace starcal::calib {

using frame_passes::kthSmallest;
using frame_passes::kthSmallestKept;
using frame_passes::overChunks;

namespace {

// Every star of a frame measured, their distortion inverted together (several times faster).
template <DistortionModel M>
std::vector<Measured<kSlots<M>>> measuredStars(const CameraModel& camera, const CalibrationFrame& frame) {
  const std::size_t n = frame.stars.size();
  std::vector<Eigen::Vector2d> distorted(n), ideal(n);
  for (std::size_t i = 0; i < n; ++i) distorted[i] = distortedMm(camera, frame.stars[i]);
  idealFromDistorted(camera, distorted.data(), ideal.data(), n);
  std::vector<Measured<kSlots<M>>> measured;
  measured.reserve(n);
  for (std::size_t i = 0; i < n; ++i) measured.push_back(measureAt<M>(camera, ideal[i]));
  return measured;
}

}  // namespace

template <DistortionModel M>
typename PairSystem<M>::Linearised PairSystem<M>::linearise(const Theta& theta, double robust_scale, double expected_median,
                                                             bool keep_values) const {
  const CameraModel camera = withParameters<M>(nominal_, theta);
  const MedianWindow window = MedianWindow::around(expected_median, pairs_);
  const bool keep = keep_values && pairs_ <= keep_values_at_most_;
  Linearised out;
  out.directions.resize(frames_.size());
  auto parts = overChunks<NormalSums<N>>(frames_.size(), [&](FrameRange range) {
    NormalSums<N> sums;
    if (keep) sums.kept.reserve(pairsIn(range));
    for (std::size_t f = range.first; f < range.last; ++f) {
      const auto measured = measuredStars<M>(camera, frames_[f]);
      addFrameNormals(frames_[f], measured, robust_scale, window, keep, sums);
      for (const auto& star : measured) out.directions[f].push_back(star.w);
    }
    return sums;
  });
  Matrix<N> normal = Matrix<N>::Zero();
  Theta rhs = Theta::Zero();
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

template <DistortionModel M>
double PairSystem<M>::medianAbsoluteResidual(const Linearised& step) const {
  if (step.median_abs_residual) return *step.median_abs_residual;
  if (pairs_ == 0) return 0.0;
  if (!step.kept_abs_residuals.empty()) return kthSmallestKept(step.kept_abs_residuals, pairs_ / 2);
  return kthSmallest(frames_.size(), pairs_ / 2, [&](FrameRange range, const auto& take) {
    forEachResidual(frames_, step.directions, range, [&](double r) { take(std::abs(r)); });
  });
}

template <DistortionModel M>
Eigen::MatrixXd PairSystem<M>::freeBlock(const Matrix<N>& lower) const {
  const Matrix<N> symmetric = lower.template selfadjointView<Eigen::Lower>();
  const int n_free = static_cast<int>(free_.size());
  Eigen::MatrixXd block(n_free, n_free);
  for (int a = 0; a < n_free; ++a) {
    for (int b = 0; b < n_free; ++b) block(a, b) = symmetric(free_[a], free_[b]);
  }
  return block;
}

template <DistortionModel M>
template <class Visit>
void PairSystem<M>::forEachFrameAngleErrors(const CameraModel& camera, FrameRange range, const Visit& visit) const {
  std::vector<Eigen::Vector3d> w;
  std::vector<double> errors;
  for (std::size_t f = range.first; f < range.last; ++f) {
    const CalibrationFrame& frame = frames_[f];
    w.clear();
    for (const auto& star : frame.stars) w.push_back(measure<M>(camera, star).w);
    frameAngleErrors(frame, w, errors);
    visit(f, errors);
  }
}

template <DistortionModel M>
double PairSystem<M>::angleErrorRms(const Theta& theta) const {
  const CameraModel camera = withParameters<M>(nominal_, theta);
  std::vector<std::vector<Eigen::Vector3d>> directions(frames_.size());
  overChunks<int>(frames_.size(), [&](FrameRange range) {
    for (std::size_t f = range.first; f < range.last; ++f) {
      for (const auto& star : frames_[f].stars) directions[f].push_back(measure<M>(camera, star).w);
    }
    return 0;
  });
  return angleErrorRms(directions);
}

template <DistortionModel M>
double PairSystem<M>::angleErrorRms(const std::vector<std::vector<Eigen::Vector3d>>& directions) const {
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
template <DistortionModel M>
typename PairSystem<M>::AfterFit PairSystem<M>::afterFit(const Theta& theta, double robust_scale) const {
  const CameraModel camera = withParameters<M>(nominal_, theta);
  const bool keep = pairs_ <= keep_values_at_most_;
  struct Part {
    SandwichSums<N> sandwich;
    AngleErrorSums errors;
  };
  auto parts = overChunks<Part>(frames_.size(), [&](FrameRange range) {
    Part part;
    if (keep) part.errors.kept.reserve(pairsIn(range));
    std::vector<std::vector<double>> per_star;
    std::vector<Eigen::Vector3d> w;
    std::vector<double> errors;
    for (std::size_t f = range.first; f < range.last; ++f) {
      const auto measured = measuredStars<M>(camera, frames_[f]);
      addFrameSandwich(frames_[f], measured, robust_scale, part.sandwich);
      w.clear();
      for (const auto& star : measured) w.push_back(star.w);
      frameAngleErrors(frames_[f], w, errors);
      addFrameAngleErrors(errors, w.size(), keep, part.errors, per_star);
    }
    return part;
  });
  AfterFit out;
  Matrix<N> bread = Matrix<N>::Zero();
  std::unordered_map<StarId, Theta, StarIdHash> catalog_star_scores;  // the same catalog star across frames
  OctaveHistogram octaves;
  std::vector<std::vector<double>> kept;
  for (auto& part : parts) {
    bread += part.sandwich.bread;
    out.dyadic += part.sandwich.pair_dyadic;
    for (const auto& [id, score] : part.sandwich.catalog_star_scores) {
      auto [it, added] = catalog_star_scores.try_emplace(id, Theta::Zero());
      it->second += score;
    }
    octaves.add(part.errors.octaves);
    if (keep) kept.push_back(std::move(part.errors.kept));
  }
  // In catalog order, so that the sum does not depend on how the map is laid out.
  std::vector<std::pair<StarId, const Theta*>> by_star;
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
  const double typical = kMadToSigma * median;
  out.robust_sigma_arcsec = typical;
  const double outlier_threshold = std::max(5.0 * typical, 1.0);
  for (std::size_t c = 0; c < parts.size(); ++c) {
    out.rms_arcsec += parts[c].errors.sum_of_squares;
    std::size_t f = c * frame_passes::kFramesPerChunk, offset = 0;
    if (keep) {
      for (; f < std::min(frames_.size(), (c + 1) * frame_passes::kFramesPerChunk); ++f) {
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

template class PairSystem<DistortionModel::kRadial>;
template class PairSystem<DistortionModel::kBrownConrady>;
template class PairSystem<DistortionModel::kFisheye>;

}  // namespace starcal::calib
