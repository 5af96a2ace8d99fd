#include <cmath>
#include <string>

#include "starcal/error.hpp"
#include "starcal/render.hpp"

namespace starcal {
namespace {

constexpr double kShortestExposureS = 1e-4, kLongestExposureS = 1000.0;

std::string seconds(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g ms", 1000.0 * value);
  return text;
}

}  // namespace

void Motion::validate(const Sensor& sensor) const {
  if (rate_deg_per_s) {
    for (int axis = 0; axis < 3; ++axis) {
      const double w = (*rate_deg_per_s)[axis];
      if (!std::isfinite(w) || std::abs(w) > kFastestRenderedRateDegPerS) {
        throw UsageError("--rate-deg-s: each of WX,WY,WZ must lie within +-90 deg/s");
      }
    }
  }
  if (exposure_s && !(*exposure_s >= kShortestExposureS && *exposure_s <= kLongestExposureS)) {
    throw UsageError("--exposure-ms: must lie in [0.1, 1e6] ms");
  }
  const double exposure = exposure_s.value_or(sensor.photometry.exposure_s);
  if (interval_s && !(*interval_s >= exposure && *interval_s <= kLongestExposureS * 100.0)) {
    throw UsageError("--interval-ms: " + seconds(*interval_s) + " is shorter than the exposure (" + seconds(exposure) +
                     "): a frame is read out before the next begins");
  }
}

void RenderedConditions::validate(const Sensor& sensor) const {
  motion.validate(sensor);
  if (clutter.hot_pixels && !(*clutter.hot_pixels >= 0 && *clutter.hot_pixels <= kMostHotPixels)) {
    throw UsageError("--hot-pixels: must lie in [0, " + std::to_string(kMostHotPixels) + "]");
  }
  if (!(clutter.cosmic_rays >= 0 && clutter.cosmic_rays <= kMostCosmicRays)) {
    throw UsageError("--cosmic-rays: must lie in [0, " + std::to_string(kMostCosmicRays) + "]");
  }
  if (!(clutter.stray_light_fraction >= 0.0 && clutter.stray_light_fraction <= kMostStrayLightFraction)) {
    throw UsageError("--stray-light: a fraction of full scale, in [0, 0.9]");
  }
}

RenderOptions RenderedConditions::optionsOfFrame(RenderOptions options, int index) const {
  options.clutter = clutter;
  if (motion.interval_s) options.sequence_time_s = index * *motion.interval_s;
  return options;
}

Sensor sensorInMotion(const Sensor& sensor, const Motion& motion) {
  Sensor moving = sensor;
  if (motion.rate_deg_per_s) moving.angular_rate_deg_per_s = *motion.rate_deg_per_s;
  if (motion.exposure_s) moving.photometry.exposure_s = *motion.exposure_s;
  return moving;
}

std::vector<Attitude> sequenceAttitudes(const Attitude& first, const Eigen::Vector3d& rate_deg_per_s, double interval_s,
                                        int count) {
  std::vector<Attitude> attitudes;
  attitudes.reserve(static_cast<std::size_t>(std::max(0, count)));
  for (int k = 0; k < count; ++k) attitudes.push_back(attitudeTurned(first, rate_deg_per_s, k * interval_s));
  return attitudes;
}

}  // namespace starcal
