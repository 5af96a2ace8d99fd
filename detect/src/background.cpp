#include <algorithm>
#include <cmath>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include "starcal/detect.hpp"
#include "starcal/robust.hpp"

namespace starcal {
namespace {

struct LevelAndNoise {
  float level = 0.0f;
  float noise = 0.0f;
};

struct ClippedSums {
  float sum = 0.0f, sum2 = 0.0f;  // of the deviations from the centre
  int count = 0;
};

// Moments of the values within `limit` of `centre`, branch-free, four samples per step with
// SSE2: as a scalar loop it ran at one add latency per sample and was most of the background's
// cost (GCC leaves the reduction scalar even under `omp simd`).
ClippedSums clippedSums(const float* values, int count, float centre, float limit) {
  int i = 0;
  float sum = 0.0f, sum2 = 0.0f, kept = 0.0f;
#ifdef __SSE2__
  const __m128 centres = _mm_set1_ps(centre), limits = _mm_set1_ps(limit), ones = _mm_set1_ps(1.0f);
  const __m128 sign = _mm_set1_ps(-0.0f);
  __m128 sums = _mm_setzero_ps(), squares = _mm_setzero_ps(), counts = _mm_setzero_ps();
  for (; i + 4 <= count; i += 4) {
    const __m128 d = _mm_sub_ps(_mm_loadu_ps(values + i), centres);
    const __m128 keep = _mm_cmple_ps(_mm_andnot_ps(sign, d), limits);
    const __m128 kept_d = _mm_and_ps(keep, d);
    sums = _mm_add_ps(sums, kept_d);
    squares = _mm_add_ps(squares, _mm_mul_ps(kept_d, kept_d));
    counts = _mm_add_ps(counts, _mm_and_ps(keep, ones));
  }
  alignas(16) float lanes[3][4];
  _mm_store_ps(lanes[0], sums);
  _mm_store_ps(lanes[1], squares);
  _mm_store_ps(lanes[2], counts);
  for (int lane = 0; lane < 4; ++lane) {
    sum += lanes[0][lane];
    sum2 += lanes[1][lane];
    kept += lanes[2][lane];
  }
#endif
  for (; i < count; ++i) {
    const float d = values[i] - centre;
    if (std::abs(d) > limit) continue;
    sum += d;
    sum2 += d * d;
    kept += 1.0f;
  }
  return {sum, sum2, static_cast<int>(kept)};
}

// Median and MAD of a sparse sample: the robust start when nothing better is known.
LevelAndNoise medianAndMad(std::vector<float>& coarse) {
  const std::size_t middle = coarse.size() / 2;
  std::nth_element(coarse.begin(), coarse.begin() + middle, coarse.end());
  const float centre = coarse[middle];
  for (float& v : coarse) v = std::abs(v - centre);
  std::nth_element(coarse.begin(), coarse.begin() + middle, coarse.end());
  const float sigma = static_cast<float>(kMadToSigma) * coarse[middle];
  // Integer data with most pixels equal: clip at +-1.5 ADU.
  return {centre, sigma == 0.0f ? 0.5f : sigma};
}

// Sigma-clipped mean and standard deviation of a tile, by clipped moments over its samples,
// because with 12-bit data at a few ADU of noise the MAD is quantised and the median biased by
// up to half an ADU. The passes start from the neighbouring tile's estimate when most samples
// agree with it (backgrounds vary slowly), else from the tile's own median and MAD: the two
// selections of the median were most of the cost of the background.
LevelAndNoise clippedStatistics(std::vector<float>& coarse, const std::vector<float>& dense,
                                const LevelAndNoise* neighbour) {
  if (coarse.empty() || dense.empty()) return {};
  const int count = static_cast<int>(dense.size());
  LevelAndNoise estimate;
  const bool neighbour_fits = neighbour && neighbour->noise > 0.0f &&
                              clippedSums(dense.data(), count, neighbour->level, 3.0f * neighbour->noise).count >=
                                  count * 8 / 10;
  estimate = neighbour_fits ? *neighbour : medianAndMad(coarse);
  for (int pass = 0; pass < 3; ++pass) {
    const ClippedSums sums = clippedSums(dense.data(), count, estimate.level, 3.0f * estimate.noise);
    if (sums.count < 8) break;
    const float mean = sums.sum / static_cast<float>(sums.count);
    estimate.level += mean;
    // A 3-sigma clip keeps 97.3 % of the variance of a Gaussian; undo that shrinkage.
    const float previous_noise = estimate.noise;
    estimate.noise = std::sqrt(std::max(sums.sum2 / static_cast<float>(sums.count) - mean * mean, 0.0f) / 0.9733f);
    if (estimate.noise == 0.0f) break;
    // Settled: a further pass would move the level and noise by well under 1 % of sigma.
    if (std::abs(mean) < 0.01f * estimate.noise && std::abs(estimate.noise - previous_noise) < 0.01f * estimate.noise) {
      break;
    }
  }
  return estimate;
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

template <class Pixel>
BackgroundModel estimateBackgroundOf(const PixelImage<Pixel>& image, int tile_px) {
  BackgroundModel model;
  model.tile_px = std::max(8, tile_px);
  model.tiles_x = (image.width + model.tile_px - 1) / model.tile_px;
  model.tiles_y = (image.height + model.tile_px - 1) / model.tile_px;
  model.level.resize(static_cast<std::size_t>(model.tiles_x) * model.tiles_y);
  model.noise.resize(model.level.size());
  std::vector<float> coarse, dense;
  // Every 8th row, every 4th pixel: 128 samples per 64 px tile from an eighth of the rows. The
  // moments use all of them, the median every other one: the level is then known to ~0.1 sigma
  // at a small fraction of a full pass.
  const int step = std::max(1, model.tile_px / 16);
  for (int ty = 0; ty < model.tiles_y; ++ty) {
    for (int tx = 0; tx < model.tiles_x; ++tx) {
      coarse.clear();
      dense.clear();
      const int x_end = std::min(image.width, (tx + 1) * model.tile_px);
      const int y_end = std::min(image.height, (ty + 1) * model.tile_px);
      bool coarse_row = true;
      for (int y = ty * model.tile_px; y < y_end; y += 2 * step, coarse_row = !coarse_row) {
        const Pixel* row = &image.pixels[static_cast<std::size_t>(y) * image.width];
        bool coarse_column = true;
        for (int x = tx * model.tile_px; x < x_end; x += step, coarse_column = !coarse_column) {
          const float value = static_cast<float>(row[x]);
          dense.push_back(value);
          if (coarse_row && coarse_column) coarse.push_back(value);
        }
      }
      const std::size_t tile = static_cast<std::size_t>(ty) * model.tiles_x + tx;
      LevelAndNoise neighbour;
      if (tx > 0) neighbour = {model.level[tile - 1], model.noise[tile - 1]};
      if (tx == 0 && ty > 0) neighbour = {model.level[tile - model.tiles_x], model.noise[tile - model.tiles_x]};
      const LevelAndNoise stats = clippedStatistics(coarse, dense, tile > 0 ? &neighbour : nullptr);
      model.level[tile] = stats.level;
      model.noise[tile] = stats.noise;
    }
  }
  return model;
}

}  // namespace

double BackgroundModel::levelAt(double x, double y) const { return bilinear(level, tiles_x, tiles_y, tile_px, x, y); }
double BackgroundModel::noiseAt(double x, double y) const { return bilinear(noise, tiles_x, tiles_y, tile_px, x, y); }

BackgroundModel estimateBackground(const Image& image, int tile_px) { return estimateBackgroundOf(image, tile_px); }
BackgroundModel estimateBackground(const Image16& image, int tile_px) { return estimateBackgroundOf(image, tile_px); }

}  // namespace starcal
