#pragma once
// The one camera model of starcal, used by render, identify and calibrate alike.
//
// Frames and units (see README, "Conventions"):
//  - pixel (0,0) is the centre of the top-left pixel, x right along a row, y down;
//  - detector millimetres are relative to the detector centre, same axis directions as pixels;
//  - "ideal" and "distorted" image points are in mm relative to the principal point (cx, cy);
//  - distortion is one of three models (DistortionModel): the paper's eqs. 7-8, distorted = ideal *
//    (1 + q1 r^2 + q2 r^4 + q3 r^6), r = |ideal| in mm (the default); Brown-Conrady exactly as
//    OpenCV defines it, in normalised coordinates ideal / f (BrownConrady below); or the
//    equidistant fisheye exactly as cv::fisheye defines it (Fisheye below);
//  - the two pinhole models' ideal point is the gnomonic one, f tan(theta) from the principal point
//    at angle theta from the boresight; the fisheye's is the equidistant one, f theta, which reaches
//    beyond 90 degrees;
//  - a mirror image (parity -1) is the image of parity +1 mirrored left-right about the principal
//    point: the millimetres from the principal point have their x negated, before any distortion;
//  - the measurement vector of an ideal image point (x, y) is the paper's eq. 1,
//    w = (-x, -y, f) / |(-x, -y, f)|, boresight is camera +z (for the fisheye, the direction at
//    theta = |ideal| / f on the same azimuth: w = (-sin(theta) (x, y) / |(x, y)|, cos(theta))).
#include <Eigen/Core>
#include <optional>
#include <span>
#include <string>
#include <vector>
#include <opencv2/core.hpp>

namespace starcal {

// How an ideal image point becomes the distorted one the detector sees.
enum class DistortionModel : int { kRadial, kBrownConrady, kFisheye };
// "radial", "brown_conrady", "fisheye" (the camera JSON's distortion.model).
const char* distortionModelName(DistortionModel model);
std::optional<DistortionModel> distortionModelFromName(const std::string& name);

// OpenCV's distortion (calib3d, "Detailed description") in normalised coordinates (x, y) = ideal / f,
// r^2 = x^2 + y^2:
//   x'' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2) + s1 r^2 + s2 r^4
//   y'' = y (same ratio) + p1 (r^2 + 2 y^2) + 2 p2 x y + s3 r^2 + s4 r^4
// and the distorted mm from the principal point are f (x'', y''). Decentering is p1, p2; the
// rational terms k4-k6 and the thin prism s1-s4 are 0 unless given.
struct BrownConrady {
  double k1 = 0.0, k2 = 0.0, k3 = 0.0, k4 = 0.0, k5 = 0.0, k6 = 0.0;
  double p1 = 0.0, p2 = 0.0;
  double s1 = 0.0, s2 = 0.0, s3 = 0.0, s4 = 0.0;
};

// cv::fisheye's model (calib3d, "Fisheye camera model"): a direction at angle theta from the
// boresight is imaged at f theta_d from the principal point, on its own azimuth, with
//   theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
// In starcal's terms the ideal point is the equidistant f theta, and the distortion the radial
// factor theta_d / theta of it. cv::fisheye itself stops at 90 degrees (it takes theta from X/Z);
// starcal's fisheye goes on to kFisheyeWidestAngleRad.
struct Fisheye {
  double k1 = 0.0, k2 = 0.0, k3 = 0.0, k4 = 0.0;
};
// How far from the boresight a fisheye may see at its detector's corners: a field up to 356 deg
// across the diagonal. At 180 deg every azimuth meets in one point.
inline constexpr double kFisheyeWidestAngleRad = 0.99 * 3.14159265358979323846;

struct CameraModel {
  double focal_mm = 0.0;
  double cx_mm = 0.0;  // principal point, relative to the detector centre
  double cy_mm = 0.0;
  double pitch_mm = 0.0;
  int width_px = 0;
  int height_px = 0;
  double q1 = 0.0;  // mm^-2
  double q2 = 0.0;  // mm^-4
  double q3 = 0.0;  // mm^-6
  // The Brown-Conrady model's coefficients are used instead of q1-q3 when it is the model.
  DistortionModel distortion_model = DistortionModel::kRadial;
  BrownConrady brown = {};
  Fisheye fisheye = {};  // the fisheye's k1-k4, when it is the model
  int parity = 1;  // -1: a mirror image (a periscope, a diagonal, a frame flipped left-right)
  // False when nobody gave the pitch (a camera known by its field of view, or a sensor file
  // without pitch_mm): pitch_mm is then kAssumedPitchMm, millimetres mean nothing to the user,
  // and results are given in pixels and dimensionless distortion only.
  bool pitch_known = true;
};
// The pitch taken when none is given: angles depend on focal/pitch alone.
inline constexpr double kAssumedPitchMm = 0.005;

// The same camera in another distortion model: radial -> Brown-Conrady exactly (k1 = q1 f^2,
// k2 = q2 f^4, k3 = q3 f^6); Brown-Conrady -> radial keeps the radial k1-k3 only (decentering,
// rational and thin-prism terms have no radial form). A pinhole camera and a fisheye image the
// sky differently (f tan(theta) against f theta): neither becomes the other, an InputError.
CameraModel withDistortionModel(const CameraModel& camera, DistortionModel model);

// What a user without a pixel pitch reads: the camera in pixels, and its distortion as OpenCV's
// k1-k3 in normalised coordinates (k1 = q1 f^2, k2 = q2 f^4, k3 = q3 f^6), which no pitch changes.
struct CameraInPixels {
  double focal_px = 0.0;
  double principal_x_px = 0.0, principal_y_px = 0.0;  // image pixel coordinates, (0,0) the top-left pixel's centre
  double k1 = 0.0, k2 = 0.0, k3 = 0.0;
  double p1 = 0.0, p2 = 0.0;  // decentering (Brown-Conrady only)
  double k4 = 0.0;            // the fisheye's fourth term (cv::fisheye's k1-k4 are k1-k4 here)
};
CameraInPixels cameraInPixels(const CameraModel& camera);
// The camera as every door prints it, pixels first:
// "f 2851.6 px  principal point (253.0, 253.0) px  k1 -0.0123", and when the pitch is known the
// millimetres beside: "f 2962.0 px (44.43024 mm)  principal point (526.5, 521.5) px
// (+0.15002, +0.14969 mm)  k1 +0.9866 (q1 4.9978e-04 mm^-2)".
std::string describeInPixels(const CameraModel& camera);

// The camera's calibratable parameters, named: one layout for every fit of them (the calibration's
// parameter vector is in this order; the identifier's fit puts the same parameters after its
// three rotation angles). A new distortion term is added here, in kCameraParameters, in
// parameterValue/setParameter, in its model's layout (parametersOfModel) and in the model's
// functions below.
enum class CameraParameter : int { kFocal = 0, kCx, kCy, kQ1, kQ2, kQ3, kK1, kK2, kK3, kK4, kK5, kK6, kP1, kP2, kS1, kS2, kS3, kS4 };
inline constexpr int kCameraParameterCount = 18;
inline constexpr int indexOf(CameraParameter p) { return static_cast<int>(p); }

// What a calibration frees or holds together, as COLMAP declares each camera model's focal,
// principal-point and extra (distortion) parameters: the policy drops the principal point as a
// group, then distortion terms from the highest, and the quality judges each group in its units.
enum class ParameterGroup : int { kFocal, kPrincipalPoint, kDistortion };
struct CameraParameterInfo {
  CameraParameter parameter;
  const char* name;        // in the JSON outputs: "f_mm"
  const char* short_name;  // on the command line and in Python: "f"
  ParameterGroup group;
};
inline constexpr CameraParameterInfo kCameraParameters[kCameraParameterCount] = {
    {CameraParameter::kFocal, "f_mm", "f", ParameterGroup::kFocal},
    {CameraParameter::kCx, "cx_mm", "cx", ParameterGroup::kPrincipalPoint},
    {CameraParameter::kCy, "cy_mm", "cy", ParameterGroup::kPrincipalPoint},
    {CameraParameter::kQ1, "q1", "q1", ParameterGroup::kDistortion},
    {CameraParameter::kQ2, "q2", "q2", ParameterGroup::kDistortion},
    {CameraParameter::kQ3, "q3", "q3", ParameterGroup::kDistortion},
    {CameraParameter::kK1, "k1", "k1", ParameterGroup::kDistortion},
    {CameraParameter::kK2, "k2", "k2", ParameterGroup::kDistortion},
    {CameraParameter::kK3, "k3", "k3", ParameterGroup::kDistortion},
    {CameraParameter::kK4, "k4", "k4", ParameterGroup::kDistortion},
    {CameraParameter::kK5, "k5", "k5", ParameterGroup::kDistortion},
    {CameraParameter::kK6, "k6", "k6", ParameterGroup::kDistortion},
    {CameraParameter::kP1, "p1", "p1", ParameterGroup::kDistortion},
    {CameraParameter::kP2, "p2", "p2", ParameterGroup::kDistortion},
    {CameraParameter::kS1, "s1", "s1", ParameterGroup::kDistortion},
    {CameraParameter::kS2, "s2", "s2", ParameterGroup::kDistortion},
    {CameraParameter::kS3, "s3", "s3", ParameterGroup::kDistortion},
    {CameraParameter::kS4, "s4", "s4", ParameterGroup::kDistortion}};
// The parameters of each model, in the order its fit lays them out: focal length, principal
// point, then its distortion terms in the order they are freed (the radial q1-q3; Brown-Conrady's
// k1, k2, p1, p2, k3 as OpenCV lists them, then the rational k4-k6 and the thin prism s1-s4).
inline constexpr CameraParameter kRadialParameters[] = {CameraParameter::kFocal, CameraParameter::kCx, CameraParameter::kCy,
                                                        CameraParameter::kQ1,    CameraParameter::kQ2, CameraParameter::kQ3};
inline constexpr CameraParameter kBrownConradyParameters[] = {
    CameraParameter::kFocal, CameraParameter::kCx, CameraParameter::kCy, CameraParameter::kK1, CameraParameter::kK2,
    CameraParameter::kP1,    CameraParameter::kP2, CameraParameter::kK3, CameraParameter::kK4, CameraParameter::kK5,
    CameraParameter::kK6,    CameraParameter::kS1, CameraParameter::kS2, CameraParameter::kS3, CameraParameter::kS4};
// The fisheye's k1-k4 are cv::fisheye's terms of theta (the same names as Brown-Conrady's, which
// OpenCV gives them too; a camera has one model, so a name means one term).
inline constexpr CameraParameter kFisheyeParameters[] = {CameraParameter::kFocal, CameraParameter::kCx, CameraParameter::kCy,
                                                         CameraParameter::kK1,    CameraParameter::kK2, CameraParameter::kK3,
                                                         CameraParameter::kK4};
inline constexpr std::span<const CameraParameter> parametersOfModel(DistortionModel model) {
  switch (model) {
    case DistortionModel::kBrownConrady: return kBrownConradyParameters;
    case DistortionModel::kFisheye: return kFisheyeParameters;
    case DistortionModel::kRadial: break;
  }
  return kRadialParameters;
}
// True for the models whose ideal point is the gnomonic f tan(theta) (radial, Brown-Conrady).
inline constexpr bool isPinhole(DistortionModel model) { return model != DistortionModel::kFisheye; }
// Where p sits in its model's layout; -1 when the model has no such parameter.
inline constexpr int slotOf(DistortionModel model, CameraParameter p) {
  const auto layout = parametersOfModel(model);
  for (std::size_t k = 0; k < layout.size(); ++k) {
    if (layout[k] == p) return static_cast<int>(k);
  }
  return -1;
}
inline constexpr ParameterGroup groupOf(CameraParameter p) { return kCameraParameters[indexOf(p)].group; }
// "f_mm", "cx_mm", "cy_mm", "q1", "q2", "q3": the names of the JSON outputs.
const char* parameterName(CameraParameter p);
// The names of `parameters`, in order (a calibration's parameter_order).
std::vector<std::string> parameterNames(const std::vector<CameraParameter>& parameters);
// "f", "cx", "cy", "q1", "q2", "q3" (and the JSON names): empty for anything else.
std::optional<CameraParameter> parameterFromName(const std::string& name);
double parameterValue(const CameraModel& camera, CameraParameter p);
void setParameter(CameraModel& camera, CameraParameter p, double value);

// A set of camera parameters (which to hold, which to keep free).
struct CameraParameterSet {
  unsigned bits = 0;
  bool has(CameraParameter p) const { return (bits >> indexOf(p)) & 1u; }
  CameraParameterSet& add(CameraParameter p) {
    bits |= 1u << indexOf(p);
    return *this;
  }
  CameraParameterSet& remove(CameraParameter p) {
    bits &= ~(1u << indexOf(p));
    return *this;
  }
  bool empty() const { return bits == 0; }
};
// The parameters of one group.
inline constexpr CameraParameterSet parametersIn(ParameterGroup group) {
  CameraParameterSet set;
  for (const CameraParameterInfo& info : kCameraParameters) {
    if (info.group == group) set.bits |= 1u << indexOf(info.parameter);
  }
  return set;
}
inline constexpr CameraParameterSet kPrincipalPoint = parametersIn(ParameterGroup::kPrincipalPoint);
// {"cx", "cy"} -> the camera parameters named; throws UsageError for an unknown name.
CameraParameterSet parameterSetFromNames(const std::vector<std::string>& names);
// "a,b,c" -> {"a", "b", "c"} (empty items dropped): how the CLI and Python give parameter lists.
std::vector<std::string> splitCommaList(const std::string& text);

// Detector-centred millimetres <-> pixels.
Eigen::Vector2d mmFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel);
Eigen::Vector2d pixelFromMm(const CameraModel& camera, const Eigen::Vector2d& mm);

// Pixels <-> millimetres from the principal point (the point distortion is centred on): the step
// every projection takes, written once. principalMmFromPixel = mmFromPixel - (cx, cy).
Eigen::Vector2d principalMmFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel);
Eigen::Vector2d pixelFromPrincipalMm(const CameraModel& camera, const Eigen::Vector2d& mm);

// Radial distortion factor 1 + q1 r^2 + q2 r^4 + q3 r^6 at squared ideal radius r2 (mm^2); for
// the fisheye theta_d / theta = 1 + k1 t + k2 t^2 + k3 t^3 + k4 t^4, t = r2 / f^2 = theta^2.
double radialDistortionFactor(const CameraModel& camera, double r2);
// The camera's model, whichever it is: ideal -> distorted mm from the principal point.
Eigen::Vector2d distortedFromIdeal(const CameraModel& camera, const Eigen::Vector2d& ideal);
// Brown-Conrady in normalised coordinates n = ideal / f: the distorted point and its 2x2
// derivative d(distorted)/d(n).
struct BrownConradyPoint {
  Eigen::Vector2d distorted;
  Eigen::Matrix2d jacobian;
};
BrownConradyPoint brownConradyAt(const BrownConrady& d, const Eigen::Vector2d& n);
// How far distortion moves a point at ideal radius r_mm, relative to r: |factor - 1| for the
// radial model, the largest over eight directions for Brown-Conrady.
double distortionFractionAt(const CameraModel& camera, double r_mm);
// Newton iteration (on the radius for the radial model and the fisheye, in 2-D for Brown-Conrady); exact to
// ~1e-12 mm wherever the distortion is invertible.
Eigen::Vector2d idealFromDistorted(const CameraModel& camera, const Eigen::Vector2d& distorted);
// The same for many points at once: ideal[k] = idealFromDistorted(camera, distorted[k]), to the
// bit, but with the Newton iterations of several points interleaved (each is a chain of
// dependent divisions), which is several times faster for a frame of stars.
void idealFromDistorted(const CameraModel& camera, const Eigen::Vector2d* distorted, Eigen::Vector2d* ideal, std::size_t count);

// Eq. 1 and its inverse (or the fisheye's). idealFromBearing is empty for directions at or behind
// the image plane, and for the fisheye beyond kFisheyeWidestAngleRad.
Eigen::Vector3d bearingFromIdeal(const CameraModel& camera, const Eigen::Vector2d& ideal);
std::optional<Eigen::Vector2d> idealFromBearing(const CameraModel& camera,
                                                const Eigen::Vector3d& bearing);

// Whole chains: camera-frame direction <-> distorted pixel position.
std::optional<Eigen::Vector2d> pixelFromBearing(const CameraModel& camera,
                                                const Eigen::Vector3d& bearing);
Eigen::Vector3d bearingFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel);
Eigen::Vector2d idealPixelFromPixel(const CameraModel& camera, const Eigen::Vector2d& pixel);

// True when the pixel position lies on the detector's light-sensitive area.
bool isOnDetector(const CameraModel& camera, const Eigen::Vector2d& pixel);
// Largest angle between the boresight and any direction that images onto the detector.
double maxFieldAngleRad(const CameraModel& camera);
// The angle from the boresight (radians) of an ideal point p (mm from the principal point).
double angleFromBoresightRad(const CameraModel& camera, const Eigen::Vector2d& ideal);
// Field of view of a camera (degrees) across its width and height through the principal point,
// distortion left out: 2 atan(w / 2f) for a pinhole model, w / f for the fisheye.
struct FieldOfView {
  double width_deg = 0.0, height_deg = 0.0;
};
FieldOfView fieldOfView(const CameraModel& camera);
// The radial mapping r -> r * factor(r^2) must be monotonic up to the detector corners,
// otherwise two directions share one pixel and the inverse is ambiguous.
bool isDistortionInvertibleOnDetector(const CameraModel& camera);

// OpenCV's camera frame is ours rotated 180 degrees about the boresight (OpenCV's image
// coordinates grow with +X/Z, ours with -X/Z); with that rotation applied to object points,
// cv::projectPoints(K, dist) gives the same pixels as pixelFromBearing.
// A mirror image (parity -1) has fx = -f in the camera matrix. A fisheye is cv::fisheye's, whose
// projectPoints gives the same pixels for directions less than 90 degrees from the boresight.
struct OpenCvCamera {
  cv::Matx33d camera_matrix;
  // OpenCV's order, as long as the model needs: 1x5 k1 k2 p1 p2 k3 (the radial model's k1 = q1 f^2,
  // k2 = q2 f^4, k3 = q3 f^6), 1x8 with the rational k4 k5 k6, 1x12 with the thin prism s1-s4;
  // the fisheye's 1x4 k1 k2 k3 k4.
  cv::Mat distortion;
  bool fisheye = false;  // for cv::fisheye, not cv::projectPoints
};
OpenCvCamera toOpenCv(const CameraModel& camera);
// Rotation from starcal's camera frame to OpenCV's.
Eigen::Matrix3d openCvFromCameraRotation();

}  // namespace starcal
