#include "clutter.hpp"

#include <algorithm>
#include <cmath>

#include "starcal/attitude.hpp"

namespace starcal::clutter {
namespace {

double uniform(FastRng& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Track lengths and charges of the hits, and the step along a track at which its charge is laid
// (a fiftieth of a pixel: a pixel's share is its path length to 2 %).
constexpr double kShortestTrackPx = 1.0, kLongestTrackPx = 20.0;
constexpr double kLeastChargeShare = 0.05, kMostChargeShare = 0.4;
constexpr double kTrackStepPx = 0.02;

}  // namespace

void Charge::add(int x, int y, double electrons) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  const std::size_t index = static_cast<std::size_t>(y) * width + x;
  signal[index] += static_cast<float>(electrons);
  if (!touched[index]) {
    touched[index] = 1;
    touched_list.push_back(index);
  }
}

void addCosmicRays(int count, double full_scale_e, FastRng& rng, Charge& charge) {
  for (int k = 0; k < count; ++k) {
    const double x0 = uniform(rng) * charge.width - 0.5, y0 = uniform(rng) * charge.height - 0.5;
    const double angle = uniform(rng) * kPi;
    const double length = kShortestTrackPx + uniform(rng) * (kLongestTrackPx - kShortestTrackPx);
    const double per_px = full_scale_e * (kLeastChargeShare + uniform(rng) * (kMostChargeShare - kLeastChargeShare));
    const int steps = static_cast<int>(std::ceil(length / kTrackStepPx));
    const double step = length / steps;
    for (int s = 0; s < steps; ++s) {
      const double t = (s + 0.5) * step;
      charge.add(static_cast<int>(std::lround(x0 + t * std::cos(angle))), static_cast<int>(std::lround(y0 + t * std::sin(angle))),
                 per_px * step);
    }
  }
}

StrayLight::StrayLight(double peak_electrons, int width, int height, FastRng& rng) : peak_(peak_electrons) {
  const double direction = uniform(rng) * 2.0 * kPi;
  ux_ = std::cos(direction);
  uy_ = std::sin(direction);
  cx_ = 0.5 * (width - 1);
  cy_ = 0.5 * (height - 1);
  // The frame's extent along the direction: the gradient spans it from 0 to the peak.
  span_ = std::max(1.0, std::abs(ux_) * (width - 1) + std::abs(uy_) * (height - 1));
}

double StrayLight::at(int x, int y) const {
  const double along = ((x - cx_) * ux_ + (y - cy_) * uy_) / span_ + 0.5;
  return peak_ * std::clamp(along, 0.0, 1.0);
}

}  // namespace starcal::clutter
