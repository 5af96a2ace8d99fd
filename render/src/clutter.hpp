#pragma once
// What a detector shows besides stars: radiation hits and stray light (internal to render).
#include <cstdint>
#include <vector>

#include "starcal/random.hpp"

namespace starcal::clutter {

// The pixels a frame's light touches, and their expected electrons.
struct Charge {
  int width = 0, height = 0;
  std::vector<float>& signal;
  std::vector<std::uint8_t>& touched;
  std::vector<std::size_t>& touched_list;
  void add(int x, int y, double electrons);
};

// `count` radiation hits: straight tracks 1-20 px long at any angle, their charge in the pixels
// they cross by path length (no PSF: the charge is made in the silicon, so their edges are
// sharp), 5-40 % of full scale per pixel of path (at most 57 % in a pixel crossed corner to
// corner: a hit does not saturate).
void addCosmicRays(int count, double full_scale_e, FastRng& rng, Charge& charge);

// A smooth gradient across the frame in a random direction, from 0 at one side to
// `peak_electrons` at the other (light scattered in from the Sun, the Earth or the Moon).
class StrayLight {
 public:
  StrayLight(double peak_electrons, int width, int height, FastRng& rng);
  double at(int x, int y) const;
  bool none() const { return peak_ <= 0.0; }

 private:
  double peak_ = 0.0, cx_ = 0.0, cy_ = 0.0, ux_ = 1.0, uy_ = 0.0, span_ = 1.0;
};

}  // namespace starcal::clutter
