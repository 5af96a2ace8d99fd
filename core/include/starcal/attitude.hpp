#pragma once
// Attitude of the camera: where the boresight (camera +z) points and how the detector is rolled.
//
// RA/Dec give the boresight direction. Roll is the angle from local East to the camera +x axis,
// measured towards local North; camera +y = z x x. With roll 0 an image has North up and East
// to the left, as the sky is seen (eq. 1 images a direction (X, Y, Z) at x = -f X/Z).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <numbers>
#include <random>
#include <string>

namespace starcal {

struct Attitude {
  double ra_deg = 0.0;
  double dec_deg = 0.0;
  double roll_deg = 0.0;
};

// Eq. 2: unit vector of a catalog direction.
Eigen::Vector3d unitVectorFromRaDec(double ra_deg, double dec_deg);
void raDecFromUnitVector(const Eigen::Vector3d& unit, double& ra_deg, double& dec_deg);

// Rotation taking inertial (catalog) vectors into the camera frame: c = R v.
Eigen::Matrix3d cameraFromInertial(const Attitude& attitude);
Attitude attitudeFromCameraFromInertial(const Eigen::Matrix3d& camera_from_inertial);
Eigen::Quaterniond quaternionFromAttitude(const Attitude& attitude);
Attitude attitudeFromQuaternion(const Eigen::Quaterniond& camera_from_inertial);

// A pointing a user gives: finite, DEC within [-90, 90]; else InputError "<option>: ...".
Attitude checkedPointing(double ra_deg, double dec_deg, double roll_deg, const std::string& option);
// "RA,DEC,ROLL" in degrees, checked as checkedPointing; InputError "<option>: ..." otherwise.
Attitude pointingFromText(const std::string& text, const std::string& option);

// The attitude of a camera `seconds` after `start`, turning at `rate_deg_per_s` about its own
// axes (x, y, z of the camera): a fixed star's bearing turns by -rate * seconds.
Attitude attitudeTurned(const Attitude& start, const Eigen::Vector3d& rate_deg_per_s, double seconds);

// Uniform over all rotations: boresight uniform on the sphere, roll uniform.
Attitude randomAttitude(std::mt19937_64& rng);

// Angle between two boresights and the difference of two rolls, for accuracy reports.
double boresightSeparationDeg(const Attitude& a, const Attitude& b);
double rollDifferenceDeg(const Attitude& a, const Attitude& b);

constexpr double kPi = std::numbers::pi;  // the one pi of the project
constexpr double kDegToRad = kPi / 180.0;
constexpr double kRadToDeg = 180.0 / kPi;
constexpr double kRadToArcsec = 180.0 / kPi * 3600.0;

}  // namespace starcal
