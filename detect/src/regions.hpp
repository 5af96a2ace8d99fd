#pragma once
// The pixels of one spot: regions grown over 8-connected pixels above the growing threshold, the
// single-pixel spikes (hot pixels, radiation hits) told apart from stars, and the separate maxima
// of a region that holds a blend. Templates over the pixel type (counts or float).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "starcal/image_io.hpp"

namespace starcal::regions {

struct Region {
  std::vector<int> pixels;  // linear indices
  int peak_index = 0;
  float peak_value = 0.0f;
  bool saturated = false;
  bool too_large = false;
};

// One bit per pixel: an eighth of the memory of a byte map, so clearing it per frame is cheap.
class VisitedPixels {
 public:
  explicit VisitedPixels(std::size_t count) : words_((count + 63) / 64, 0) {}
  bool test(int index) const { return (words_[index >> 6] >> (index & 63)) & 1u; }
  void set(int index) { words_[index >> 6] |= std::uint64_t{1} << (index & 63); }

 private:
  std::vector<std::uint64_t> words_;
};

// The background tile of a pixel, by table: two integer divisions per neighbour visited cost
// more than the visit.
class TileLookup {
 public:
  TileLookup(int width, int height, int tile_px, int tiles_x) : column_(width), row_offset_(height) {
    for (int x = 0; x < width; ++x) column_[x] = x / tile_px;
    for (int y = 0; y < height; ++y) row_offset_[y] = (y / tile_px) * tiles_x;
  }
  int at(int x, int y) const { return row_offset_[y] + column_[x]; }

 private:
  std::vector<int> column_, row_offset_;
};

// Grows a region over 8-connected pixels above `grow` starting at `seed`, marking them visited.
template <class Pixel>
Region growRegion(const PixelImage<Pixel>& image, int seed, const std::vector<float>& grow_threshold,
                  const TileLookup& tiles, double saturation, int max_area, VisitedPixels& visited,
                  std::vector<int>& stack) {
  Region region;
  stack.clear();
  stack.push_back(seed);
  visited.set(seed);
  region.peak_value = -1e30f;
  while (!stack.empty()) {
    const int index = stack.back();
    stack.pop_back();
    const float value = static_cast<float>(image.pixels[index]);
    if (static_cast<int>(region.pixels.size()) < max_area) {
      region.pixels.push_back(index);
    } else {
      region.too_large = true;
    }
    // Among equal values (a flat saturated top) the lowest index wins, so the peak depends on
    // the region alone, not on the pixel it was grown from.
    if (value > region.peak_value || (value == region.peak_value && index < region.peak_index)) {
      region.peak_value = value;
      region.peak_index = index;
    }
    if (saturation > 0.0 && value >= saturation) region.saturated = true;
    const int x = index % image.width;
    const int y = index / image.width;
    for (int dy = -1; dy <= 1; ++dy) {
      const int ny = y + dy;
      if (ny < 0 || ny >= image.height) continue;
      for (int dx = -1; dx <= 1; ++dx) {
        const int nx = x + dx;
        if ((dx == 0 && dy == 0) || nx < 0 || nx >= image.width) continue;
        const int neighbour = ny * image.width + nx;
        if (visited.test(neighbour)) continue;
        const float threshold = grow_threshold[tiles.at(nx, ny)];
        if (static_cast<float>(image.pixels[neighbour]) > threshold) {
          visited.set(neighbour);
          stack.push_back(neighbour);
        }
      }
    }
  }
  return region;
}

// A bright pixel whose neighbours are nearly dark is a hot pixel or a cosmic-ray hit, not a
// star: any optical PSF (sigma >= 0.7 px) puts at least a quarter of the peak, on average, into
// the four neighbours.
template <class Pixel>
bool isSpike(const PixelImage<Pixel>& image, int index, double background, double min_ratio) {
  const int x = index % image.width;
  const int y = index / image.width;
  const double peak = static_cast<double>(image.pixels[index]) - background;
  double sum = 0.0;
  int count = 0;
  const int offsets[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (const auto& o : offsets) {
    const int nx = x + o[0], ny = y + o[1];
    if (nx < 0 || ny < 0 || nx >= image.width || ny >= image.height) continue;
    sum += static_cast<double>(image.at(nx, ny)) - background;
    ++count;
  }
  return count > 0 && sum / count < min_ratio * peak;
}

// Spikes inside a centroid window, so that they do not pull the centroid.
template <class Pixel>
std::vector<int> spikesIn(const PixelImage<Pixel>& image, int x0, int y0, int width, int height, double background,
                          double threshold, double min_ratio) {
  std::vector<int> spikes;
  for (int y = y0; y < y0 + height; ++y) {
    for (int x = x0; x < x0 + width; ++x) {
      const int index = y * image.width + x;
      if (static_cast<double>(image.pixels[index]) - background > threshold && isSpike(image, index, background, min_ratio)) {
        spikes.push_back(index);
      }
    }
  }
  return spikes;
}

// Local maxima of a region that are separate stars: a maximum counts when the light dips by at
// least a fifth on the straight path to every brighter maximum already kept.
template <class Pixel>
std::vector<int> separateMaxima(const PixelImage<Pixel>& image, const Region& region, double background, double min_peak) {
  std::vector<int> maxima;
  for (int index : region.pixels) {
    const Pixel value = image.pixels[index];
    if (static_cast<double>(value) - background < min_peak) continue;
    const int x = index % image.width, y = index / image.width;
    bool is_max = true;
    for (int dy = -1; dy <= 1 && is_max; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int nx = x + dx, ny = y + dy;
        if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= image.width || ny >= image.height) continue;
        const Pixel other = image.at(nx, ny);
        // Ties go to the earlier pixel so a flat top yields one maximum.
        if (other > value || (other == value && ny * image.width + nx < index)) {
          is_max = false;
          break;
        }
      }
    }
    if (is_max) maxima.push_back(index);
  }
  std::sort(maxima.begin(), maxima.end(), [&](int a, int b) {
    return image.pixels[a] > image.pixels[b] || (image.pixels[a] == image.pixels[b] && a < b);
  });
  std::vector<int> kept;
  for (int candidate : maxima) {
    const int cx = candidate % image.width, cy = candidate / image.width;
    const double height = static_cast<double>(image.pixels[candidate]) - background;
    bool separate = true;
    for (int brighter : kept) {
      const int bx = brighter % image.width, by = brighter / image.width;
      const int steps = std::max(std::abs(bx - cx), std::abs(by - cy));
      if (steps < 2) {
        separate = false;
        break;
      }
      double lowest = height;
      for (int s = 1; s < steps; ++s) {
        const int x = cx + static_cast<int>(std::lround(double(bx - cx) * s / steps));
        const int y = cy + static_cast<int>(std::lround(double(by - cy) * s / steps));
        lowest = std::min(lowest, static_cast<double>(image.at(x, y)) - background);
      }
      if (lowest > 0.8 * height) {
        separate = false;
        break;
      }
    }
    if (separate) kept.push_back(candidate);
  }
  return kept;
}

}  // namespace starcal::regions
