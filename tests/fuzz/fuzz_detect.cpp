#include <cmath>
#include <cstring>

#include "fuzz_common.hpp"
#include "starcal/detect.hpp"

// Any small frame through detection, as counts and as float: both paths must give the same
// spots, each finite and on the frame. The first four bytes choose the size, the method and
// the options; the rest are the pixels (little-endian 16-bit), repeated to fill the frame.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 6) return 0;
  const int width = 1 + data[0] % 80, height = 1 + data[1] % 80;
  starcal::DetectOptions options;
  options.method = static_cast<starcal::CentroidMethod>(data[2] % 3);
  options.psf_sigma_px = 0.5 + (data[3] & 7) * 0.25;
  options.tile_px = 8 << (data[3] >> 6);
  options.saturation_adu = (data[3] & 8) ? 4095.0 : 0.0;
  options.gain_e_per_adu = (data[3] & 16) ? 5.0 : 0.0;
  const std::uint8_t* bytes = data + 4;
  const std::size_t samples = (size - 4) / 2;
  starcal::Image16 counts{width, height, {}};
  for (int i = 0; i < width * height; ++i) {
    std::uint16_t v;
    std::memcpy(&v, bytes + 2 * (i % samples), 2);
    counts.pixels.push_back(v);
  }
  const starcal::Image floats{width, height, std::vector<float>(counts.pixels.begin(), counts.pixels.end())};
  const starcal::SpotList a = starcal::detectSpots(counts, options);
  const starcal::SpotList b = starcal::detectSpots(floats, options);
  ASSERT_OR_TRAP(a.spots.size() == b.spots.size());
  for (std::size_t k = 0; k < a.spots.size(); ++k) {
    const starcal::Spot& s = a.spots[k];
    ASSERT_OR_TRAP(s.x_px == b.spots[k].x_px && s.y_px == b.spots[k].y_px);
    ASSERT_OR_TRAP(std::isfinite(s.x_px) && std::isfinite(s.y_px) && std::isfinite(s.flux));
    ASSERT_OR_TRAP(s.x_px >= -0.5 && s.x_px <= width - 0.5 && s.y_px >= -0.5 && s.y_px <= height - 0.5);
  }
  return 0;
}
