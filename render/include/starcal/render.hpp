#pragma once
// The frame renderer: catalog stars through the true camera onto a noisy detector.
#include <cstdint>
#include <optional>
#include <vector>

#include "starcal/attitude.hpp"
#include "starcal/catalog.hpp"
#include "starcal/image_io.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

struct RenderOptions {
  double faintest_mag = 99.0;  // render every catalog star down to this magnitude
  bool noise = true;           // shot, read and quantisation noise (off: expected values, rounded)
  bool hot_pixels = true;
  bool motion_smear = true;    // uses the sensor's angular rate
  // A time and place: the observed sky is rendered (sky.hpp), without the stars below the
  // horizon, and the truth keeps each star's catalog place too. Unset: the catalog places.
  std::optional<Observation> sky;
  Clutter clutter;  // hot pixels, radiation hits, stray light (types.hpp)
  // A frame of a sequence: when it was taken after the first frame (the truth's motion.time_s).
  std::optional<double> sequence_time_s;
};

// A camera turning at a constant rate about its own axes, its frames `interval_s` apart: the
// sequences `render`, `run` and `eval-identify` make (--rate-deg-s, --exposure-ms, --interval-ms).
struct Motion {
  std::optional<Eigen::Vector3d> rate_deg_per_s;  // unset: the sensor's angular_rate_deg_per_s
  std::optional<double> exposure_s;               // unset: the sensor's
  std::optional<double> interval_s;               // set: the frames are one sequence
  bool given() const { return rate_deg_per_s || exposure_s || interval_s; }
  bool sequence() const { return interval_s.has_value(); }
  // UsageError naming the option: a rate beyond 90 deg/s, an exposure outside 0.1 ms .. 1000 s,
  // an interval shorter than the exposure.
  void validate(const Sensor& sensor) const;
};
// How rendered frames are taken beyond what the sensor file says: the camera's motion and the
// detector's clutter, as `render`, `run` and the evaluations take them.
struct RenderedConditions {
  Motion motion;
  Clutter clutter;
  bool given() const { return motion.given() || clutter.given(); }
  // Motion::validate, and the clutter within kMostHotPixels, kMostCosmicRays and
  // kMostStrayLightFraction (UsageError naming the option).
  void validate(const Sensor& sensor) const;
  // The options of frame `index` of a batch: the clutter, and its time in the sequence.
  RenderOptions optionsOfFrame(RenderOptions options, int index) const;
};

// The fastest turn a rendered camera may make (deg/s about any axis).
inline constexpr double kFastestRenderedRateDegPerS = 90.0;
// The sensor with the motion's rate and exposure.
Sensor sensorInMotion(const Sensor& sensor, const Motion& motion);
// Frame k of a sequence from `first`: k * interval_s later at the rate (attitudeTurned).
std::vector<Attitude> sequenceAttitudes(const Attitude& first, const Eigen::Vector3d& rate_deg_per_s, double interval_s,
                                        int count);

struct RenderedFrame {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> adu;  // row-major, LSB-aligned ADC counts
  FrameTruth truth;
};

// `catalog` at the frame's epoch (StarCatalog::atEpoch): its unit vectors are where stars are.
RenderedFrame renderFrame(const Sensor& sensor, const StarCatalog& catalog, const Attitude& attitude,
                          std::uint64_t seed, const RenderOptions& options = {});

// Frame i of a batch started with `base_seed` (independent noise per frame).
std::uint64_t frameSeed(std::uint64_t base_seed, int frame_index);
// The sensor's fixed-pattern hot pixels (linear indices), the same for every frame.
// `count` of them when given (Clutter::hot_pixels), else the detector's hot_pixel_fraction.
std::vector<std::size_t> hotPixelIndices(const Detector& detector, int width, int height,
                                         std::optional<int> count = std::nullopt);
Image imageFromFrame(const RenderedFrame& frame);
// The frame's counts as they are, for the 16-bit detection path.
Image16 countsFromFrame(const RenderedFrame& frame);

// Fraction of a pixel-integrated Gaussian PSF (sigma in px) centred at `centre` falling in the
// pixel whose centre is `pixel` (1-D; the 2-D PSF is separable).
double pixelFraction1d(double pixel, double centre, double sigma);

}  // namespace starcal
