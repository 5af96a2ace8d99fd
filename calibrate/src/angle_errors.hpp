#pragma once
// The after-fit angle errors of the pairs (arcsec): computed a frame at a time, summed for the
// RMS and the robust sigma, and the outlier stars whose pairs disagree with the fit.
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "frame_passes.hpp"
#include "starcal/calibrate.hpp"

namespace starcal::calib {

using frame_passes::OctaveHistogram;

// Every pair's angle error (arcsec) of one frame, in pair order, from its star directions: row
// by row over coordinate arrays, so that the compiler vectorises the pairs, with the few pairs
// whose difference is too large for the series redone with atan2.
void frameAngleErrors(const CalibrationFrame& frame, const std::vector<Eigen::Vector3d>& w, std::vector<double>& errors);

// The after-fit diagnostics of one chunk of frames: the sum of squared angle errors, their
// octave histogram, and either the |errors| themselves (when few enough to keep) or the median
// |error| of each star's pairs in its frame.
struct AngleErrorSums {
  double sum_of_squares = 0.0;
  OctaveHistogram octaves;
  std::vector<double> kept;
  std::vector<std::vector<double>> star_medians;  // per frame of the chunk, when not kept
};

// One frame's angle errors (pair order, n stars) added to `sums`: kept, or each star's median.
// per_star is scratch, reused from frame to frame.
void addFrameAngleErrors(const std::vector<double>& errors, std::size_t n, bool keep, AngleErrorSums& sums,
                         std::vector<std::vector<double>>& per_star);

// The stars of one frame whose median |angle error| over their pairs exceeds `threshold`, with
// that median, from the frame's |errors| in pair order. A star's median exceeds the threshold
// exactly when no more values than the median's index are at or below it, so medians are
// selected only for the few stars that do.
void addFrameOutliers(const CalibrationFrame& frame, const double* sizes, double threshold,
                      std::vector<CalibrationResult::Outlier>& outliers);

}  // namespace starcal::calib
