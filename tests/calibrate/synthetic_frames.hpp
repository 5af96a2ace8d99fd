#pragma once
// Calibration frames made without rendering: star directions imaged through a known camera.
#include <Eigen/Core>
#include <random>
#include <string>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/calibrate.hpp"

namespace starcal::testing_support {

// Frames of stars imaged exactly through `truth` (optionally with centroid noise in px).
inline std::vector<CalibrationFrame> syntheticFrames(const CameraModel& truth, int frames, int stars_per_frame,
                                              double noise_px, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pixel(5.0, 1018.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  std::vector<CalibrationFrame> out;
  for (int f = 0; f < frames; ++f) {
    const Eigen::Matrix3d inertial_from_camera = cameraFromInertial(randomAttitude(rng)).transpose();
    CalibrationFrame frame{"synthetic" + std::to_string(f), {}};
    for (int s = 0; s < stars_per_frame; ++s) {
      const Eigen::Vector2d px(pixel(rng), pixel(rng));
      const Eigen::Vector3d reference = inertial_from_camera * bearingFromPixel(truth, px);
      frame.stars.push_back({hrStar(s + 1), px.x() + (noise_px > 0 ? noise(rng) : 0.0), px.y() + (noise_px > 0 ? noise(rng) : 0.0),
                             reference});
    }
    out.push_back(frame);
  }
  return out;
}

}  // namespace starcal::testing_support
