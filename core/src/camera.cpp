#include "starcal/camera.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "starcal/attitude.hpp"
#include "starcal/error.hpp"

namespace starcal {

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

double parameterValue(const CameraModel& camera, CameraParameter p) {
  switch (p) {
    case CameraParameter::kFocal: return camera.focal_mm;
    case CameraParameter::kCx: return camera.cx_mm;
    case CameraParameter::kCy: return camera.cy_mm;
    case CameraParameter::kQ1: return camera.q1;
    case CameraParameter::kQ2: return camera.q2;
    case CameraParameter::kQ3: return camera.q3;
  }
  return 0.0;
}

void setParameter(CameraModel& camera, CameraParameter p, double value) {
  switch (p) {
    case CameraParameter::kFocal: camera.focal_mm = value; break;
    case CameraParameter::kCx: camera.cx_mm = value; break;
    case CameraParameter::kCy: camera.cy_mm = value; break;
    case CameraParameter::kQ1: camera.q1 = value; break;
    case CameraParameter::kQ2: camera.q2 = value; break;
    case CameraParameter::kQ3: camera.q3 = value; break;
  }
}

namespace {

Eigen::Vector2d detectorCentrePx(const CameraModel& camera) {
  return {0.5 * (camera.width_px - 1), 0.5 * (camera.height_px - 1)};
}

// d/dr of r * factor(r^2).
double radialMappingSlope(const CameraModel& c, double r) {
  const double r2 = r * r;
  return 1.0 + r2 * (3.0 * c.q1 + r2 * (5.0 * c.q2 + r2 * 7.0 * c.q3));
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
  return 1.0 + r2 * (c.q1 + r2 * (c.q2 + r2 * c.q3));
}

CameraInPixels cameraInPixels(const CameraModel& camera) {
  const Eigen::Vector2d principal = pixelFromMm(camera, Eigen::Vector2d(camera.cx_mm, camera.cy_mm));
  const double f2 = camera.focal_mm * camera.focal_mm;
  return {camera.focal_mm / camera.pitch_mm, principal.x(), principal.y(), camera.q1 * f2, camera.q2 * f2 * f2, camera.q3 * f2 * f2 * f2};
}

std::string describeInPixels(const CameraModel& camera) {
  const CameraInPixels px = cameraInPixels(camera);
  char text[256];
  if (camera.pitch_known) {
    std::snprintf(text, sizeof text, "f %.1f px (%.5f mm)  principal point (%.1f, %.1f) px (%+.5f, %+.5f mm)  k1 %+.4g (q1 %.4e mm^-2)",
                  px.focal_px, camera.focal_mm, px.principal_x_px, px.principal_y_px, camera.cx_mm, camera.cy_mm, px.k1, camera.q1);
  } else {
    std::snprintf(text, sizeof text, "f %.1f px  principal point (%.1f, %.1f) px  k1 %+.4g", px.focal_px, px.principal_x_px,
                  px.principal_y_px, px.k1);
  }
  return text;
}

Eigen::Vector2d distortedFromIdeal(const CameraModel& camera, const Eigen::Vector2d& ideal) {
  return ideal * radialDistortionFactor(camera, ideal.squaredNorm());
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

void idealFromDistorted(const CameraModel& camera, const Eigen::Vector2d* distorted, Eigen::Vector2d* ideal, std::size_t count) {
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
  return Eigen::Vector3d(-ideal.x(), -ideal.y(), camera.focal_mm).normalized();
}

std::optional<Eigen::Vector2d> idealFromBearing(const CameraModel& camera,
                                                const Eigen::Vector3d& bearing) {
  if (bearing.z() <= 1e-12) return std::nullopt;
  return Eigen::Vector2d(-camera.focal_mm * bearing.x() / bearing.z(),
                         -camera.focal_mm * bearing.y() / bearing.z());
}

Eigen::Vector2d principalMmFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  return mmFromPixel(camera, pixel) - Eigen::Vector2d(camera.cx_mm, camera.cy_mm);
}

Eigen::Vector2d pixelFromPrincipalMm(const CameraModel& camera, const Eigen::Vector2d& mm) {
  return pixelFromMm(camera, mm + Eigen::Vector2d(camera.cx_mm, camera.cy_mm));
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

FieldOfView fieldOfView(const CameraModel& camera) {
  return {2.0 * std::atan(0.5 * camera.width_px * camera.pitch_mm / camera.focal_mm) * kRadToDeg,
          2.0 * std::atan(0.5 * camera.height_px * camera.pitch_mm / camera.focal_mm) * kRadToDeg};
}

double maxFieldAngleRad(const CameraModel& camera) {
  const double ideal_r = idealFromDistorted(camera, {detectorCornerRadiusMm(camera), 0.0}).x();
  return std::atan2(ideal_r, camera.focal_mm);
}

bool isDistortionInvertibleOnDetector(const CameraModel& camera) {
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
  out.camera_matrix = cv::Matx33d(f_px, 0, principal_px.x(), 0, f_px, principal_px.y(), 0, 0, 1);
  const double f2 = camera.focal_mm * camera.focal_mm;
  out.distortion = (cv::Mat_<double>(1, 5) << camera.q1 * f2, camera.q2 * f2 * f2, 0.0, 0.0,
                    camera.q3 * f2 * f2 * f2);
  return out;
}

Eigen::Matrix3d openCvFromCameraRotation() {
  return Eigen::Vector3d(-1.0, -1.0, 1.0).asDiagonal();
}

}  // namespace starcal
