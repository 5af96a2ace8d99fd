#pragma once
// The stars a calibration works with: the paper's incidence-angle selection (eq. 15).
#include <vector>

#include "starcal/calibrate.hpp"

namespace starcal::calib {

// The stars a selection keeps (incidence angle measured with the nominal camera, as the paper
// does); frames left with fewer than two stars are dropped.
std::vector<CalibrationFrame> selectStars(const std::vector<CalibrationFrame>& input_frames, const CameraModel& nominal,
                                          const CalibrationOptions& options, double beta);

}  // namespace starcal::calib
