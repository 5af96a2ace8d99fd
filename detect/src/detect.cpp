#include <cstdlib>
#include <cstdio>
#include <memory>
#include <optional>
#include <algorithm>
#include <cmath>
#ifdef __SSE2__
#include <emmintrin.h>
#include <xmmintrin.h>
#endif

#include "candidates.hpp"
#include "centroid.hpp"
#include "regions.hpp"
#include "starcal/detect.hpp"
#include "streaks.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

using regions::Candidate;
using regions::Region;
using regions::TileLookup;
using regions::VisitedPixels;
using regions::growRegion;
using regions::isSpike;
using regions::separateMaxima;
using regions::spikesIn;
using regions::edgesTouched;
using regions::isBright;
using regions::kFreeStreakSigma;
using regions::rejectSharpTracks;
using regions::shapeOfRegion;
using regions::streakOfFrame;


// Per-pixel detection limits for one row of tiles, in the pixel type: a pixel is a candidate
// when its value exceeds its limit. For counts, v > t exactly when v > floor(t), so the compare
// is on integers. A threshold can come out a hair below zero (float rounding over an all-zero
// tile); it becomes 0, so only zero-valued pixels, which are never above their background,
// are treated apart from the float path, and region peaks do not depend on the seed.
std::uint16_t limitFor(float threshold, std::uint16_t) {
  if (!(threshold < 65535.0f)) return 65535;
  return static_cast<std::uint16_t>(std::max(threshold, 0.0f));
}
float limitFor(float threshold, float) { return threshold; }

template <class Pixel>
void fillRowLimits(const float* tile_thresholds, int tile_px, std::vector<Pixel>& limits) {
  const std::size_t width = limits.size();
  for (std::size_t tile_x = 0, t = 0; tile_x < width; tile_x += tile_px, ++t) {
    std::fill(limits.begin() + tile_x, limits.begin() + std::min(width, tile_x + tile_px),
              limitFor(tile_thresholds[t], Pixel{}));
  }
}

// The scan asks for memory 4 KB ahead of where it reads: on this kind of machine the hardware
// prefetcher alone left the scan waiting on loads at under half the memory bandwidth.
constexpr std::size_t kPrefetchBytes = 4096;

template <class Pixel>
void prefetchAhead(const Pixel* at, const Pixel* last) {
#ifdef __SSE2__
  const Pixel* target = at + kPrefetchBytes / sizeof(Pixel);
  _mm_prefetch(reinterpret_cast<const char*>(target < last ? target : last), _MM_HINT_T0);
#else
  (void)at;
  (void)last;
#endif
}

// First index in [x, end) whose value exceeds its limit, or end. The limits are per pixel so a
// whole row is one loop, and each step tests a 64-byte cache line with one branch. SSE2 (the
// x86-64 baseline), because GCC does not vectorise an early-exit loop by itself. `last` is the
// frame's last pixel, the limit for prefetching.
int firstAbove(const float* row, const float* limits, int x, int end, const float* last) {
#ifdef __SSE2__
  while (x + 16 <= end) {
    prefetchAhead(row + x, last);
    __m128 above = _mm_setzero_ps();
    for (int k = 0; k < 16; k += 4) {
      above = _mm_or_ps(above, _mm_cmpgt_ps(_mm_loadu_ps(row + x + k), _mm_loadu_ps(limits + x + k)));
    }
    if (_mm_movemask_ps(above) != 0) break;
    x += 16;
  }
#else
  (void)last;
#endif
  while (x < end && !(row[x] > limits[x])) ++x;
  return x;
}

// The same for counts, 32 pixels per step. SSE2 has no unsigned 16-bit compare, but
// v - limit saturates to zero exactly when v <= limit.
int firstAbove(const std::uint16_t* row, const std::uint16_t* limits, int x, int end, const std::uint16_t* last) {
#ifdef __SSE2__
  auto load = [](const std::uint16_t* p) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)); };
  const __m128i zero = _mm_setzero_si128();
  while (x + 32 <= end) {
    prefetchAhead(row + x, last);
    __m128i excess = zero;
    for (int k = 0; k < 32; k += 8) excess = _mm_or_si128(excess, _mm_subs_epu16(load(row + x + k), load(limits + x + k)));
    if (_mm_movemask_epi8(_mm_cmpeq_epi16(excess, zero)) != 0xFFFF) break;
    x += 32;
  }
#else
  (void)last;
#endif
  while (x < end && !(row[x] > limits[x])) ++x;
  return x;
}

template <class Pixel>
detail::Window windowAround(const PixelImage<Pixel>& image, int x, int y, int radius) {
  detail::Window w;
  w.x0 = std::max(0, x - radius);
  w.y0 = std::max(0, y - radius);
  w.width = std::min(image.width, x + radius + 1) - w.x0;
  w.height = std::min(image.height, y + radius + 1) - w.y0;
  return w;
}

detail::CentroidResult measure(CentroidMethod method, const detail::CentroidInput& input) {
  switch (method) {
    case CentroidMethod::kCentreOfGravity: return detail::centreOfGravity(input);
    case CentroidMethod::kWeightedCog: return detail::weightedCentreOfGravity(input);
    case CentroidMethod::kGaussianFit: return detail::gaussianFit(input);
  }
  return {};
}

}  // namespace

std::string toString(CentroidMethod method) {
  switch (method) {
    case CentroidMethod::kCentreOfGravity: return "cog";
    case CentroidMethod::kWeightedCog: return "iwcog";
    case CentroidMethod::kGaussianFit: return "gauss";
  }
  return "?";
}

CentroidMethod centroidMethodFromString(const std::string& name) {
  if (name == "cog") return CentroidMethod::kCentreOfGravity;
  if (name == "iwcog") return CentroidMethod::kWeightedCog;
  if (name == "gauss") return CentroidMethod::kGaussianFit;
  throw InputError("unknown centroid method '" + name + "' (use cog, iwcog or gauss)");
}

DetectOptions detectOptionsFor(const Sensor& sensor, CentroidMethod method) {
  DetectOptions options;
  options.method = method;
  options.gain_e_per_adu = sensor.detector.gain_e_per_adu;
  options.psf_sigma_px = sensor.detector.psf_sigma_px;
  const double adc_max = std::ldexp(1.0, sensor.detector.adc_bits) - 1.0;
  const double full_well_adu = sensor.detector.bias_adu + sensor.detector.full_well_e / sensor.detector.gain_e_per_adu;
  options.saturation_adu = std::min(adc_max, std::floor(full_well_adu));
  options.camera_turns = sensor.angular_rate_deg_per_s.norm() > 0.0;
  return options;
}

namespace {

struct Thresholds {
  std::vector<float> detect, grow;  // ADU, per background tile
};

Thresholds thresholdsFor(const BackgroundModel& background, const DetectOptions& options) {
  Thresholds t;
  t.detect.resize(background.level.size());
  t.grow.resize(background.level.size());
  for (std::size_t k = 0; k < background.level.size(); ++k) {
    t.detect[k] = background.level[k] + static_cast<float>(options.threshold_sigma) * background.noise[k];
    t.grow[k] = background.level[k] + static_cast<float>(options.grow_sigma) * background.noise[k];
  }
  return t;
}

float median(std::vector<float> values) {
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// The centroid estimators' view of one window: its raw values copied out as float, the
// background under it, and the spikes in it to be ignored.
template <class Pixel>
detail::CentroidInput windowInput(const PixelImage<Pixel>& image, const detail::Window& w, double level, double noise,
                                  const DetectOptions& options, std::vector<float>& buffer) {
  buffer.resize(static_cast<std::size_t>(w.width) * w.height);
  for (int y = 0; y < w.height; ++y) {
    for (int x = 0; x < w.width; ++x) buffer[y * w.width + x] = static_cast<float>(image.at(w.x0 + x, w.y0 + y));
  }
  detail::CentroidInput input;
  input.window = w;
  input.pixels = buffer.data();
  input.image_width = image.width;
  input.image_height = image.height;
  input.background = level;
  input.noise = noise;
  input.saturation_adu = options.saturation_adu;
  input.gain_e_per_adu = options.gain_e_per_adu;
  input.psf_sigma_px = options.psf_sigma_px;
  input.excluded = spikesIn(image, w.x0, w.y0, w.width, w.height, level, options.threshold_sigma * noise,
                            options.min_neighbour_ratio);
  return input;
}

// Each maximum in its own window; with more than one, three passes in which each is refitted
// with its neighbours' fitted light taken out of its window.
template <class Pixel>
std::vector<detail::CentroidResult> measureEachWithNeighboursRemoved(const PixelImage<Pixel>& image,
                                                                     const std::vector<int>& maxima, int radius,
                                                                     double level, double noise,
                                                                     const DetectOptions& options) {
  std::vector<detail::CentroidInput> inputs(maxima.size());
  std::vector<std::vector<float>> windows(maxima.size());
  for (std::size_t k = 0; k < maxima.size(); ++k) {
    const detail::Window w = windowAround(image, maxima[k] % image.width, maxima[k] / image.width, radius);
    inputs[k] = windowInput(image, w, level, noise, options, windows[k]);
  }
  const int passes = maxima.size() > 1 ? 3 : 1;
  std::vector<detail::CentroidResult> results(maxima.size());
  for (int pass = 0; pass < passes; ++pass) {
    std::vector<detail::CentroidResult> updated(maxima.size());
    for (std::size_t k = 0; k < maxima.size(); ++k) {
      detail::CentroidInput input = inputs[k];
      if (pass > 0) {
        for (std::size_t other = 0; other < maxima.size(); ++other) {
          if (other != k && results[other].ok) {
            input.neighbours.push_back({results[other].x, results[other].y, results[other].flux, results[other].sigma});
          }
        }
        if (results[k].ok) {
          input.start_x = results[k].x;
          input.start_y = results[k].y;
        }
      }
      updated[k] = measure(options.method, input);
    }
    results = updated;
  }
  return results;
}

// Blended maxima by the Gaussian fit: one model for all of them over a window covering them
// all. When the data do not hold them apart, the faintest is dropped and the rest refitted.
// Empty when the window would be too large for the estimators.
template <class Pixel>
std::vector<detail::CentroidResult> fitBlendTogether(const PixelImage<Pixel>& image, std::vector<int> maxima,
                                                     int radius, double level, double noise,
                                                     const DetectOptions& options) {
  int x_min = image.width, y_min = image.height, x_max = 0, y_max = 0;
  for (int index : maxima) {
    x_min = std::min(x_min, index % image.width);
    x_max = std::max(x_max, index % image.width);
    y_min = std::min(y_min, index / image.width);
    y_max = std::max(y_max, index / image.width);
  }
  detail::Window w;
  w.x0 = std::max(0, x_min - radius);
  w.y0 = std::max(0, y_min - radius);
  w.width = std::min(image.width, x_max + radius + 1) - w.x0;
  w.height = std::min(image.height, y_max + radius + 1) - w.y0;
  if (w.width > detail::kMaxWindowPx || w.height > detail::kMaxWindowPx) return {};
  std::vector<float> buffer;
  const detail::CentroidInput input = windowInput(image, w, level, noise, options, buffer);
  // A star's flux from its peak pixel: the peak holds the central pixel's share of the PSF.
  const double central_fraction = std::pow(std::erf(0.5 / (std::sqrt(2.0) * options.psf_sigma_px)), 2);
  while (maxima.size() > 1) {  // brightest first, so the faintest is the last
    std::vector<detail::StarGuess> guesses;
    for (int index : maxima) {
      const double peak = std::max(static_cast<double>(image.pixels[index]) - level, noise);
      guesses.push_back({double(index % image.width), double(index / image.width), peak / central_fraction});
    }
    std::vector<detail::CentroidResult> results = detail::gaussianFitTogether(input, guesses);
    if (!results.empty()) return results;
    maxima.pop_back();
  }
  return {detail::gaussianFit(input)};
}

// A spot at (x, y) of `flux`, its peak the pixel there over the background.
template <class Pixel>
Spot spotAt(const PixelImage<Pixel>& image, double x, double y, double flux, double level) {
  Spot spot;
  spot.x_px = x;
  spot.y_px = y;
  spot.flux = flux;
  const int px = std::clamp(static_cast<int>(std::lround(x)), 0, image.width - 1);
  const int py = std::clamp(static_cast<int>(std::lround(y)), 0, image.height - 1);
  spot.peak = static_cast<double>(image.at(px, py)) - level;
  return spot;
}

// Centroids the separate maxima of one region. With the Gaussian fit, blended maxima are
// fitted together; the other estimators measure each in its own window with its neighbours'
// light (from an earlier pass) taken out, three passes, so a faint star beside a bright one is
// not pulled onto it.
template <class Pixel>
void measureRegion(const PixelImage<Pixel>& image, const Region& region, const std::vector<int>& maxima,
                   double level, double noise, bool cluttered, const DetectOptions& options, SpotList& list) {
  const int radius = std::max(2, static_cast<int>(std::ceil(3.0 * options.psf_sigma_px)));
  // Saturated and large spots get a window that covers their whole extent.
  const int extent = static_cast<int>(std::ceil(std::sqrt(region.pixels.size() / kPi))) + 1;
  const int spot_radius = region.saturated ? std::min(15, std::max(radius, extent)) : radius;
  std::vector<detail::CentroidResult> results;
  if (maxima.size() > 1 && options.method == CentroidMethod::kGaussianFit) {
    results = fitBlendTogether(image, maxima, radius, level, noise, options);
  }
  if (results.empty()) results = measureEachWithNeighboursRemoved(image, maxima, spot_radius, level, noise, options);
  const double aperture_px = 4.0 * kPi * options.psf_sigma_px * options.psf_sigma_px;
  for (const detail::CentroidResult& c : results) {
    if (!c.ok) continue;
    Spot spot = spotAt(image, c.x, c.y, c.flux, level);
    spot.npix = static_cast<int>(region.pixels.size());
    spot.saturated = region.saturated;
    spot.blended = maxima.size() > 1;
    spot.cluttered = cluttered;
    const double shot = options.gain_e_per_adu > 0 ? c.flux / options.gain_e_per_adu : 0.0;
    spot.snr = c.flux / std::sqrt(shot + aperture_px * noise * noise);
    list.spots.push_back(spot);
  }
}

// Noise that comes in single-pixel spikes (a high-gain CMOS at short exposure): more than
// kLoneSpikeShare of the pixels stand 5 sigma above the background with no 4-neighbour 3 sigma
// up. Gaussian noise puts 3e-7 of them there, and a star's pixels are never alone (its PSF is
// wider than a pixel); on real frames such spikes are 0.34-0.41 % of the pixels of the cameras
// whose noise is like this, at most 0.08 % of the others' (23 frames of 6 cameras). Thresholds on
// single pixels then find thousands of "spots" of noise and few of the stars.
constexpr double kLoneSpikeShare = 0.002;

template <class Pixel>
bool hasSpikyNoise(const PixelImage<Pixel>& image, const BackgroundModel& background) {
  const TileLookup tiles(image.width, image.height, background.tile_px, background.tiles_x);
  std::size_t lone = 0, counted = 0;
  for (int y = 1; y + 1 < image.height; y += 2) {
    for (int x = 1; x + 1 < image.width; x += 2) {
      const int tile = tiles.at(x, y);
      const float level = background.level[tile], noise = background.noise[tile];
      ++counted;
      if (!(image.at(x, y) > level + 5.0f * noise)) continue;
      const float neighbour_limit = level + 3.0f * noise;
      lone += image.at(x - 1, y) <= neighbour_limit && image.at(x + 1, y) <= neighbour_limit &&
              image.at(x, y - 1) <= neighbour_limit && image.at(x, y + 1) <= neighbour_limit;
    }
  }
  return static_cast<double>(lone) > kLoneSpikeShare * static_cast<double>(counted);
}

// The image smoothed by a Gaussian of the PSF's width (a matched filter): spikes one pixel wide
// are spread to a sixth of their height, a star keeps most of its peak.
template <class Pixel>
Image smoothedByPsf(const PixelImage<Pixel>& image, double psf_sigma_px) {
  const double sigma = std::max(0.5, psf_sigma_px);
  const int radius = static_cast<int>(std::ceil(2.0 * sigma));
  std::vector<float> kernel(2 * radius + 1);
  double sum = 0.0;
  for (int k = -radius; k <= radius; ++k) sum += kernel[k + radius] = static_cast<float>(std::exp(-0.5 * k * k / (sigma * sigma)));
  for (float& w : kernel) w = static_cast<float>(w / sum);
  const int w = image.width, h = image.height;
  std::vector<float> rows(image.pixels.size());
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double v = 0.0;
      for (int k = -radius; k <= radius; ++k) v += kernel[k + radius] * static_cast<float>(image.at(std::clamp(x + k, 0, w - 1), y));
      rows[static_cast<std::size_t>(y) * w + x] = static_cast<float>(v);
    }
  }
  Image out{w, h, std::vector<float>(image.pixels.size())};
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double v = 0.0;
      for (int k = -radius; k <= radius; ++k) v += kernel[k + radius] * rows[static_cast<std::size_t>(std::clamp(y + k, 0, h - 1)) * w + x];
      out.pixels[static_cast<std::size_t>(y) * w + x] = static_cast<float>(v);
    }
  }
  return out;
}

// One region of a frame of streaks as one streak (false: two streaks run together, or the fit
// failed; the region is then measured as round spots).
template <class Pixel>
bool measureStreak(const PixelImage<Pixel>& image, const Candidate& c, const detail::Streak& streak,
                   const DetectOptions& options, SpotList& list) {
  const double sigma = options.psf_sigma_px;
  const double expected_major = std::sqrt(sigma * sigma + (1.0 + streak.length_px * streak.length_px) / 12.0);
  if (c.shape.measured && c.shape.major_px > 1.6 * expected_major) return false;
  const double x = c.shape.measured ? c.shape.x : c.region.peak_index % image.width;
  const double y = c.shape.measured ? c.shape.y : c.region.peak_index / image.width;
  const int half_x = std::min(15, static_cast<int>(std::ceil(std::abs(std::cos(streak.angle_rad)) * 0.75 * streak.length_px + 3.0 * sigma)));
  const int half_y = std::min(15, static_cast<int>(std::ceil(std::abs(std::sin(streak.angle_rad)) * 0.75 * streak.length_px + 3.0 * sigma)));
  detail::Window w;
  w.x0 = std::max(0, static_cast<int>(std::lround(x)) - half_x);
  w.y0 = std::max(0, static_cast<int>(std::lround(y)) - half_y);
  w.width = std::min(image.width, static_cast<int>(std::lround(x)) + half_x + 1) - w.x0;
  w.height = std::min(image.height, static_cast<int>(std::lround(y)) + half_y + 1) - w.y0;
  std::vector<float> buffer;
  auto data = std::make_unique<detail::WindowData>();
  if (!detail::prepare(windowInput(image, w, c.level, c.noise, options, buffer), *data)) return false;
  const detail::StreakFit fit = detail::fitStreak(*data, sigma, x, y, streak, isBright(c, kFreeStreakSigma));
  if (!fit.ok) return false;
  Spot spot = spotAt(image, fit.x, fit.y, fit.flux, c.level);
  spot.npix = static_cast<int>(c.region.pixels.size());
  spot.cluttered = c.cluttered;
  spot.length_px = std::max(fit.length_px, 1e-3);
  spot.angle_deg = fit.angle_rad * 180.0 / kPi;
  spot.elongation = std::sqrt(sigma * sigma + fit.length_px * fit.length_px / 12.0) / sigma;
  // The aperture a streak's light is summed over: the PSF's, drawn out along the segment.
  const double aperture_px = 4.0 * kPi * sigma * sigma + 4.0 * sigma * fit.length_px;
  const double shot = options.gain_e_per_adu > 0 ? fit.flux / options.gain_e_per_adu : 0.0;
  spot.snr = fit.flux / std::sqrt(shot + aperture_px * c.noise * c.noise);
  list.spots.push_back(spot);
  return true;
}

template <class Pixel>
SpotList detectSpotsIn(const PixelImage<Pixel>& image, const DetectOptions& options, bool smoothed = false);

template <class Pixel>
SpotList detectSpotsIn(const PixelImage<Pixel>& image, const DetectOptions& options, bool smoothed) {
  SpotList list;
  list.width_px = image.width;
  list.height_px = image.height;
  list.method = toString(options.method);
  if (image.width <= 0 || image.height <= 0) return list;
  BackgroundModel background = estimateBackground(image, options.tile_px);
  for (float& noise : background.noise) noise = std::max(noise, static_cast<float>(options.min_noise_adu));
  if (!smoothed && hasSpikyNoise(image, background)) {
    // Found on the matched-filtered image, measured there too: its noise is the smoothed one (no
    // one-count floor: the smoothed values are not counts).
    DetectOptions on_smoothed = options;
    on_smoothed.min_noise_adu = 0.0;
    SpotList found = detectSpotsIn(smoothedByPsf(image, options.psf_sigma_px), on_smoothed, true);
    // Ordered by their matched-filter peak, the best test of a point source: flux summed over a
    // region grown on such noise counts the noise's clumps as bright as faint stars.
    std::stable_sort(found.spots.begin(), found.spots.end(), [](const Spot& a, const Spot& b) { return a.peak > b.peak; });
    found.note = "noise in single-pixel spikes: spots found and measured on the image smoothed by the PSF, "
                 "brightest peak first";
    return found;
  }
  list.background_adu = median(background.level);
  list.noise_adu = median(background.noise);
  const double clutter_noise = 2.0 * list.noise_adu;
  const Thresholds thresholds = thresholdsFor(background, options);
  const int tile = background.tile_px;
  const TileLookup tiles(image.width, image.height, tile, background.tiles_x);
  VisitedPixels visited(image.pixels.size());
  std::vector<int> stack;
  std::vector<Candidate> candidates;
  std::vector<Pixel> limits(static_cast<std::size_t>(image.width));
  const Pixel* last = &image.pixels.back();
  for (int y = 0; y < image.height; ++y) {
    if (y % tile == 0) fillRowLimits(&thresholds.detect[(y / tile) * background.tiles_x], tile, limits);
    const Pixel* row = &image.pixels[static_cast<std::size_t>(y) * image.width];
    {
      for (int x = firstAbove(row, limits.data(), 0, image.width, last); x < image.width;
           x = firstAbove(row, limits.data(), x + 1, image.width, last)) {
        const int seed = y * image.width + x;
        if (visited.test(seed)) continue;
        const Region region = growRegion(image, seed, thresholds.grow, tiles, options.saturation_adu,
                                         options.max_area_px, visited, stack);
        if (region.too_large) continue;
        if (static_cast<int>(region.pixels.size()) < options.min_area_px) {
          ++list.rejected_spikes;
          continue;
        }
        const int px = region.peak_index % image.width, py = region.peak_index / image.width;
        const double level = background.levelAt(px, py);
        const double noise = std::max(background.noiseAt(px, py), 1e-6);
        std::vector<int> maxima = region.saturated
                                      ? std::vector<int>{region.peak_index}
                                      : separateMaxima(image, region, level, options.threshold_sigma * noise);
        std::erase_if(maxima, [&](int index) { return isSpike(image, index, level, options.min_neighbour_ratio); });
        if (maxima.empty()) {
          ++list.rejected_spikes;
          continue;
        }
        const detail::Shape shape = shapeOfRegion(image, region, level, noise, options);
        if (maxima.size() > 4) maxima.resize(4);  // brightest four of a crowded clump
        candidates.push_back({region, std::move(maxima), level, noise, noise > clutter_noise, shape, edgesTouched(image, region)});
      }
    }
  }
  list.rejected_tracks = rejectSharpTracks(image, candidates);
  const std::optional<detail::Streak> streak =
      options.camera_turns ? streakOfFrame(candidates, options.psf_sigma_px) : std::nullopt;
  for (const Candidate& c : candidates) {
    if (streak && !c.region.saturated && measureStreak(image, c, *streak, options, list)) continue;
    measureRegion(image, c.region, c.maxima, c.level, c.noise, c.cluttered, options, list);
  }
  if (streak) {
    char said[160];
    std::snprintf(said, sizeof said, "stars drawn out by motion (%.1f px at %.0f deg): measured as streaks, each at its middle",
                  streak->length_px, streak->angle_rad * 180.0 / kPi);
    list.note = said;
  }
  // Brightest first; equal fluxes in raster order, so the list does not depend on which pixel
  // of a region the scan reached first.
  std::sort(list.spots.begin(), list.spots.end(), [](const Spot& a, const Spot& b) {
    if (a.flux != b.flux) return a.flux > b.flux;
    return a.y_px != b.y_px ? a.y_px < b.y_px : a.x_px < b.x_px;
  });
  if (static_cast<int>(list.spots.size()) > options.max_spots) list.spots.resize(options.max_spots);
  return list;
}

}  // namespace

SpotList detectSpots(const Image& image, const DetectOptions& options) { return detectSpotsIn(image, options); }
SpotList detectSpots(const Image16& image, const DetectOptions& options) { return detectSpotsIn(image, options); }
SpotList detectSpots(const LoadedImage& image, const DetectOptions& given) {
  DetectOptions options = given;
  if (image.max_value > 0.0) options.min_noise_adu = std::max(options.min_noise_adu, 1.0);  // integer file
  return image.counts.pixels.empty() ? detectSpotsIn(image.image, options) : detectSpotsIn(image.counts, options);
}

}  // namespace starcal
