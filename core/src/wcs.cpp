#include "starcal/wcs.hpp"

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

#include "starcal/files.hpp"

namespace starcal {
namespace {

constexpr int kCardLength = 80;
constexpr std::size_t kFitsBlock = 2880;

std::string card(const std::string& key, const std::string& value, const std::string& comment = "") {
  char text[kCardLength + 1];
  // Fixed format: strings open in column 11, other values end in column 30.
  const char* format = value.front() == '\'' ? "%-8.8s= %-20s%s%s" : "%-8.8s= %20s%s%s";
  std::snprintf(text, sizeof text, format, key.c_str(), value.c_str(), comment.empty() ? "" : " / ", comment.c_str());
  std::string out = text;
  out.resize(kCardLength, ' ');
  return out;
}
std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.15G", value);
  std::string s = text;
  if (s.find_first_of(".E") == std::string::npos) s += ".0";
  return s;
}
std::string integer(long value) { return std::to_string(value); }
std::string quoted(const std::string& text) {
  std::string padded = text;
  if (padded.size() < 8) padded.resize(8, ' ');
  return "'" + padded + "'";
}

struct Term {
  int p, q;
  double coefficient;
};

// Corrections as polynomials of the offsets they apply to (pixels from the principal point):
// least squares over the given points, the order raised until the worst point is within
// 0.002 px.
void fitSipPolynomials(const std::vector<Eigen::Vector2d>& offsets, const std::vector<Eigen::Vector2d>& corrections, double scale,
                       std::vector<Term>& a, std::vector<Term>& b, int& order) {
  // Each grid point's powers, computed once for all the orders tried: std::pow in the design
  // matrix was a fifth of a whole run's CPU.
  std::vector<std::array<double, 10>> x_powers(offsets.size()), y_powers(offsets.size());
  for (std::size_t k = 0; k < offsets.size(); ++k) {
    const Eigen::Vector2d n = offsets[k] / scale;
    for (int e = 0; e <= 9; ++e) {
      x_powers[k][e] = std::pow(n.x(), e);
      y_powers[k][e] = std::pow(n.y(), e);
    }
  }
  for (order = 3; order <= 9; order += 2) {
    std::vector<std::pair<int, int>> powers;
    for (int total = 2; total <= order; ++total) {
      for (int p = total; p >= 0; --p) powers.push_back({p, total - p});
    }
    Eigen::MatrixXd design(offsets.size(), powers.size());
    Eigen::VectorXd du(offsets.size()), dv(offsets.size());
    for (std::size_t k = 0; k < offsets.size(); ++k) {
      const auto& x_power = x_powers[k];
      const auto& y_power = y_powers[k];
      for (std::size_t t = 0; t < powers.size(); ++t) design(k, t) = x_power[powers[t].first] * y_power[powers[t].second];
      du[k] = corrections[k].x();
      dv[k] = corrections[k].y();
    }
    const auto qr = design.colPivHouseholderQr();
    const Eigen::VectorXd cu = qr.solve(du), cv = qr.solve(dv);
    const double worst = std::max((design * cu - du).cwiseAbs().maxCoeff(), (design * cv - dv).cwiseAbs().maxCoeff());
    a.clear();
    b.clear();
    for (std::size_t t = 0; t < powers.size(); ++t) {
      const double unscale = std::pow(scale, -(powers[t].first + powers[t].second));
      a.push_back({powers[t].first, powers[t].second, cu[t] * unscale});
      b.push_back({powers[t].first, powers[t].second, cv[t] * unscale});
    }
    if (worst < 0.002) return;
  }
  order = 9;
}

// The detector's grid of distorted pixels and, for each, its ideal (undistorted) pixel: both as
// offsets from the principal point in pixel axes (a mirror image's x runs as its pixels do).
struct SipGrid {
  std::vector<Eigen::Vector2d> distorted, ideal;
  std::vector<Eigen::Vector2d> to_ideal;  // ideal minus distorted
  double scale = 1.0;                      // conditioning: half the diagonal
};
SipGrid sipGrid(const CameraModel& camera) {
  const Eigen::Vector2d centre_px = pixelFromMm(camera, {camera.cx_mm, camera.cy_mm});
  SipGrid grid;
  grid.scale = 0.5 * std::hypot(camera.width_px, camera.height_px);
  constexpr int kGrid = 41;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Eigen::Vector2d pixel(-0.5 + camera.width_px * i / (kGrid - 1.0), -0.5 + camera.height_px * j / (kGrid - 1.0));
      const Eigen::Vector2d distorted_mm = principalMmFromPixel(camera, pixel);
      Eigen::Vector2d to_ideal = (idealFromDistorted(camera, distorted_mm) - distorted_mm) / camera.pitch_mm;
      to_ideal.x() *= camera.parity;
      grid.distorted.push_back(pixel - centre_px);
      grid.to_ideal.push_back(to_ideal);
      grid.ideal.push_back(grid.distorted.back() + to_ideal);
    }
  }
  return grid;
}

// Undistorted minus distorted pixel offsets, as polynomials of the distorted offsets (u, v).
void fitForwardSip(const SipGrid& grid, std::vector<Term>& a, std::vector<Term>& b, int& order) {
  fitSipPolynomials(grid.distorted, grid.to_ideal, grid.scale, a, b, order);
}

// Distorted minus undistorted offsets as polynomials of the undistorted ones (U, V): exactly
// U * (k1 R^2 + k2 R^4 + k3 R^6), with k in pixel units; binomial expansion of R^2k.
void reverseSip(const CameraModel& camera, std::vector<Term>& ap, std::vector<Term>& bp, int& order) {
  const double p2 = camera.pitch_mm * camera.pitch_mm;
  const double k[3] = {camera.q1 * p2, camera.q2 * p2 * p2, camera.q3 * p2 * p2 * p2};
  order = camera.q3 != 0.0 ? 7 : camera.q2 != 0.0 ? 5 : 3;
  for (int power = 1; power <= 3; ++power) {
    if (k[power - 1] == 0.0) continue;
    double binomial = 1.0;
    for (int j = 0; j <= power; ++j) {  // R^(2 power) = sum C(power, j) U^(2j) V^(2(power - j))
      if (j > 0) binomial = binomial * (power - j + 1) / j;
      ap.push_back({2 * j + 1, 2 * (power - j), k[power - 1] * binomial});
      bp.push_back({2 * j, 2 * (power - j) + 1, k[power - 1] * binomial});
    }
  }
}

void appendPolynomial(std::string& out, const std::string& name, int order, const std::vector<Term>& terms) {
  out += card(name + "_ORDER", integer(order), "SIP polynomial order");
  for (const Term& t : terms) {
    if (t.coefficient != 0.0) out += card(name + "_" + std::to_string(t.p) + "_" + std::to_string(t.q), number(t.coefficient));
  }
}

}  // namespace

std::string tanSipHeader(const CameraModel& camera, const Attitude& attitude) {
  const Eigen::Matrix3d r = cameraFromInertial(attitude);
  const Eigen::Vector3d boresight = r.row(2).transpose();
  double ra0 = 0.0, dec0 = 0.0;
  raDecFromUnitVector(boresight, ra0, dec0);
  const double a0 = ra0 * kDegToRad, d0 = dec0 * kDegToRad;
  const Eigen::Vector3d east(-std::sin(a0), std::cos(a0), 0.0);
  const Eigen::Vector3d north(-std::sin(d0) * std::cos(a0), -std::sin(d0) * std::sin(a0), std::cos(d0));
  // Camera x, y in the tangent plane's east/north: ideal pixel offsets = -(f/pitch) A (xi, eta).
  Eigen::Matrix2d a;
  a << r.row(0).dot(east), r.row(0).dot(north), r.row(1).dot(east), r.row(1).dot(north);
  Eigen::Matrix2d cd = -(camera.pitch_mm / camera.focal_mm) * kRadToDeg * a.inverse();
  cd.col(0) *= camera.parity;  // a mirror image's pixel x runs against the camera's
  const Eigen::Vector2d crpix = pixelFromMm(camera, {camera.cx_mm, camera.cy_mm}) + Eigen::Vector2d(1.0, 1.0);
  const bool radial = camera.distortion_model == DistortionModel::kRadial;
  bool distorted = camera.q1 != 0.0 || camera.q2 != 0.0 || camera.q3 != 0.0;
  for (CameraParameter p : parametersOfModel(camera.distortion_model)) {
    distorted = distorted || (groupOf(p) == ParameterGroup::kDistortion && parameterValue(camera, p) != 0.0);
  }

  std::string out;
  out += card("SIMPLE", "T");
  out += card("BITPIX", "8");
  out += card("NAXIS", "0", "header only: the world coordinates of an image");
  out += card("WCSAXES", "2");
  // A fisheye's ideal point is the zenithal equidistant projection's (ARC, f theta), as a pinhole's
  // is the gnomonic's (TAN, f tan(theta)): the same CD matrix and SIP grid serve both.
  const std::string projection = isPinhole(camera.distortion_model) ? "TAN" : "ARC";
  out += card("CTYPE1", quoted("RA---" + projection + (distorted ? "-SIP" : "")));
  out += card("CTYPE2", quoted("DEC--" + projection + (distorted ? "-SIP" : "")));
  out += card("CUNIT1", quoted("deg"));
  out += card("CUNIT2", quoted("deg"));
  out += card("RADESYS", quoted("FK5"));
  out += card("EQUINOX", number(2000.0), "catalog positions are J2000");
  out += card("LONPOLE", number(180.0));
  out += card("CRVAL1", number(ra0), "RA of the principal point (deg)");
  out += card("CRVAL2", number(dec0), "Dec of the principal point (deg)");
  out += card("CRPIX1", number(crpix.x()), "principal point, 1-based");
  out += card("CRPIX2", number(crpix.y()));
  out += card("CD1_1", number(cd(0, 0)));
  out += card("CD1_2", number(cd(0, 1)));
  out += card("CD2_1", number(cd(1, 0)));
  out += card("CD2_2", number(cd(1, 1)));
  out += card("IMAGEW", integer(camera.width_px));
  out += card("IMAGEH", integer(camera.height_px));
  if (distorted) {
    std::vector<Term> terms_a, terms_b, terms_ap, terms_bp;
    int order = 0, reverse_order = 0;
    const SipGrid grid = sipGrid(camera);
    fitForwardSip(grid, terms_a, terms_b, order);
    if (radial && camera.parity > 0) {
      reverseSip(camera, terms_ap, terms_bp, reverse_order);
    } else {  // no closed form: distorted minus undistorted fitted as polynomials of the undistorted
      std::vector<Eigen::Vector2d> corrections;
      for (const Eigen::Vector2d& to_ideal : grid.to_ideal) corrections.push_back(-to_ideal);
      fitSipPolynomials(grid.ideal, corrections, grid.scale, terms_ap, terms_bp, reverse_order);
    }
    appendPolynomial(out, "A", order, terms_a);
    appendPolynomial(out, "B", order, terms_b);
    appendPolynomial(out, "AP", reverse_order, terms_ap);
    appendPolynomial(out, "BP", reverse_order, terms_bp);
  }
  std::string end = "END";
  end.resize(kCardLength, ' ');
  return out + end;
}

void writeWcsFile(const std::string& path, const CameraModel& camera, const Attitude& attitude,
                  Durability durability) {
  std::string header = tanSipHeader(camera, attitude);
  header.resize((header.size() + kFitsBlock - 1) / kFitsBlock * kFitsBlock, ' ');
  writeFileAtomically(path, header, durability);
}

}  // namespace starcal
