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
};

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
std::vector<std::size_t> hotPixelIndices(const Detector& detector, int width, int height);
Image imageFromFrame(const RenderedFrame& frame);
// The frame's counts as they are, for the 16-bit detection path.
Image16 countsFromFrame(const RenderedFrame& frame);

// Fraction of a pixel-integrated Gaussian PSF (sigma in px) centred at `centre` falling in the
// pixel whose centre is `pixel` (1-D; the 2-D PSF is separable).
double pixelFraction1d(double pixel, double centre, double sigma);

}  // namespace starcal
