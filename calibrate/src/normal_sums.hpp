#pragma once
// The Gauss-Newton normal equations of a frame's pairs, summed per star (work in n stars, not in
// n(n-1)/2 pairs), and the plain per-pair residuals from which exact medians are selected.
#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "pair_model.hpp"
#include "frame_passes.hpp"
#include "starcal/calibrate.hpp"

namespace starcal::calib {

using frame_passes::FrameRange;
using frame_passes::MedianWindow;

// The normal equations of the pairs of some frames, J^T W J and J^T W r, and where their median
// |residual| is (when it is where it was expected).
template <int N>
struct NormalSums {
  Matrix<N> normal = Matrix<N>::Zero();
  Vector<N> rhs = Vector<N>::Zero();
  std::vector<double> in_window;  // the |residuals| inside the window where the median is expected
  std::size_t below_window = 0;
  std::vector<double> kept;  // every |residual|, when the pairs are few enough to keep
};

// One frame's pairs added to `sums`, Huber-weighted at robust_scale, with their |residuals| in
// and below `window` (and all of them with keep_values); m holds its stars measured.
template <int N>
void addFrameNormals(const CalibrationFrame& frame, const std::vector<Measured<N>>& m, double robust_scale, const MedianWindow& window,
                     bool keep_values, NormalSums<N>& sums);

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

}  // namespace starcal::calib
