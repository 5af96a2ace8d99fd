#include "streaks.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "starcal/attitude.hpp"

namespace starcal::detail {
namespace {

constexpr double kSharpestOpticalWidthPx = 0.5;  // between a track's <= 0.45 and a PSF's >= 0.6
constexpr double kTrackPieceWidthPx = 0.4;
constexpr int kFewestStreaksToJudge = 5;

double gaussianPdf(double z) { return 0.3989422804014327 * std::exp(-0.5 * z * z); }

// The swept PSF over the window: its value and derivatives for each pixel.
struct SweptModel {
  std::vector<double> value, d_x, d_y, d_length, d_angle;
  void evaluate(const WindowData& data, double sigma, double x, double y, double length, double angle, int points) {
    const std::size_t n = static_cast<std::size_t>(data.width) * data.height;
    for (auto* v : {&value, &d_x, &d_y, &d_length, &d_angle}) v->assign(n, 0.0);
    std::vector<double> fx(data.width), gx(data.width), fy(data.height), gy(data.height);
    const double c = std::cos(angle), s = std::sin(angle);
    for (int k = 0; k < points; ++k) {
      const double u = points > 1 ? static_cast<double>(k) / (points - 1) - 0.5 : 0.0;
      const double px = x + u * length * c, py = y + u * length * s;
      profile(data.x0, data.width, px, sigma, fx, gx);
      profile(data.y0, data.height, py, sigma, fy, gy);
      for (int j = 0; j < data.height; ++j) {
        for (int i = 0; i < data.width; ++i) {
          const std::size_t p = static_cast<std::size_t>(j) * data.width + i;
          const double f = fx[i] * fy[j], along_x = gx[i] * fy[j], along_y = fx[i] * gy[j];
          value[p] += f;
          d_x[p] += along_x;
          d_y[p] += along_y;
          d_length[p] += u * (c * along_x + s * along_y);
          d_angle[p] += u * length * (-s * along_x + c * along_y);
        }
      }
    }
    for (auto* v : {&value, &d_x, &d_y, &d_length, &d_angle}) {
      for (double& e : *v) e /= points;
    }
  }
  // Pixel fractions of a 1-D Gaussian at `centre` and their derivatives with respect to it.
  static void profile(int first, int count, double centre, double sigma, std::vector<double>& f, std::vector<double>& g) {
    for (int k = 0; k < count; ++k) {
      const double lower = (first + k - 0.5 - centre) / sigma, upper = (first + k + 0.5 - centre) / sigma;
      f[k] = 0.5 * (std::erf(upper * 0.7071067811865476) - std::erf(lower * 0.7071067811865476));
      g[k] = (gaussianPdf(lower) - gaussianPdf(upper)) / sigma;
    }
  }
};

}  // namespace

Shape shapeOf(const std::vector<ShapePixel>& pixels) {
  double sum = 0.0, sx = 0.0, sy = 0.0;
  for (const ShapePixel& p : pixels) {
    if (p.light <= 0.0) continue;
    sum += p.light;
    sx += p.light * p.x;
    sy += p.light * p.y;
  }
  Shape shape;
  if (sum <= 0.0) return shape;
  shape.x = sx / sum;
  shape.y = sy / sum;
  double xx = 0.0, yy = 0.0, xy = 0.0;
  for (const ShapePixel& p : pixels) {
    if (p.light <= 0.0) continue;
    const double dx = p.x - shape.x, dy = p.y - shape.y;
    xx += p.light * dx * dx;
    yy += p.light * dy * dy;
    xy += p.light * dx * dy;
  }
  xx /= sum;
  yy /= sum;
  xy /= sum;
  const double mean = 0.5 * (xx + yy), spread = std::sqrt(0.25 * (xx - yy) * (xx - yy) + xy * xy);
  shape.major_px = std::sqrt(mean + spread);
  shape.minor_px = std::sqrt(std::max(0.0, mean - spread));
  shape.angle_rad = 0.5 * std::atan2(2.0 * xy, xx - yy);
  shape.measured = true;
  return shape;
}

bool isSharperThanOptics(const Shape& shape) {
  if (!shape.measured || shape.minor_px >= kSharpestOpticalWidthPx) return false;
  return shape.major_px < kSharpestOpticalWidthPx || shape.major_px >= 2.0 * shape.minor_px;
}

bool isPieceOfTrack(const Shape& shape) {
  return shape.measured && shape.minor_px < kTrackPieceWidthPx && shape.major_px >= 4.0 * shape.minor_px;
}

std::optional<Streak> frameStreak(const std::vector<Shape>& bright_spots, double psf_sigma_px) {
  std::vector<double> lengths;
  double c2 = 0.0, s2 = 0.0;
  for (const Shape& shape : bright_spots) {
    if (!shape.measured) continue;
    // Along the streak the variance is the PSF's plus a uniform segment's, L^2 / 12.
    const double length = std::sqrt(12.0 * std::max(0.0, shape.major_px * shape.major_px - shape.minor_px * shape.minor_px));
    lengths.push_back(length);
    c2 += length * std::cos(2.0 * shape.angle_rad);
    s2 += length * std::sin(2.0 * shape.angle_rad);
  }
  if (static_cast<int>(lengths.size()) < kFewestStreaksToJudge) return std::nullopt;
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  const double median = lengths[lengths.size() / 2];
  if (median < 2.0 * psf_sigma_px) return std::nullopt;
  return Streak{median, 0.5 * std::atan2(s2, c2)};
}

StreakFit fitStreak(const WindowData& data, double sigma, double x, double y, const Streak& start, bool free_shape) {
  StreakFit fit;
  // Points along the segment half a PSF width apart: the sum of Gaussians is then smooth to 1e-3.
  const int points = std::max(2, static_cast<int>(std::ceil(1.5 * start.length_px / (0.5 * sigma)))) + 1;
  Eigen::VectorXd p(5);
  p << x, y, 0.0, start.length_px, start.angle_rad;
  const int free = free_shape ? 5 : 3;
  SweptModel model;
  auto chi2_and_flux = [&](const Eigen::VectorXd& q, double& flux) {
    model.evaluate(data, sigma, q[0], q[1], q[3], q[4], points);
    double mm = 0.0, md = 0.0;
    for (std::size_t i = 0; i < model.value.size(); ++i) {
      if (!data.usable[i]) continue;
      mm += model.value[i] * model.value[i];
      md += model.value[i] * data.value[i];
    }
    flux = mm > 0.0 ? md / mm : 0.0;
    double chi2 = 0.0;
    for (std::size_t i = 0; i < model.value.size(); ++i) {
      if (data.usable[i]) chi2 += std::pow(data.value[i] - flux * model.value[i], 2);
    }
    return chi2;
  };
  double chi2 = chi2_and_flux(p, p[2]);
  double lambda = 1e-3;
  for (int iteration = 0; iteration < 40; ++iteration) {
    Eigen::MatrixXd normal = Eigen::MatrixXd::Zero(free, free);
    Eigen::VectorXd gradient = Eigen::VectorXd::Zero(free);
    for (std::size_t i = 0; i < model.value.size(); ++i) {
      if (!data.usable[i]) continue;
      Eigen::VectorXd row(5);
      row << p[2] * model.d_x[i], p[2] * model.d_y[i], model.value[i], p[2] * model.d_length[i], p[2] * model.d_angle[i];
      const double residual = data.value[i] - p[2] * model.value[i];
      normal += row.head(free) * row.head(free).transpose();
      gradient += row.head(free) * residual;
    }
    Eigen::MatrixXd damped = normal;
    damped.diagonal() *= 1.0 + lambda;
    const Eigen::VectorXd step = damped.ldlt().solve(gradient);
    Eigen::VectorXd trial = p;
    trial.head(free) += step;
    trial[3] = std::max(0.0, trial[3]);
    double trial_flux = 0.0;
    const double trial_chi2 = chi2_and_flux(trial, trial_flux);
    if (trial_chi2 <= chi2) {
      trial[2] = trial_flux;
      p = trial;
      chi2 = trial_chi2;
      lambda = std::max(1e-6, lambda * 0.3);
      if (std::abs(step[0]) < 1e-4 && std::abs(step[1]) < 1e-4) break;
    } else {
      model.evaluate(data, sigma, p[0], p[1], p[3], p[4], points);  // back to the accepted point
      lambda *= 10.0;
      if (lambda > 1e6) break;
    }
  }
  fit.x = p[0];
  fit.y = p[1];
  fit.flux = p[2];
  fit.length_px = p[3];
  fit.angle_rad = std::remainder(p[4], kPi);
  fit.ok = fit.flux > 0.0 && insideWindow(data, fit.x, fit.y) && std::isfinite(fit.x) && std::isfinite(fit.y);
  return fit;
}

}  // namespace starcal::detail
