// The pixel-integrated Gaussian fits: one star, and several stars together (blends).
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include "centroid.hpp"
#include "window_data.hpp"

namespace starcal::detail {
namespace {

constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;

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
  double value[kMaxWindowPx], d_centre[kMaxWindowPx], d_sigma[kMaxWindowPx];
  void compute(int first, int count, double centre, double sigma) {
    const double step = 1.0 / sigma;  // z advances by this from one pixel edge to the next
    const double z_first = (first - 0.5 - centre) * step;
    const double z_last = z_first + count * step;
    // exp(-z^2/2) along equally spaced z by recurrence, three exponentials instead of one per
    // edge: the ratio of neighbours is exp(-step z - step^2/2), itself a geometric sequence.
    // Far out in the wings the recurrence would underflow to zero and stay there, so it is used
    // only while every edge is within 25 sigma.
    const bool recurrence = std::max(std::abs(z_first), std::abs(z_last)) < 25.0;
    double gauss = std::exp(-0.5 * z_first * z_first);
    double ratio = recurrence ? std::exp(-step * z_first - 0.5 * step * step) : 0.0;
    const double ratio_factor = recurrence ? std::exp(-step * step) : 0.0;
    double previous_cdf = 0.0, previous_pdf_z = 0.0, previous_pdf = 0.0;
    for (int k = 0; k <= count; ++k) {
      const double z = z_first + k * step;
      if (k > 0) {
        if (recurrence) {
          gauss *= ratio;
          ratio *= ratio_factor;
        } else {
          gauss = std::exp(-0.5 * z * z);
        }
      }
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

// Weighted cost of the model (x, y, flux, sigma, background) over the window and its
// Gauss-Newton normal equations, over the 15 distinct entries of the symmetric matrix. This
// loop is where the fit spends its time, so with SSE2 it runs four pixels at a time in float:
// rounding then moves a centroid by ~1e-7 px, against ~1e-2 px of noise. Sums are taken in
// double at the end.
#ifdef __SSE2__
double normalEquations(const WindowData& data, const Eigen::Matrix<double, 5, 1>& params, double noise_variance,
                       double inverse_gain, Eigen::Matrix<double, 5, 5>& normal, Eigen::Matrix<double, 5, 1>& gradient) {
  Profile px, py;
  px.compute(data.x0, data.width, params[0], params[3]);
  py.compute(data.y0, data.height, params[1], params[3]);
  alignas(16) float x_value[kMaxWindowPx] = {}, x_centre[kMaxWindowPx] = {}, x_sigma[kMaxWindowPx] = {};
  for (int i = 0; i < data.width; ++i) {
    x_value[i] = static_cast<float>(px.value[i]);
    x_centre[i] = static_cast<float>(params[2] * px.d_centre[i]);
    x_sigma[i] = static_cast<float>(params[2] * px.d_sigma[i]);
  }
  const __m128 flux = _mm_set1_ps(static_cast<float>(params[2])), offset = _mm_set1_ps(static_cast<float>(params[4]));
  const __m128 variance0 = _mm_set1_ps(static_cast<float>(noise_variance));
  const __m128 gain = _mm_set1_ps(static_cast<float>(inverse_gain)), zero = _mm_setzero_ps();
  // Accumulators: the 15 matrix entries (row-major upper triangle), 5 gradient entries, cost.
  __m128 sum[21];
  for (auto& s : sum) s = zero;
  for (int j = 0; j < data.height; ++j) {
    const __m128 y_value = _mm_set1_ps(static_cast<float>(py.value[j]));
    const __m128 y_centre = _mm_set1_ps(static_cast<float>(params[2] * py.d_centre[j]));
    const __m128 y_sigma = _mm_set1_ps(static_cast<float>(params[2] * py.d_sigma[j]));
    const float* values = &data.fit_value[j * data.stride];
    const float* masks = &data.fit_mask[j * data.stride];
    for (int i = 0; i < data.stride; i += 4) {
      const __m128 xv = _mm_load_ps(x_value + i);
      const __m128 shape = _mm_mul_ps(xv, y_value);
      const __m128 star = _mm_mul_ps(flux, shape);
      const __m128 residual = _mm_sub_ps(_mm_load_ps(values + i), _mm_add_ps(star, offset));
      // Weights from the model's own variance (shot noise of the star when the gain is known).
      const __m128 variance = _mm_add_ps(variance0, _mm_mul_ps(_mm_max_ps(star, zero), gain));
      const __m128 weight = _mm_div_ps(_mm_load_ps(masks + i), variance);
      const __m128 jac[5] = {_mm_mul_ps(_mm_load_ps(x_centre + i), y_value), _mm_mul_ps(xv, y_centre), shape,
                             _mm_add_ps(_mm_mul_ps(_mm_load_ps(x_sigma + i), y_value), _mm_mul_ps(xv, y_sigma)),
                             _mm_set1_ps(1.0f)};
      int entry = 0;
      for (int a = 0; a < 5; ++a) {
        const __m128 weighted = _mm_mul_ps(weight, jac[a]);
        for (int b = a; b < 5; ++b, ++entry) sum[entry] = _mm_add_ps(sum[entry], _mm_mul_ps(weighted, jac[b]));
      }
      const __m128 weighted_residual = _mm_mul_ps(weight, residual);
      for (int a = 0; a < 5; ++a) sum[15 + a] = _mm_add_ps(sum[15 + a], _mm_mul_ps(weighted_residual, jac[a]));
      sum[20] = _mm_add_ps(sum[20], _mm_mul_ps(weighted_residual, residual));
    }
  }
  double total[21];
  for (int k = 0; k < 21; ++k) {
    alignas(16) float lanes[4];
    _mm_store_ps(lanes, sum[k]);
    total[k] = double(lanes[0]) + double(lanes[1]) + double(lanes[2]) + double(lanes[3]);
  }
  int entry = 0;
  for (int a = 0; a < 5; ++a) {
    for (int b = a; b < 5; ++b, ++entry) normal(a, b) = normal(b, a) = total[entry];
    gradient[a] = total[15 + a];
  }
  return total[20];
}
#else
// Portable scalar form of the same.
double normalEquations(const WindowData& data, const Eigen::Matrix<double, 5, 1>& params, double noise_variance,
                       double inverse_gain, Eigen::Matrix<double, 5, 5>& normal, Eigen::Matrix<double, 5, 1>& gradient) {
  Profile px, py;
  px.compute(data.x0, data.width, params[0], params[3]);
  py.compute(data.y0, data.height, params[1], params[3]);
  const double flux = params[2], offset = params[4];
  double n00 = 0, n01 = 0, n02 = 0, n03 = 0, n04 = 0, n11 = 0, n12 = 0, n13 = 0, n14 = 0;
  double n22 = 0, n23 = 0, n24 = 0, n33 = 0, n34 = 0, n44 = 0;
  double g0 = 0, g1 = 0, g2 = 0, g3 = 0, g4 = 0, cost = 0;
  for (int j = 0; j < data.height; ++j) {
    const double y_value = py.value[j], y_centre = flux * py.d_centre[j], y_sigma = py.d_sigma[j];
    const double* values = &data.value[j * data.width];
    const bool* usable = &data.usable[j * data.width];
    for (int i = 0; i < data.width; ++i) {
      const double shape = px.value[i] * y_value;
      const double star = flux * shape;
      const double residual = values[i] - (star + offset);
      // Weights from the model's own variance (shot noise of the star when the gain is known).
      const double weight = usable[i] ? 1.0 / (noise_variance + std::max(star, 0.0) * inverse_gain) : 0.0;
      const double j0 = flux * px.d_centre[i] * y_value;
      const double j1 = px.value[i] * y_centre;
      const double j2 = shape;
      const double j3 = flux * (px.d_sigma[i] * y_value + px.value[i] * y_sigma);
      const double w0 = weight * j0, w1 = weight * j1, w2 = weight * j2, w3 = weight * j3;
      n00 += w0 * j0, n01 += w0 * j1, n02 += w0 * j2, n03 += w0 * j3, n04 += w0;
      n11 += w1 * j1, n12 += w1 * j2, n13 += w1 * j3, n14 += w1;
      n22 += w2 * j2, n23 += w2 * j3, n24 += w2;
      n33 += w3 * j3, n34 += w3;
      n44 += weight;
      const double wr = weight * residual;
      g0 += wr * j0, g1 += wr * j1, g2 += wr * j2, g3 += wr * j3, g4 += wr;
      cost += wr * residual;
    }
  }
  normal << n00, n01, n02, n03, n04, n01, n11, n12, n13, n14, n02, n12, n22, n23, n24, n03, n13, n23, n33, n34, n04,
      n14, n24, n34, n44;
  gradient << g0, g1, g2, g3, g4;
  return cost;
}

#endif

// A step this small (1e-3 px, 1 % in flux, 0.01 px in width) is the last one that matters: the
// fit converges quadratically, so after taking it the centroid is within ~1e-6 px of the
// optimum, far below its noise. Testing such steps against the cost instead would spend a
// dozen rejected steps on rounding, because the weights follow the model and the minimum is
// flat at that scale.
template <class Vector>
bool settled(const Vector& step, const Vector& p) {
  const int n = static_cast<int>(p.size());
  bool small = std::abs(step[n - 2]) < 1e-2;
  for (int k = 0; 3 * k + 2 < n - 2; ++k) {
    small = small && std::abs(step[3 * k]) < 1e-3 && std::abs(step[3 * k + 1]) < 1e-3 &&
            std::abs(step[3 * k + 2]) < 1e-2 * std::abs(p[3 * k + 2]);
  }
  return small;
}

// Levenberg-Marquardt over parameters laid out as (x, y, flux) per star, then the PSF width
// and the background offset; N is 5 for one star (fixed-size, the common case) or Dynamic.
// `evaluate(params, normal, gradient)` fills the normal equations and returns the cost, so
// that one pass over the pixels serves both the test of a step and the next step: most steps
// are accepted.
template <int N, class Evaluate>
Eigen::Matrix<double, N, 1> levenbergMarquardt(Eigen::Matrix<double, N, 1> p, int max_iterations, Evaluate evaluate) {
  using Vector = Eigen::Matrix<double, N, 1>;
  using Matrix = Eigen::Matrix<double, N, N>;
  const int width_index = static_cast<int>(p.size()) - 2;
  Matrix normal, trial_normal;
  Vector gradient, trial_gradient;
  double cost = evaluate(p, normal, gradient);
  double lambda = 1e-3;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    Matrix damped = normal;
    damped.diagonal() *= 1.0 + lambda;
    // The damped matrix is positive definite unless the model has no light in the window;
    // Cholesky is the cheap solve, LDLT the fallback for that edge.
    const Eigen::LLT<Matrix> cholesky(damped);
    const Vector step = cholesky.info() == Eigen::Success ? Vector(cholesky.solve(gradient))
                                                          : Vector(damped.ldlt().solve(gradient));
    Vector trial = p + step;
    trial[width_index] = std::clamp(trial[width_index], 0.3, 8.0);
    if (settled(step, p)) return trial;
    const double trial_cost = evaluate(trial, trial_normal, trial_gradient);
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
  return p;
}

}  // namespace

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
  const double inverse_gain = in.gain_e_per_adu > 0 ? 1.0 / in.gain_e_per_adu : 0.0;
  p = levenbergMarquardt<5>(p, 30, [&](const Eigen::Matrix<double, 5, 1>& params, Eigen::Matrix<double, 5, 5>& normal,
                                       Eigen::Matrix<double, 5, 1>& gradient) {
    return normalEquations(data, params, noise_variance, inverse_gain, normal, gradient);
  });
  if (!(p[2] > 0.0) || !std::isfinite(p[0]) || !std::isfinite(p[1])) return start;
  // A star centred off the detector (only its wing is on it) is not a usable measurement.
  const bool on_image = p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= in.image_width - 0.5 && p[1] <= in.image_height - 0.5;
  if (!on_image) return {};
  const bool in_window = p[0] >= w.x0 - 0.5 && p[0] <= w.x0 + w.width - 0.5 && p[1] >= w.y0 - 0.5 &&
                         p[1] <= w.y0 + w.height - 0.5;
  if (!in_window) return start;
  return {p[0], p[1], p[2], p[3], true};
}

namespace {

constexpr int kMaxStarsTogether = 4;

// Cost and normal equations of the several-star model; parameters are (x, y, flux) per star,
// then the shared width and background offset. Blends are a few per frame, so this is the
// plain form.
double jointNormalEquations(const WindowData& data, const Eigen::VectorXd& params, int stars, double noise_variance,
                            double inverse_gain, Eigen::MatrixXd& normal, Eigen::VectorXd& gradient) {
  const int n = static_cast<int>(params.size());
  const double sigma = params[n - 2], offset = params[n - 1];
  std::array<Profile, kMaxStarsTogether> px, py;
  for (int k = 0; k < stars; ++k) {
    px[k].compute(data.x0, data.width, params[3 * k], sigma);
    py[k].compute(data.y0, data.height, params[3 * k + 1], sigma);
  }
  normal.setZero(n, n);
  gradient.setZero(n);
  Eigen::VectorXd jac(n);
  double cost = 0.0;
  for (int j = 0; j < data.height; ++j) {
    for (int i = 0; i < data.width; ++i) {
      if (!data.usable[j * data.width + i]) continue;
      jac.setZero();
      double star = 0.0;
      for (int k = 0; k < stars; ++k) {
        const double flux = params[3 * k + 2];
        const double shape = px[k].value[i] * py[k].value[j];
        star += flux * shape;
        jac[3 * k] = flux * px[k].d_centre[i] * py[k].value[j];
        jac[3 * k + 1] = flux * px[k].value[i] * py[k].d_centre[j];
        jac[3 * k + 2] = shape;
        jac[n - 2] += flux * (px[k].d_sigma[i] * py[k].value[j] + px[k].value[i] * py[k].d_sigma[j]);
      }
      jac[n - 1] = 1.0;
      const double residual = data.value[j * data.width + i] - (star + offset);
      const double weight = 1.0 / (noise_variance + std::max(star, 0.0) * inverse_gain);
      cost += weight * residual * residual;
      normal.noalias() += weight * jac * jac.transpose();
      gradient.noalias() += (weight * residual) * jac;
    }
  }
  return cost;
}

bool heldApart(const Eigen::VectorXd& p, int stars, const WindowData& data, const CentroidInput& in) {
  for (int k = 0; k < stars; ++k) {
    const double x = p[3 * k], y = p[3 * k + 1];
    if (!(p[3 * k + 2] > 0.0) || !std::isfinite(x) || !std::isfinite(y)) return false;
    if (x < data.x0 - 0.5 || x > data.x0 + data.width - 0.5 || y < data.y0 - 0.5 || y > data.y0 + data.height - 0.5) {
      return false;
    }
    if (x < -0.5 || y < -0.5 || x > in.image_width - 0.5 || y > in.image_height - 0.5) return false;
    // Closer than one PSF width the two are one spot to this data: say so rather than guess.
    for (int other = 0; other < k; ++other) {
      if (std::hypot(x - p[3 * other], y - p[3 * other + 1]) < p[3 * stars]) return false;
    }
  }
  return true;
}

}  // namespace

std::vector<CentroidResult> gaussianFitTogether(const CentroidInput& in, const std::vector<StarGuess>& guesses) {
  const int stars = static_cast<int>(guesses.size());
  WindowData data;
  if (stars < 1 || stars > kMaxStarsTogether || !prepare(in, data)) return {};
  const int n = 3 * stars + 2;
  Eigen::VectorXd p(n);
  for (int k = 0; k < stars; ++k) p.segment<3>(3 * k) << guesses[k].x, guesses[k].y, guesses[k].flux;
  p[n - 2] = in.psf_sigma_px;
  p[n - 1] = 0.0;
  const double noise_variance = std::max(in.noise * in.noise, 1e-6);
  const double inverse_gain = in.gain_e_per_adu > 0 ? 1.0 / in.gain_e_per_adu : 0.0;
  p = levenbergMarquardt<Eigen::Dynamic>(p, 50, [&](const Eigen::VectorXd& params, Eigen::MatrixXd& normal,
                                                   Eigen::VectorXd& gradient) {
    return jointNormalEquations(data, params, stars, noise_variance, inverse_gain, normal, gradient);
  });
  if (!heldApart(p, stars, data, in)) return {};
  std::vector<CentroidResult> results;
  for (int k = 0; k < stars; ++k) results.push_back({p[3 * k], p[3 * k + 1], p[3 * k + 2], p[n - 2], true});
  return results;
}

}  // namespace starcal::detail
