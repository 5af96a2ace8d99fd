#pragma once
// Spots drawn out by the camera's motion during the exposure (streaks), and the sharp tracks that
// radiation leaves: told apart by their shape, and streaks measured by a model of the PSF swept
// along a segment (internal to the detect stage).
#include <optional>
#include <vector>

#include "window_data.hpp"

namespace starcal::detail {

// A spot's light by its second moments, over the pixels given (light above the background).
struct Shape {
  double x = 0.0, y = 0.0;              // centre of light, image pixels
  double major_px = 0.0, minor_px = 0.0;  // rms widths along and across its long axis
  double angle_rad = 0.0;               // of the long axis, from +x towards +y
  bool measured = false;
};
struct ShapePixel {
  double x, y, light;
};
Shape shapeOf(const std::vector<ShapePixel>& pixels);

// Radiation's hits are sharper than any optical PSF: the charge is made in the silicon and never
// went through the lens. An optical PSF of sigma >= 0.7 px (the assumption of the spike test too)
// is at least 0.55 px rms across and along, sampled by pixels; a track one pixel wide at any
// angle is at most 0.45 across, and a hit of two or three pixels at most 0.45 both ways.
bool isSharperThanOptics(const Shape& shape);
// The light within a few pixels of a maximum that lies on a track: a line of it, at most 0.4 px
// across and four times as long. (A hot pixel on a star's wing is sharp too, but no line: its
// maximum is left to the star's fit.)
bool isPieceOfTrack(const Shape& shape);

// The streak of a frame whose stars are drawn out: the median length and angle of its bright
// spots' shapes, when that length is at least twice the PSF's width; none for round stars.
struct Streak {
  double length_px = 0.0, angle_rad = 0.0;
};
std::optional<Streak> frameStreak(const std::vector<Shape>& bright_spots, double psf_sigma_px);

// The PSF (Gaussian, `sigma`) swept at a constant rate along a segment: least squares for its
// middle (the star at mid-exposure), flux, length and angle, starting at `start`. With
// `free_shape` false the length and angle stay at the start's (a faint spot).
struct StreakFit {
  double x = 0.0, y = 0.0, flux = 0.0, length_px = 0.0, angle_rad = 0.0;
  bool ok = false;
};
StreakFit fitStreak(const WindowData& data, double sigma, double x, double y, const Streak& start, bool free_shape);

}  // namespace starcal::detail
