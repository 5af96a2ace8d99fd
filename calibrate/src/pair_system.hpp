#pragma once
// Every pass the fit makes over all pairs, shared between threads by chunks of frames: the
// Huber-weighted linearisation, exact medians of the residuals, and what is known after the fit.
#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <utility>
#include <vector>

#include "pair_model.hpp"
#include "frame_passes.hpp"
#include "starcal/calibrate.hpp"

namespace starcal::calib {

using frame_passes::FrameRange;

// The pair equations of one calibration: every in-frame pair of the selected stars, in the
// layout of camera model M.
template <DistortionModel M>
class PairSystem {
 public:
  static constexpr int N = kSlots<M>;
  using Theta = Vector<N>;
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
  Linearised linearise(const Theta& theta, double robust_scale, double expected_median = 0.0, bool keep_values = false) const;
  // The median |residual| of the pairs where `step` was linearised (exact).
  double medianAbsoluteResidual(const Linearised& step) const;
  // RMS of the pairs' angle errors (arcsec) at theta.
  double angleErrorRms(const Theta& theta) const;
  // The same from the star directions of a linearisation (at its parameters).
  double angleErrorRms(const std::vector<std::vector<Eigen::Vector3d>>& directions) const;
  // What is known once the fit is at theta, from one measurement of every star: the covariance's
  // sandwich (at the final robust scale), the RMS angle error, and the stars whose pairs
  // disagree with the fit far more than the rest.
  struct AfterFit {
    Eigen::MatrixXd bread;  // sum of psi'(r) g g^T of the free parameters
    Matrix<N> dyadic = Matrix<N>::Zero();
    double rms_arcsec = 0.0;
    double robust_sigma_arcsec = 0.0;  // kMadToSigma x the median |angle error|
    std::vector<CalibrationResult::Outlier> outliers;
  };
  AfterFit afterFit(const Theta& theta, double robust_scale) const;

 private:
  Eigen::MatrixXd freeBlock(const Matrix<N>& lower) const;  // the free parameters' rows and columns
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

}  // namespace starcal::calib
