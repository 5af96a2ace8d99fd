// The centroid window, and the centre-of-gravity estimators (plain and iteratively weighted).
#include "centroid.hpp"

#include <algorithm>
#include <cmath>

#include "window_data.hpp"

namespace starcal::detail {

double pixelFraction(double pixel, double centre, double sigma) {
  const double scale = 0.70710678118654752440 / sigma;
  return 0.5 * (std::erf((pixel + 0.5 - centre) * scale) - std::erf((pixel - 0.5 - centre) * scale));
}

bool prepare(const CentroidInput& in, WindowData& data) {
  const Window& w = in.window;
  if (w.width > kMaxWindowPx || w.height > kMaxWindowPx || w.width < 1 || w.height < 1) return false;
  data.width = w.width;
  data.height = w.height;
  data.x0 = w.x0;
  data.y0 = w.y0;
  data.stride = (w.width + 3) & ~3;
  std::fill(data.fit_value, data.fit_value + data.stride * w.height, 0.0f);
  std::fill(data.fit_mask, data.fit_mask + data.stride * w.height, 0.0f);
  for (int y = w.y0; y < w.y0 + w.height; ++y) {
    for (int x = w.x0; x < w.x0 + w.width; ++x) {
      const int k = (y - w.y0) * w.width + (x - w.x0);
      const float raw = in.pixels[k];
      const int index = y * in.image_width + x;
      bool usable = in.saturation_adu <= 0.0 || raw < in.saturation_adu;
      for (int e : in.excluded) usable = usable && e != index;
      double value = raw - in.background;
      for (const auto& n : in.neighbours) {
        value -= n.flux * pixelFraction(x, n.x, n.sigma) * pixelFraction(y, n.y, n.sigma);
      }
      data.usable[k] = usable;
      data.value[k] = usable || raw >= in.saturation_adu ? value : 0.0;
      const int padded = (y - w.y0) * data.stride + (x - w.x0);
      data.fit_value[padded] = usable ? static_cast<float>(value) : 0.0f;
      data.fit_mask[padded] = usable ? 1.0f : 0.0f;
    }
  }
  return true;
}


bool insideWindow(const WindowData& data, double x, double y) {
  return x >= data.x0 - 0.5 && x <= data.x0 + data.width - 0.5 && y >= data.y0 - 0.5 && y <= data.y0 + data.height - 0.5;
}

CentroidResult centreOfGravity(const WindowData& data, double sigma) {
  double sx = 0.0, sy = 0.0, sum = 0.0;
  for (int y = data.y0; y < data.y0 + data.height; ++y) {
    for (int x = data.x0; x < data.x0 + data.width; ++x) {
      const double v = data.at(x, y);
      sx += v * x;
      sy += v * y;
      sum += v;
    }
  }
  if (!(sum > 0.0)) return {};
  const CentroidResult result{sx / sum, sy / sum, sum, sigma, true};
  // Background-subtracted values can be negative; when they nearly cancel the light, the
  // weighted mean can land outside the window, which is no measurement at all.
  return insideWindow(data, result.x, result.y) ? result : CentroidResult{};
}

CentroidResult centreOfGravity(const CentroidInput& in) {
  WindowData data;
  if (!prepare(in, data)) return {};
  return centreOfGravity(data, in.psf_sigma_px);
}

CentroidResult weightedCentreOfGravity(const CentroidInput& in) {
  WindowData data;
  if (!prepare(in, data)) return {};
  CentroidResult result = centreOfGravity(data, in.psf_sigma_px);
  if (!result.ok) return result;
  const double sigma = in.psf_sigma_px;
  // The Gaussian weight is separable, exp(-dx^2/2s^2) exp(-dy^2/2s^2): one exponential per row
  // and column instead of one per pixel.
  double weight_x[kMaxWindowPx], weight_y[kMaxWindowPx];
  for (int iteration = 0; iteration < 20; ++iteration) {
    for (int i = 0; i < data.width; ++i) {
      const double dx = data.x0 + i - result.x;
      weight_x[i] = std::exp(-dx * dx / (2.0 * sigma * sigma));
    }
    for (int j = 0; j < data.height; ++j) {
      const double dy = data.y0 + j - result.y;
      weight_y[j] = std::exp(-dy * dy / (2.0 * sigma * sigma));
    }
    double sx = 0.0, sy = 0.0, sum = 0.0;
    for (int j = 0; j < data.height; ++j) {
      double row_sum = 0.0, row_sx = 0.0;
      for (int i = 0; i < data.width; ++i) {
        const double v = data.value[j * data.width + i] * weight_x[i];
        row_sx += v * (data.x0 + i);
        row_sum += v;
      }
      sx += row_sx * weight_y[j];
      sy += row_sum * weight_y[j] * (data.y0 + j);
      sum += row_sum * weight_y[j];
    }
    if (!(sum > 0.0)) return {};
    const double nx = sx / sum, ny = sy / sum;
    const double step = std::hypot(nx - result.x, ny - result.y);
    result.x = nx;
    result.y = ny;
    if (step < 1e-5) break;
  }
  return insideWindow(data, result.x, result.y) ? result : CentroidResult{};
}


}  // namespace starcal::detail
