#include "centroid.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>

namespace starcal::detail {
namespace {

constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;

double pixelFraction(double pixel, double centre, double sigma) {
  const double scale = kInvSqrt2 / sigma;
  return 0.5 * (std::erf((pixel + 0.5 - centre) * scale) - std::erf((pixel - 0.5 - centre) * scale));
}

// The window's pixels as the estimators see them: background and neighbours' light removed;
// saturated and excluded pixels marked unusable (and read as zero star signal).
struct WindowData {
  double value[32 * 32];
  bool usable[32 * 32];
  int width = 0, height = 0, x0 = 0, y0 = 0;
  double at(int x, int y) const { return value[(y - y0) * width + (x - x0)]; }
  bool ok(int x, int y) const { return usable[(y - y0) * width + (x - x0)]; }
};

bool prepare(const CentroidInput& in, WindowData& data) {
  const Window& w = in.window;
  if (w.width > 32 || w.height > 32 || w.width < 1 || w.height < 1) return false;
  data.width = w.width;
  data.height = w.height;
  data.x0 = w.x0;
  data.y0 = w.y0;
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
    }
  }
  return true;
}

// Standard normal CDF at z, given exp(-z^2/2), by Abramowitz & Stegun 7.1.26 (absolute error
// below 1.5e-7, far under the noise of any pixel). It reuses the exponential that the PDF needs
// anyway: with erfc and exp from libm, these two calls were a third of the fit's time.
double normalCdf(double z, double gauss) {
  const double x = std::abs(z) * kInvSqrt2;
  const double t = 1.0 / (1.0 + 0.3275911 * x);
  const double poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
  const double tail = 0.5 * poly * gauss;  // 0.5 erfc(x) = P(Z > |z|)
  return z >= 0.0 ? 1.0 - tail : tail;
}

// 1-D pixel-integrated Gaussian: fraction of the light in each pixel of a row or column and its
// derivatives with respect to the centre and the width.
struct Profile {
  double value[32], d_centre[32], d_sigma[32];
  void compute(int first, int count, double centre, double sigma) {
    double previous_cdf = 0.0, previous_pdf_z = 0.0, previous_pdf = 0.0;
    for (int k = 0; k <= count; ++k) {
      const double z = (first + k - 0.5 - centre) / sigma;
      const double gauss = std::exp(-0.5 * z * z);
      const double cdf = normalCdf(z, gauss);
      const double pdf = kInvSqrt2Pi * gauss;
      if (k > 0) {
        value[k - 1] = cdf - previous_cdf;
        d_centre[k - 1] = -(pdf - previous_pdf) / sigma;
        d_sigma[k - 1] = -(pdf * z - previous_pdf_z) / sigma;
      }
      previous_cdf = cdf;
      previous_pdf = pdf;
      previous_pdf_z = pdf * z;
    }
  }
};

}  // namespace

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
  return {sx / sum, sy / sum, sum, sigma, true};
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
  for (int iteration = 0; iteration < 20; ++iteration) {
    double sx = 0.0, sy = 0.0, sum = 0.0;
    for (int y = data.y0; y < data.y0 + data.height; ++y) {
      for (int x = data.x0; x < data.x0 + data.width; ++x) {
        const double dx = x - result.x, dy = y - result.y;
        const double weight = std::exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma));
        const double v = data.at(x, y) * weight;
        sx += v * x;
        sy += v * y;
        sum += v;
      }
    }
    if (!(sum > 0.0)) return {};
    const double nx = sx / sum, ny = sy / sum;
    const double step = std::hypot(nx - result.x, ny - result.y);
    result.x = nx;
    result.y = ny;
    if (step < 1e-5) break;
  }
  return result;
}

// Levenberg-Marquardt on (x, y, flux, sigma, background) of a pixel-integrated Gaussian. The
// model integrates the PSF over each pixel exactly as the light does, so the estimate has no
// sub-pixel (S-curve) bias; saturated pixels are left out, so clipped cores do not pull it.
CentroidResult gaussianFit(const CentroidInput& in) {
  const Window& w = in.window;
  WindowData data;
  if (!prepare(in, data)) return {};
  const CentroidResult start = centreOfGravity(data, in.psf_sigma_px);
  if (!start.ok || w.width < 3 || w.height < 3) return start;
  Eigen::Matrix<double, 5, 1> p;
  // The background parameter is a correction to in.background (data are already subtracted).
  p << start.x, start.y, start.flux, in.psf_sigma_px, 0.0;
  if (in.start_x >= 0.0) {
    p[0] = in.start_x;
    p[1] = in.start_y;
  }
  const double noise_variance = std::max(in.noise * in.noise, 1e-6);
  Profile px, py;
  auto cost_and_normal = [&](const Eigen::Matrix<double, 5, 1>& params, Eigen::Matrix<double, 5, 5>* normal,
                             Eigen::Matrix<double, 5, 1>* gradient) {
    px.compute(w.x0, w.width, params[0], params[3]);
    py.compute(w.y0, w.height, params[1], params[3]);
    double cost = 0.0;
    if (normal) normal->setZero();
    if (gradient) gradient->setZero();
    for (int j = 0; j < w.height; ++j) {
      for (int i = 0; i < w.width; ++i) {
        if (!data.ok(w.x0 + i, w.y0 + j)) continue;
        const double value = data.at(w.x0 + i, w.y0 + j);
        const double star = params[2] * px.value[i] * py.value[j];
        const double residual = value - (star + params[4]);
        // Weights from the model's own variance (shot noise of the star when the gain is known).
        const double variance = noise_variance + (in.gain_e_per_adu > 0 ? std::max(star, 0.0) / in.gain_e_per_adu : 0.0);
        const double weight = 1.0 / variance;
        cost += weight * residual * residual;
        if (!normal) continue;
        Eigen::Matrix<double, 5, 1> jac;
        jac << params[2] * px.d_centre[i] * py.value[j], params[2] * px.value[i] * py.d_centre[j],
            px.value[i] * py.value[j], params[2] * (px.d_sigma[i] * py.value[j] + px.value[i] * py.d_sigma[j]), 1.0;
        normal->noalias() += weight * jac * jac.transpose();
        *gradient += weight * residual * jac;
      }
    }
    return cost;
  };
  Eigen::Matrix<double, 5, 5> normal, trial_normal;
  Eigen::Matrix<double, 5, 1> gradient, trial_gradient;
  double cost = cost_and_normal(p, &normal, &gradient);
  double lambda = 1e-3;
  for (int iteration = 0; iteration < 30; ++iteration) {
    Eigen::Matrix<double, 5, 5> damped = normal;
    damped.diagonal() *= 1.0 + lambda;
    const Eigen::Matrix<double, 5, 1> step = damped.ldlt().solve(gradient);
    Eigen::Matrix<double, 5, 1> trial = p + step;
    trial[3] = std::clamp(trial[3], 0.3, 8.0);
    // A step this small moves the centroid far less than its noise: take it and stop. Testing
    // it against the cost instead would spend a dozen rejected steps on rounding, because the
    // weights follow the model and the minimum is flat at that scale.
    if (std::abs(step[0]) < 1e-4 && std::abs(step[1]) < 1e-4) {
      p = trial;
      break;
    }
    // One pass gives the trial's cost and its normal equations: most steps are accepted, so the
    // pixels are visited once per iteration.
    const double trial_cost = cost_and_normal(trial, &trial_normal, &trial_gradient);
    if (trial_cost < cost) {
      p = trial;
      cost = trial_cost;
      normal = trial_normal;
      gradient = trial_gradient;
      lambda = std::max(lambda * 0.3, 1e-7);
    } else {
      lambda *= 10.0;
      if (lambda > 1e6) break;
    }
  }
  if (!(p[2] > 0.0) || !std::isfinite(p[0]) || !std::isfinite(p[1])) return start;
  // A star centred off the detector (only its wing is on it) is not a usable measurement.
  const bool on_image = p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= in.image_width - 0.5 && p[1] <= in.image_height - 0.5;
  if (!on_image) return {};
  const bool in_window = p[0] >= w.x0 - 0.5 && p[0] <= w.x0 + w.width - 0.5 && p[1] >= w.y0 - 0.5 &&
                         p[1] <= w.y0 + w.height - 0.5;
  if (!in_window) return start;
  return {p[0], p[1], p[2], p[3], true};
}

}  // namespace starcal::detail
