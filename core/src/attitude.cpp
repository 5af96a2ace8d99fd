#include "starcal/attitude.hpp"

#include <cmath>
#include <sstream>
#include <vector>
#include <stdexcept>

#include "starcal/error.hpp"

namespace starcal {

Eigen::Vector3d unitVectorFromRaDec(double ra_deg, double dec_deg) {
  const double ra = ra_deg * kDegToRad;
  const double dec = dec_deg * kDegToRad;
  return {std::cos(ra) * std::cos(dec), std::sin(ra) * std::cos(dec), std::sin(dec)};
}

void raDecFromUnitVector(const Eigen::Vector3d& unit, double& ra_deg, double& dec_deg) {
  const Eigen::Vector3d u = unit.normalized();
  ra_deg = std::atan2(u.y(), u.x()) * kRadToDeg;
  if (ra_deg < 0.0) ra_deg += 360.0;
  dec_deg = std::asin(std::clamp(u.z(), -1.0, 1.0)) * kRadToDeg;
}

Eigen::Matrix3d cameraFromInertial(const Attitude& attitude) {
  const double ra = attitude.ra_deg * kDegToRad;
  const double dec = attitude.dec_deg * kDegToRad;
  const double roll = attitude.roll_deg * kDegToRad;
  const Eigen::Vector3d boresight = unitVectorFromRaDec(attitude.ra_deg, attitude.dec_deg);
  const Eigen::Vector3d east(-std::sin(ra), std::cos(ra), 0.0);
  const Eigen::Vector3d north(-std::sin(dec) * std::cos(ra), -std::sin(dec) * std::sin(ra),
                              std::cos(dec));
  const Eigen::Vector3d x_axis = std::cos(roll) * east + std::sin(roll) * north;
  const Eigen::Vector3d y_axis = boresight.cross(x_axis);
  Eigen::Matrix3d rotation;
  rotation.row(0) = x_axis;
  rotation.row(1) = y_axis;
  rotation.row(2) = boresight;
  return rotation;
}

Attitude attitudeFromCameraFromInertial(const Eigen::Matrix3d& camera_from_inertial) {
  Attitude attitude;
  const Eigen::Vector3d boresight = camera_from_inertial.row(2).transpose();
  raDecFromUnitVector(boresight, attitude.ra_deg, attitude.dec_deg);
  const double ra = attitude.ra_deg * kDegToRad;
  const double dec = attitude.dec_deg * kDegToRad;
  const Eigen::Vector3d east(-std::sin(ra), std::cos(ra), 0.0);
  const Eigen::Vector3d north(-std::sin(dec) * std::cos(ra), -std::sin(dec) * std::sin(ra),
                              std::cos(dec));
  const Eigen::Vector3d x_axis = camera_from_inertial.row(0).transpose();
  attitude.roll_deg = std::atan2(x_axis.dot(north), x_axis.dot(east)) * kRadToDeg;
  if (attitude.roll_deg < 0.0) attitude.roll_deg += 360.0;
  return attitude;
}

Eigen::Quaterniond quaternionFromAttitude(const Attitude& attitude) {
  Eigen::Quaterniond q(cameraFromInertial(attitude));
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // one canonical sign
  return q.normalized();
}

Attitude attitudeFromQuaternion(const Eigen::Quaterniond& camera_from_inertial) {
  return attitudeFromCameraFromInertial(camera_from_inertial.normalized().toRotationMatrix());
}

Attitude checkedPointing(double ra_deg, double dec_deg, double roll_deg, const std::string& option) {
  if (!std::isfinite(ra_deg) || !std::isfinite(dec_deg) || !std::isfinite(roll_deg)) {
    throw InputError(option + ": values must be finite");
  }
  if (std::abs(dec_deg) > 90.0) throw InputError(option + ": DEC must lie in [-90, 90]");
  return {ra_deg, dec_deg, roll_deg};
}

Attitude pointingFromText(const std::string& text, const std::string& option) {
  const InputError not_a_pointing(option + ": '" + text + "' is not RA,DEC,ROLL in degrees");
  std::vector<double> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    try {
      std::size_t used = 0;
      values.push_back(std::stod(item, &used));
      if (used != item.size()) throw not_a_pointing;
    } catch (const std::exception&) {
      throw not_a_pointing;
    }
  }
  if (values.size() != 3) throw not_a_pointing;
  return checkedPointing(values[0], values[1], values[2], option);
}

Attitude randomAttitude(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Attitude attitude;
  attitude.ra_deg = 360.0 * unit(rng);
  attitude.dec_deg = std::asin(2.0 * unit(rng) - 1.0) * kRadToDeg;
  attitude.roll_deg = 360.0 * unit(rng);
  return attitude;
}

double boresightSeparationDeg(const Attitude& a, const Attitude& b) {
  const Eigen::Vector3d u = unitVectorFromRaDec(a.ra_deg, a.dec_deg);
  const Eigen::Vector3d v = unitVectorFromRaDec(b.ra_deg, b.dec_deg);
  return std::atan2(u.cross(v).norm(), u.dot(v)) * kRadToDeg;
}

Attitude attitudeTurned(const Attitude& start, const Eigen::Vector3d& rate_deg_per_s, double seconds) {
  const Eigen::Vector3d turn = -rate_deg_per_s * kDegToRad * seconds;
  if (turn.norm() == 0.0) return start;
  const Eigen::Matrix3d step = Eigen::AngleAxisd(turn.norm(), turn.normalized()).toRotationMatrix();
  return attitudeFromCameraFromInertial(step * cameraFromInertial(start));
}

double rollDifferenceDeg(const Attitude& a, const Attitude& b) {
  double d = std::fmod(a.roll_deg - b.roll_deg, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d < -180.0) d += 360.0;
  return d;
}

}  // namespace starcal
