#pragma once
// The regions of a frame seen whole before any is measured: their shapes, the radiation hits
// told apart from stars by them, and the frame's streak when its stars are drawn out by motion
// (internal to the detect stage).
#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "regions.hpp"
#include "starcal/attitude.hpp"
#include "starcal/detect.hpp"
#include "streaks.hpp"

namespace starcal::regions {

// A region found and not rejected, measured once the whole frame has been seen (whether its
// stars are streaks is the frame's question).
struct Candidate {
  Region region;
  std::vector<int> maxima;
  double level = 0.0, noise = 0.0;
  bool cluttered = false;
  detail::Shape shape;
  int edges = 0;  // edgesTouched
};

// A track is judged sharp only when it stands this far above the noise: fainter, the wings of a
// PSF sink into the noise and a star of a few pixels looks narrow (at 10 sigma, stars of the
// he2016 camera measured 0.27-0.49 px across).
constexpr double kBrightTrackSigma = 30.0;
// A streak this bright has its own length and angle fitted; a fainter one keeps the frame's.
constexpr double kFreeStreakSigma = 10.0;
// A radiation hit is sharper across than this share of the frame's own stars.
constexpr double kSharperThanStars = 0.7;
// Spots that speak for the frame's streak: the brightest this many, unsaturated, this bright.
constexpr int kStreakJudges = 30;
constexpr double kStreakJudgeSigma = 20.0;

// The region's shape: the moments of its pixels' light over the background. Only the region's
// own pixels (above the growing threshold) count: the noise around a thin track would widen it.
// Spikes are left out (a hot pixel on a star would make the star look sharp).
template <class Pixel>
detail::Shape shapeOfRegion(const PixelImage<Pixel>& image, const Region& region, double level, double noise,
                            const DetectOptions& options) {
  std::vector<detail::ShapePixel> pixels;
  pixels.reserve(region.pixels.size());
  for (int index : region.pixels) {
    const double light = static_cast<double>(image.pixels[index]) - level;
    if (light > options.threshold_sigma * noise && isSpike(image, index, level, options.min_neighbour_ratio)) continue;
    pixels.push_back({static_cast<double>(index % image.width), static_cast<double>(index / image.width), light});
  }
  return detail::shapeOf(pixels);
}

// The shape of the light around one of a region's maxima: its pixels within kNearPx that lie
// nearer to it than to any other of `maxima` (a star beside a hit is left out of the hit's
// shape; the hit's own maxima split it into pieces too short to judge, so both ways are tried).
constexpr int kNearPx = 3;
template <class Pixel>
detail::Shape shapeNear(const PixelImage<Pixel>& image, const Region& region, const std::vector<int>& maxima, int centre,
                        double level) {
  const int w = image.width;
  const auto distance2 = [w](int a, int b) {
    const int dx = a % w - b % w, dy = a / w - b / w;
    return dx * dx + dy * dy;
  };
  std::vector<detail::ShapePixel> pixels;
  for (int index : region.pixels) {
    const int x = index % w, y = index / w;
    if (std::abs(x - centre % w) > kNearPx || std::abs(y - centre / w) > kNearPx) continue;
    const int own = distance2(index, centre);
    if (std::any_of(maxima.begin(), maxima.end(), [&](int other) { return other != centre && distance2(index, other) < own; })) continue;
    pixels.push_back({static_cast<double>(x), static_cast<double>(y), static_cast<double>(image.pixels[index]) - level});
  }
  return detail::shapeOf(pixels);
}

// The detector's edges a region touches (kLeftOrRight, kTopOrBottom).
constexpr int kLeftOrRight = 1, kTopOrBottom = 2;
template <class Pixel>
int edgesTouched(const PixelImage<Pixel>& image, const Region& region) {
  int edges = 0;
  for (int index : region.pixels) {
    const int x = index % image.width, y = index / image.width;
    if (x == 0 || x == image.width - 1) edges |= kLeftOrRight;
    if (y == 0 || y == image.height - 1) edges |= kTopOrBottom;
  }
  return edges;
}

// A star the detector's edge cuts is as thin as a track across the edge, and long along it: a
// region at an edge is judged only when its long axis crosses the edge at more than 30 deg.
inline bool crossesItsEdges(const detail::Shape& shape, int edges) {
  const double along_x = std::abs(std::cos(shape.angle_rad)), along_y = std::abs(std::sin(shape.angle_rad));
  const double half = std::sin(30.0 * kPi / 180.0);
  return !((edges & kTopOrBottom) && along_y < half) && !((edges & kLeftOrRight) && along_x < half);
}

inline bool isBright(const Candidate& c, double sigmas) { return c.region.peak_value - c.level >= sigmas * c.noise; }

// Removes the bright spots sharper than any optical PSF and sharper than the frame's own stars
// (radiation hits); returns how many. The frame's stars: the median width across of its bright
// spots that are not that sharp. A frame with fewer than five has nothing to compare with (its
// stars may be that sharp themselves), and nothing is removed.
template <class Pixel>
int rejectSharpTracks(const PixelImage<Pixel>& image, std::vector<Candidate>& candidates) {
  std::vector<double> widths;
  for (const Candidate& c : candidates) {
    if (!c.region.saturated && c.shape.measured && isBright(c, kStreakJudgeSigma) && !detail::isSharperThanOptics(c.shape)) {
      widths.push_back(c.shape.minor_px);
    }
  }
  if (widths.size() < 5) return 0;
  std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
  const double frame_width = widths[widths.size() / 2];
  const auto sharp = [&](const detail::Shape& shape) {
    return detail::isSharperThanOptics(shape) && shape.minor_px < kSharperThanStars * frame_width;
  };
  int rejected = 0;
  std::erase_if(candidates, [&](Candidate& c) {
    if (c.region.saturated || !isBright(c, kBrightTrackSigma) || !crossesItsEdges(c.shape, c.edges)) return false;
    if (c.maxima.size() == 1) return sharp(c.shape) && ++rejected;
    // A hit that runs into a star makes one region of both: each maximum by the light around it.
    const auto before = c.maxima.size();
    const std::vector<int> maxima = c.maxima;
    std::erase_if(c.maxima, [&](int index) {
      return detail::isPieceOfTrack(shapeNear(image, c.region, {index}, index, c.level)) ||
             detail::isPieceOfTrack(shapeNear(image, c.region, maxima, index, c.level));
    });
    rejected += c.maxima.size() < before;
    return c.maxima.empty();
  });
  return rejected;
}

inline std::optional<detail::Streak> streakOfFrame(const std::vector<Candidate>& candidates, double psf_sigma_px) {
  std::vector<const Candidate*> bright;
  for (const Candidate& c : candidates) {
    if (!c.region.saturated && c.shape.measured && isBright(c, kStreakJudgeSigma)) bright.push_back(&c);
  }
  const std::size_t judges = std::min<std::size_t>(bright.size(), kStreakJudges);
  std::partial_sort(bright.begin(), bright.begin() + judges, bright.end(), [](const Candidate* a, const Candidate* b) {
    return a->region.peak_value - a->level > b->region.peak_value - b->level;
  });
  std::vector<detail::Shape> shapes;
  for (std::size_t k = 0; k < judges; ++k) shapes.push_back(bright[k]->shape);
  return detail::frameStreak(shapes, psf_sigma_px);
}

}  // namespace starcal::regions
