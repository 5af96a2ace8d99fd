#pragma once
// Calibration frames made without rendering: star directions imaged through a known camera.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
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

// Each slot of pairResidual's analytic gradient against central differences of the residual,
// in `camera`'s model; `step(k)` the difference step of slot k.
template <class Step>
void expectGradientMatchesFiniteDifferences(const CameraModel& camera, const CalibrationStar& a, const CalibrationStar& b, Step step) {
  const PairResidual analytic = pairResidual(camera, a, b);
  const auto layout = parametersOfModel(camera.distortion_model);
  ASSERT_EQ(analytic.gradient.size(), static_cast<Eigen::Index>(layout.size()));
  for (std::size_t k = 0; k < layout.size(); ++k) {
    const double h = step(k);
    CameraModel plus = camera, minus = camera;
    setParameter(plus, layout[k], parameterValue(camera, layout[k]) + h);
    setParameter(minus, layout[k], parameterValue(camera, layout[k]) - h);
    const double numeric = (pairResidual(plus, a, b).residual - pairResidual(minus, a, b).residual) / (2 * h);
    EXPECT_NEAR(analytic.gradient[static_cast<Eigen::Index>(k)], numeric, 1e-6 * std::max(1.0, std::abs(numeric)))
        << parameterName(layout[k]) << " parity " << camera.parity;
  }
}

}  // namespace starcal::testing_support
