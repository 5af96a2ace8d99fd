#include <algorithm>
#include <cmath>

#include "starcal/detect.hpp"

namespace starcal {
namespace {

struct LevelAndNoise {
  float level = 0.0f;
  float noise = 0.0f;
};

// Sigma-clipped mean and standard deviation of a tile. A sparse sample gives the median and
// MAD to start from; clipped moments over a denser sample finish it, because with 12-bit data at
// a few ADU of noise the MAD itself is quantised and the median is biased by up to half an ADU.
LevelAndNoise clippedStatistics(std::vector<float>& coarse, const std::vector<float>& dense) {
  if (coarse.empty()) return {};
  const std::size_t middle = coarse.size() / 2;
  std::nth_element(coarse.begin(), coarse.begin() + middle, coarse.end());
  double centre = coarse[middle];
  for (float& v : coarse) v = std::abs(v - static_cast<float>(centre));
  std::nth_element(coarse.begin(), coarse.begin() + middle, coarse.end());
  double sigma = 1.4826 * coarse[middle];
  if (sigma == 0.0) sigma = 0.5;  // integer data with most pixels equal: clip at +-1.5 ADU
  for (int pass = 0; pass < 3; ++pass) {
    double sum = 0.0, sum2 = 0.0;
    int n = 0;
    const double limit = 3.0 * sigma;
    for (float v : dense) {
      const double d = v - centre;
      if (std::abs(d) > limit) continue;
      sum += d;
      sum2 += d * d;
      ++n;
    }
    if (n < 8) break;
    const double mean = sum / n;
    centre += mean;
    // A 3-sigma clip keeps 97.3 % of the variance of a Gaussian; undo that shrinkage.
    sigma = std::sqrt(std::max(sum2 / n - mean * mean, 0.0) / 0.9733);
    if (sigma == 0.0) break;
  }
  return {static_cast<float>(centre), static_cast<float>(sigma)};
}

double bilinear(const std::vector<float>& grid, int nx, int ny, int tile, double x, double y) {
  const double gx = std::clamp((x + 0.5) / tile - 0.5, 0.0, nx - 1.0);
  const double gy = std::clamp((y + 0.5) / tile - 0.5, 0.0, ny - 1.0);
  const int x0 = std::min(static_cast<int>(gx), nx - 1);
  const int y0 = std::min(static_cast<int>(gy), ny - 1);
  const int x1 = std::min(x0 + 1, nx - 1);
  const int y1 = std::min(y0 + 1, ny - 1);
  const double fx = gx - x0;
  const double fy = gy - y0;
  const double top = grid[y0 * nx + x0] * (1 - fx) + grid[y0 * nx + x1] * fx;
  const double bottom = grid[y1 * nx + x0] * (1 - fx) + grid[y1 * nx + x1] * fx;
  return top * (1 - fy) + bottom * fy;
}

}  // namespace

double BackgroundModel::levelAt(double x, double y) const { return bilinear(level, tiles_x, tiles_y, tile_px, x, y); }
double BackgroundModel::noiseAt(double x, double y) const { return bilinear(noise, tiles_x, tiles_y, tile_px, x, y); }

BackgroundModel estimateBackground(const Image& image, int tile_px) {
  BackgroundModel model;
  model.tile_px = std::max(8, tile_px);
  model.tiles_x = (image.width + model.tile_px - 1) / model.tile_px;
  model.tiles_y = (image.height + model.tile_px - 1) / model.tile_px;
  model.level.resize(static_cast<std::size_t>(model.tiles_x) * model.tiles_y);
  model.noise.resize(model.level.size());
  std::vector<float> coarse, dense;
  for (int ty = 0; ty < model.tiles_y; ++ty) {
    for (int tx = 0; tx < model.tiles_x; ++tx) {
      coarse.clear();
      dense.clear();
      const int x_end = std::min(image.width, (tx + 1) * model.tile_px);
      const int y_end = std::min(image.height, (ty + 1) * model.tile_px);
      // The moments use all samples, the median every other one: the level is then known to
      // ~0.1 sigma at a small fraction of a full pass.
      const int step = std::max(1, model.tile_px / 16);
      // Every 8th row, every 4th pixel: 128 samples per 64 px tile from an eighth of the rows.
      for (int y = ty * model.tile_px; y < y_end; y += 2 * step) {
        const bool coarse_row = ((y - ty * model.tile_px) / (2 * step)) % 2 == 0;
        for (int x = tx * model.tile_px; x < x_end; x += step) {
          const float value = image.at(x, y);
          dense.push_back(value);
          if (coarse_row && ((x - tx * model.tile_px) / step) % 2 == 0) coarse.push_back(value);
        }
      }
      const LevelAndNoise stats = clippedStatistics(coarse, dense);
      model.level[ty * model.tiles_x + tx] = stats.level;
      model.noise[ty * model.tiles_x + tx] = stats.noise;
    }
  }
  return model;
}

}  // namespace starcal
