#include "starcal/camera.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "starcal/attitude.hpp"
#include "starcal/error.hpp"

namespace starcal {

const char* distortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kBrownConrady: return "brown_conrady";
    case DistortionModel::kFisheye: return "fisheye";
    case DistortionModel::kRadial: break;
  }
  return "radial";
}

std::optional<DistortionModel> distortionModelFromName(const std::string& name) {
  if (name == "radial") return DistortionModel::kRadial;
  if (name == "brown_conrady") return DistortionModel::kBrownConrady;
  if (name == "fisheye") return DistortionModel::kFisheye;
  return std::nullopt;
}

const char* parameterName(CameraParameter p) { return kCameraParameters[indexOf(p)].name; }

std::vector<std::string> parameterNames(const std::vector<CameraParameter>& parameters) {
  std::vector<std::string> names;
  for (CameraParameter p : parameters) names.emplace_back(parameterName(p));
  return names;
}

std::optional<CameraParameter> parameterFromName(const std::string& name) {
  for (const CameraParameterInfo& info : kCameraParameters) {
    if (name == info.short_name || name == info.name) return info.parameter;
  }
  return std::nullopt;
}

CameraParameterSet parameterSetFromNames(const std::vector<std::string>& names) {
  CameraParameterSet set;
  for (const std::string& name : names) {
    const auto parameter = parameterFromName(name);
    if (!parameter) {
      std::string known;
      for (const CameraParameterInfo& info : kCameraParameters) known += (known.empty() ? "" : ", ") + std::string(info.short_name);
      throw UsageError("'" + name + "' is not a camera parameter (" + known + ")");
    }
    set.add(*parameter);
  }
  return set;
}

std::vector<std::string> splitCommaList(const std::string& text) {
  std::vector<std::string> items;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    if (end > start) items.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return items;
}

namespace {

// The fisheye's k1-k4, which share their names (and parameters) with Brown-Conrady's; a const or
// a mutable pointer as the camera is.
template <class Camera>
auto fisheyeTerm(Camera& camera, CameraParameter p) -> decltype(&camera.fisheye.k1) {
  if (camera.distortion_model != DistortionModel::kFisheye) return nullptr;
  switch (p) {
    case CameraParameter::kK1: return &camera.fisheye.k1;
    case CameraParameter::kK2: return &camera.fisheye.k2;
    case CameraParameter::kK3: return &camera.fisheye.k3;
    case CameraParameter::kK4: return &camera.fisheye.k4;
    default: return nullptr;
  }
}

}  // namespace

double parameterValue(const CameraModel& camera, CameraParameter p) {
  if (const double* term = fisheyeTerm(camera, p)) return *term;
  switch (p) {
    case CameraParameter::kFocal: return camera.focal_mm;
    case CameraParameter::kCx: return camera.cx_mm;
    case CameraParameter::kCy: return camera.cy_mm;
    case CameraParameter::kQ1: return camera.q1;
    case CameraParameter::kQ2: return camera.q2;
    case CameraParameter::kQ3: return camera.q3;
    case CameraParameter::kK1: return camera.brown.k1;
    case CameraParameter::kK2: return camera.brown.k2;
    case CameraParameter::kK3: return camera.brown.k3;
    case CameraParameter::kK4: return camera.brown.k4;
    case CameraParameter::kK5: return camera.brown.k5;
    case CameraParameter::kK6: return camera.brown.k6;
    case CameraParameter::kP1: return camera.brown.p1;
    case CameraParameter::kP2: return camera.brown.p2;
    case CameraParameter::kS1: return camera.brown.s1;
    case CameraParameter::kS2: return camera.brown.s2;
    case CameraParameter::kS3: return camera.brown.s3;
    case CameraParameter::kS4: return camera.brown.s4;
  }
  return 0.0;
}

void setParameter(CameraModel& camera, CameraParameter p, double value) {
  if (double* term = fisheyeTerm(camera, p)) {
    *term = value;
    return;
  }
  switch (p) {
    case CameraParameter::kFocal: camera.focal_mm = value; break;
    case CameraParameter::kCx: camera.cx_mm = value; break;
    case CameraParameter::kCy: camera.cy_mm = value; break;
    case CameraParameter::kQ1: camera.q1 = value; break;
    case CameraParameter::kQ2: camera.q2 = value; break;
    case CameraParameter::kQ3: camera.q3 = value; break;
    case CameraParameter::kK1: camera.brown.k1 = value; break;
    case CameraParameter::kK2: camera.brown.k2 = value; break;
    case CameraParameter::kK3: camera.brown.k3 = value; break;
    case CameraParameter::kK4: camera.brown.k4 = value; break;
    case CameraParameter::kK5: camera.brown.k5 = value; break;
    case CameraParameter::kK6: camera.brown.k6 = value; break;
    case CameraParameter::kP1: camera.brown.p1 = value; break;
    case CameraParameter::kP2: camera.brown.p2 = value; break;
    case CameraParameter::kS1: camera.brown.s1 = value; break;
    case CameraParameter::kS2: camera.brown.s2 = value; break;
    case CameraParameter::kS3: camera.brown.s3 = value; break;
    case CameraParameter::kS4: camera.brown.s4 = value; break;
  }
}

namespace {

Eigen::Vector2d detectorCentrePx(const CameraModel& camera) {
  return {0.5 * (camera.width_px - 1), 0.5 * (camera.height_px - 1)};
}

// The radial factor's coefficients in r (mm): the radial model's q1-q3; the fisheye's theta_d /
// theta with q_i = k_i / f^(2i), and a fourth term (0 for the radial model, which leaves its sums
// bit for bit what they were: x + r2 * 0 is x).
struct RadialPolynomial {
  double c1, c2, c3, c4;
};
RadialPolynomial radialPolynomial(const CameraModel& c) {
  if (c.distortion_model != DistortionModel::kFisheye) return {c.q1, c.q2, c.q3, 0.0};
  const double f2 = 1.0 / (c.focal_mm * c.focal_mm);
  return {c.fisheye.k1 * f2, c.fisheye.k2 * f2 * f2, c.fisheye.k3 * f2 * f2 * f2, c.fisheye.k4 * f2 * f2 * f2 * f2};
}

// d/dr of r * factor(r^2).
double radialMappingSlope(const CameraModel& c, double r) {
  const double r2 = r * r;
  const RadialPolynomial k = radialPolynomial(c);
  return 1.0 + r2 * (3.0 * k.c1 + r2 * (5.0 * k.c2 + r2 * (7.0 * k.c3 + r2 * 9.0 * k.c4)));
}

double detectorCornerRadiusMm(const CameraModel& camera) {
  const double half_w = 0.5 * camera.width_px * camera.pitch_mm;
  const double half_h = 0.5 * camera.height_px * camera.pitch_mm;
  const double dx = half_w + std::abs(camera.cx_mm);
  const double dy = half_h + std::abs(camera.cy_mm);
  return std::hypot(dx, dy);
}

}  // namespace

Eigen::Vector2d mmFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  return (pixel - detectorCentrePx(camera)) * camera.pitch_mm;
}

Eigen::Vector2d pixelFromMm(const CameraModel& camera, const Eigen::Vector2d& mm) {
  return mm / camera.pitch_mm + detectorCentrePx(camera);
}

double radialDistortionFactor(const CameraModel& c, double r2) {
  const RadialPolynomial k = radialPolynomial(c);
  return 1.0 + r2 * (k.c1 + r2 * (k.c2 + r2 * (k.c3 + r2 * k.c4)));
}

CameraModel withDistortionModel(const CameraModel& camera, DistortionModel model) {
  if (camera.distortion_model == model) return camera;
  if (!isPinhole(model) || !isPinhole(camera.distortion_model)) {
    throw InputError(std::string("a ") + distortionModelName(camera.distortion_model) + " camera has no " + distortionModelName(model) +
                     " form: a pinhole lens (f tan(theta)) and a fisheye (f theta) image the sky differently");
  }
  CameraModel out = camera;
  out.distortion_model = model;
  const double f2 = camera.focal_mm * camera.focal_mm;
  if (model == DistortionModel::kBrownConrady) {
    out.brown = BrownConrady{};
    out.brown.k1 = camera.q1 * f2;
    out.brown.k2 = camera.q2 * f2 * f2;
    out.brown.k3 = camera.q3 * f2 * f2 * f2;
    out.q1 = out.q2 = out.q3 = 0.0;
  } else {
    out.q1 = camera.brown.k1 / f2;
    out.q2 = camera.brown.k2 / (f2 * f2);
    out.q3 = camera.brown.k3 / (f2 * f2 * f2);
    out.brown = BrownConrady{};
  }
  return out;
}

CameraInPixels cameraInPixels(const CameraModel& camera) {
  const Eigen::Vector2d principal = pixelFromMm(camera, Eigen::Vector2d(camera.cx_mm, camera.cy_mm));
  const double focal_px = camera.focal_mm / camera.pitch_mm;
  if (camera.distortion_model == DistortionModel::kFisheye) {
    const Fisheye& d = camera.fisheye;
    CameraInPixels out{focal_px, principal.x(), principal.y(), d.k1, d.k2, d.k3};
    out.k4 = d.k4;
    return out;
  }
  if (camera.distortion_model == DistortionModel::kBrownConrady) {
    const BrownConrady& d = camera.brown;
    return {focal_px, principal.x(), principal.y(), d.k1, d.k2, d.k3, d.p1, d.p2};
  }
  const double f2 = camera.focal_mm * camera.focal_mm;
  return {focal_px, principal.x(), principal.y(), camera.q1 * f2, camera.q2 * f2 * f2, camera.q3 * f2 * f2 * f2};
}

std::string describeInPixels(const CameraModel& camera) {
  const CameraInPixels px = cameraInPixels(camera);
  char text[256];
  const bool radial = camera.distortion_model == DistortionModel::kRadial;
  if (camera.pitch_known && !radial) {  // Brown-Conrady's terms are dimensionless: no mm form
    std::snprintf(text, sizeof text, "f %.1f px (%.5f mm)  principal point (%.1f, %.1f) px (%+.5f, %+.5f mm)  k1 %+.4g", px.focal_px,
                  camera.focal_mm, px.principal_x_px, px.principal_y_px, camera.cx_mm, camera.cy_mm, px.k1);
  } else if (camera.pitch_known) {
    std::snprintf(text, sizeof text, "f %.1f px (%.5f mm)  principal point (%.1f, %.1f) px (%+.5f, %+.5f mm)  k1 %+.4g (q1 %.4e mm^-2)",
                  px.focal_px, camera.focal_mm, px.principal_x_px, px.principal_y_px, camera.cx_mm, camera.cy_mm, px.k1, camera.q1);
  } else {
    std::snprintf(text, sizeof text, "f %.1f px  principal point (%.1f, %.1f) px  k1 %+.4g", px.focal_px, px.principal_x_px,
                  px.principal_y_px, px.k1);
  }
  std::string out = text;
  if (camera.distortion_model == DistortionModel::kFisheye) {
    std::snprintf(text, sizeof text, "  k2 %+.3g (fisheye)", px.k2);
    out += text;
  } else if (!radial) {
    std::snprintf(text, sizeof text, "  p1 %+.3g  p2 %+.3g (Brown-Conrady)", px.p1, px.p2);
    out += text;
  }
  if (camera.parity < 0) out += "  mirror image";
  return out;
}

BrownConradyPoint brownConradyAt(const BrownConrady& d, const Eigen::Vector2d& n) {
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y, r4 = r2 * r2;
  const double numerator = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const double denominator = 1.0 + r2 * (d.k4 + r2 * (d.k5 + r2 * d.k6));
  const double ratio = numerator / denominator;
  // d(ratio)/d(r^2)
  const double slope = ((d.k1 + r2 * (2.0 * d.k2 + 3.0 * r2 * d.k3)) * denominator -
                        numerator * (d.k4 + r2 * (2.0 * d.k5 + 3.0 * r2 * d.k6))) /
                       (denominator * denominator);
  const double prism_x = d.s1 + 2.0 * d.s2 * r2, prism_y = d.s3 + 2.0 * d.s4 * r2;  // d(s r^2 + s' r^4)/d(r^2)
  BrownConradyPoint out;
  out.distorted = {x * ratio + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x) + d.s1 * r2 + d.s2 * r4,
                   y * ratio + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y + d.s3 * r2 + d.s4 * r4};
  out.jacobian << ratio + 2.0 * x * x * slope + 2.0 * d.p1 * y + 6.0 * d.p2 * x + 2.0 * x * prism_x,
      2.0 * x * y * slope + 2.0 * d.p1 * x + 2.0 * d.p2 * y + 2.0 * y * prism_x,
      2.0 * x * y * slope + 2.0 * d.p1 * x + 2.0 * d.p2 * y + 2.0 * x * prism_y,
      ratio + 2.0 * y * y * slope + 6.0 * d.p1 * y + 2.0 * d.p2 * x + 2.0 * y * prism_y;
  return out;
}

Eigen::Vector2d distortedFromIdeal(const CameraModel& camera, const Eigen::Vector2d& ideal) {
  if (camera.distortion_model == DistortionModel::kBrownConrady) {
    return camera.focal_mm * brownConradyAt(camera.brown, ideal / camera.focal_mm).distorted;
  }
  return ideal * radialDistortionFactor(camera, ideal.squaredNorm());
}

double distortionFractionAt(const CameraModel& camera, double r_mm) {
  if (camera.distortion_model != DistortionModel::kBrownConrady) return std::abs(radialDistortionFactor(camera, r_mm * r_mm) - 1.0);
  double largest = 0.0;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector2d ideal = r_mm * Eigen::Vector2d(std::cos(k * kPi / 4), std::sin(k * kPi / 4));
    largest = std::max(largest, (distortedFromIdeal(camera, ideal) - ideal).norm() / r_mm);
  }
  return largest;
}

namespace {

// Solves r * factor(r^2) = rd for r by Newton's method, starting from r = rd, for up to kLanes
// radii at once: each lane does exactly the steps it would do alone, and stops where it would.
constexpr std::size_t kLanes = 4;
void idealRadii(const CameraModel& camera, const double* rd, double* r, std::size_t lanes) {
  bool active[kLanes];
  for (std::size_t k = 0; k < lanes; ++k) {
    r[k] = rd[k];
    active[k] = true;
  }
  for (int iteration = 0; iteration < 30; ++iteration) {
    bool any = false;
    for (std::size_t k = 0; k < lanes; ++k) {
      if (!active[k]) continue;
      const double residual = r[k] * radialDistortionFactor(camera, r[k] * r[k]) - rd[k];
      const double step = residual / radialMappingSlope(camera, r[k]);
      r[k] -= step;
      active[k] = !(std::abs(step) < 1e-15 * std::max(1.0, rd[k]));
      any = any || active[k];
    }
    if (!any) break;
  }
}

}  // namespace

Eigen::Vector2d idealFromDistorted(const CameraModel& camera, const Eigen::Vector2d& distorted) {
  Eigen::Vector2d ideal;
  idealFromDistorted(camera, &distorted, &ideal, 1);
  return ideal;
}

namespace {

// Newton's method in 2-D on brownConradyAt(n) = distorted / f, from n = distorted / f.
Eigen::Vector2d idealFromBrownConrady(const CameraModel& camera, const Eigen::Vector2d& distorted) {
  const Eigen::Vector2d target = distorted / camera.focal_mm;
  Eigen::Vector2d n = target;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const BrownConradyPoint at = brownConradyAt(camera.brown, n);
    const Eigen::Vector2d step = at.jacobian.inverse() * (at.distorted - target);
    n -= step;
    if (!(step.norm() >= 1e-16 * std::max(1.0, target.norm()))) break;
  }
  return camera.focal_mm * n;
}

}  // namespace

void idealFromDistorted(const CameraModel& camera, const Eigen::Vector2d* distorted, Eigen::Vector2d* ideal, std::size_t count) {
  if (camera.distortion_model == DistortionModel::kBrownConrady) {
    for (std::size_t k = 0; k < count; ++k) ideal[k] = idealFromBrownConrady(camera, distorted[k]);
    return;
  }
  for (std::size_t first = 0; first < count; first += kLanes) {
    const std::size_t lanes = std::min(kLanes, count - first);
    double rd[kLanes], r[kLanes];
    for (std::size_t k = 0; k < lanes; ++k) rd[k] = distorted[first + k].norm();
    idealRadii(camera, rd, r, lanes);
    for (std::size_t k = 0; k < lanes; ++k) {
      const Eigen::Vector2d& d = distorted[first + k];
      ideal[first + k] = rd[k] == 0.0 ? d : Eigen::Vector2d(d * (r[k] / rd[k]));
    }
  }
}

Eigen::Vector3d bearingFromIdeal(const CameraModel& camera, const Eigen::Vector2d& ideal) {
  if (camera.distortion_model == DistortionModel::kFisheye) {
    const double r = ideal.norm(), theta = r / camera.focal_mm;
    if (r == 0.0) return Eigen::Vector3d::UnitZ();
    const double transverse = std::sin(theta) / r;
    return Eigen::Vector3d(-ideal.x() * transverse, -ideal.y() * transverse, std::cos(theta));
  }
  return Eigen::Vector3d(-ideal.x(), -ideal.y(), camera.focal_mm).normalized();
}

std::optional<Eigen::Vector2d> idealFromBearing(const CameraModel& camera,
                                                const Eigen::Vector3d& bearing) {
  if (camera.distortion_model == DistortionModel::kFisheye) {
    const double transverse = std::hypot(bearing.x(), bearing.y());
    const double theta = std::atan2(transverse, bearing.z());
    if (!(theta <= kFisheyeWidestAngleRad)) return std::nullopt;
    if (transverse == 0.0) return Eigen::Vector2d::Zero();
    const double scale = -camera.focal_mm * theta / transverse;
    return Eigen::Vector2d(bearing.x() * scale, bearing.y() * scale);
  }
  if (bearing.z() <= 1e-12) return std::nullopt;
  return Eigen::Vector2d(-camera.focal_mm * bearing.x() / bearing.z(),
                         -camera.focal_mm * bearing.y() / bearing.z());
}

// A mirror image's x is negated here, and only here: everything from the principal point on is
// the model of a camera of parity +1.
Eigen::Vector2d principalMmFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d mm = mmFromPixel(camera, pixel) - Eigen::Vector2d(camera.cx_mm, camera.cy_mm);
  return camera.parity < 0 ? Eigen::Vector2d(-mm.x(), mm.y()) : mm;
}

Eigen::Vector2d pixelFromPrincipalMm(const CameraModel& camera, const Eigen::Vector2d& mm) {
  const Eigen::Vector2d unmirrored = camera.parity < 0 ? Eigen::Vector2d(-mm.x(), mm.y()) : mm;
  return pixelFromMm(camera, unmirrored + Eigen::Vector2d(camera.cx_mm, camera.cy_mm));
}

std::optional<Eigen::Vector2d> pixelFromBearing(const CameraModel& camera,
                                                const Eigen::Vector3d& bearing) {
  const auto ideal = idealFromBearing(camera, bearing);
  if (!ideal) return std::nullopt;
  return pixelFromPrincipalMm(camera, distortedFromIdeal(camera, *ideal));
}

Eigen::Vector2d idealPixelFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  return pixelFromPrincipalMm(camera, idealFromDistorted(camera, principalMmFromPixel(camera, pixel)));
}

Eigen::Vector3d bearingFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  return bearingFromIdeal(camera, idealFromDistorted(camera, principalMmFromPixel(camera, pixel)));
}

bool isOnDetector(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() <= camera.width_px - 0.5 &&
         pixel.y() <= camera.height_px - 0.5;
}

double angleFromBoresightRad(const CameraModel& camera, const Eigen::Vector2d& ideal) {
  if (camera.distortion_model == DistortionModel::kFisheye) return ideal.norm() / camera.focal_mm;
  return std::atan2(ideal.norm(), camera.focal_mm);
}

FieldOfView fieldOfView(const CameraModel& camera) {
  if (camera.distortion_model == DistortionModel::kFisheye) {
    return {camera.width_px * camera.pitch_mm / camera.focal_mm * kRadToDeg, camera.height_px * camera.pitch_mm / camera.focal_mm * kRadToDeg};
  }
  return {2.0 * std::atan(0.5 * camera.width_px * camera.pitch_mm / camera.focal_mm) * kRadToDeg,
          2.0 * std::atan(0.5 * camera.height_px * camera.pitch_mm / camera.focal_mm) * kRadToDeg};
}

double maxFieldAngleRad(const CameraModel& camera) {
  if (camera.distortion_model == DistortionModel::kBrownConrady) {
    // Not radially symmetric: the largest of the four corners' angles, the corner radius taken
    // with the principal point's offset in every direction (as the radial model takes it).
    const double corner = detectorCornerRadiusMm(camera);
    double largest = 0.0;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d d = corner * Eigen::Vector2d(k % 2 ? 1.0 : -1.0, k / 2 ? 1.0 : -1.0).normalized();
      largest = std::max(largest, std::atan2(idealFromDistorted(camera, d).norm(), camera.focal_mm));
    }
    return largest;
  }
  const double ideal_r = idealFromDistorted(camera, {detectorCornerRadiusMm(camera), 0.0}).x();
  return angleFromBoresightRad(camera, {ideal_r, 0.0});
}

namespace {

// Brown-Conrady folds where the determinant of its derivative reaches 0: sampled over the disc
// of the corner radius (with a margin) in ideal coordinates up to where it maps past the corner.
bool isBrownConradyInvertible(const CameraModel& camera) {
  const double corner = 1.05 * detectorCornerRadiusMm(camera);
  constexpr int kRadii = 200, kAngles = 64;
  for (int a = 0; a < kAngles; ++a) {
    const Eigen::Vector2d direction(std::cos(2 * kPi * a / kAngles), std::sin(2 * kPi * a / kAngles));
    for (int i = 0; i <= kRadii; ++i) {
      // Ideal radii to twice the corner in normalised units cover every distorted point inside it
      // for any distortion below 50 % (the sensor file refuses more).
      const Eigen::Vector2d n = direction * (2.0 * corner / camera.focal_mm) * i / kRadii;
      const BrownConradyPoint at = brownConradyAt(camera.brown, n);
      if (camera.focal_mm * at.distorted.norm() > corner) break;
      if (!(at.jacobian.determinant() > 0.0)) return false;
    }
  }
  return true;
}

}  // namespace

bool isDistortionInvertibleOnDetector(const CameraModel& camera) {
  if (camera.distortion_model == DistortionModel::kBrownConrady) return isBrownConradyInvertible(camera);
  // Sample the mapping's slope densely out to the corner radius (with a little margin).
  const double r_max = 1.05 * detectorCornerRadiusMm(camera);
  constexpr int kSamples = 2000;
  for (int i = 0; i <= kSamples; ++i) {
    if (radialMappingSlope(camera, r_max * i / kSamples) <= 0.0) return false;
  }
  return true;
}

OpenCvCamera toOpenCv(const CameraModel& camera) {
  const double f_px = camera.focal_mm / camera.pitch_mm;
  const Eigen::Vector2d principal_px = pixelFromMm(camera, {camera.cx_mm, camera.cy_mm});
  OpenCvCamera out;
  out.camera_matrix = cv::Matx33d(camera.parity * f_px, 0, principal_px.x(), 0, f_px, principal_px.y(), 0, 0, 1);
  if (camera.distortion_model == DistortionModel::kFisheye) {
    const Fisheye& d = camera.fisheye;
    out.distortion = (cv::Mat_<double>(1, 4) << d.k1, d.k2, d.k3, d.k4);
    out.fisheye = true;
    return out;
  }
  if (camera.distortion_model == DistortionModel::kRadial) {
    const double f2 = camera.focal_mm * camera.focal_mm;
    out.distortion = (cv::Mat_<double>(1, 5) << camera.q1 * f2, camera.q2 * f2 * f2, 0.0, 0.0, camera.q3 * f2 * f2 * f2);
    return out;
  }
  const BrownConrady& d = camera.brown;
  const double all[12] = {d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6, d.s1, d.s2, d.s3, d.s4};
  const bool prism = d.s1 != 0.0 || d.s2 != 0.0 || d.s3 != 0.0 || d.s4 != 0.0;
  const bool rational = d.k4 != 0.0 || d.k5 != 0.0 || d.k6 != 0.0;
  const int length = prism ? 12 : rational ? 8 : 5;
  out.distortion = cv::Mat(1, length, CV_64F);
  for (int k = 0; k < length; ++k) out.distortion.at<double>(0, k) = all[k];
  return out;
}

Eigen::Matrix3d openCvFromCameraRotation() {
  return Eigen::Vector3d(-1.0, -1.0, 1.0).asDiagonal();
}

}  // namespace starcal
