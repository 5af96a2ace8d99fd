#pragma once
// A centroid window as the estimators see it (internal to the detect stage).
#include "centroid.hpp"

namespace starcal::detail {

// The window's pixels as the estimators see them: background and neighbours' light removed;
// saturated and excluded pixels marked unusable (and read as zero star signal).
struct WindowData {
  double value[kMaxWindowPx * kMaxWindowPx];
  bool usable[kMaxWindowPx * kMaxWindowPx];
  int width = 0, height = 0, x0 = 0, y0 = 0;
  // The same for the Gaussian fit's vector loop: float, rows padded to a multiple of four
  // with pixels of zero weight (mask 0 for unusable pixels, else 1).
  int stride = 0;
  alignas(16) float fit_value[kMaxWindowPx * kMaxWindowPx];
  alignas(16) float fit_mask[kMaxWindowPx * kMaxWindowPx];
  double at(int x, int y) const { return value[(y - y0) * width + (x - x0)]; }
};

// Fills `data` from the input window: background and neighbours' light removed, unusable
// pixels marked. False when the window is empty or larger than kMaxWindowPx on a side.
bool prepare(const CentroidInput& in, WindowData& data);

// Fraction of a pixel-integrated Gaussian's light (centre, sigma; px) in 1-D pixel `pixel`.
double pixelFraction(double pixel, double centre, double sigma);

bool insideWindow(const WindowData& data, double x, double y);

// Background-subtracted centre of gravity over the window; no measurement when it would lie
// outside it.
CentroidResult centreOfGravity(const WindowData& data, double sigma);

}  // namespace starcal::detail
