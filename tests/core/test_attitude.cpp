#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "starcal/attitude.hpp"
#include "starcal/error.hpp"

namespace starcal {
namespace {

TEST(Attitude, BoresightIsCameraZAndPointsAtRaDec) {
  const Attitude attitude{10.0, 35.0, 0.0};
  const Eigen::Matrix3d r = cameraFromInertial(attitude);
  const Eigen::Vector3d boresight_inertial = unitVectorFromRaDec(10.0, 35.0);
  EXPECT_NEAR((r * boresight_inertial - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
}

TEST(Attitude, RollZeroPutsNorthAlongCameraY) {
  const Eigen::Matrix3d r = cameraFromInertial({40.0, 20.0, 0.0});
  const Eigen::Vector3d towards_north = r * unitVectorFromRaDec(40.0, 21.0);
  EXPECT_GT(towards_north.y(), 0.0);
  EXPECT_NEAR(towards_north.x(), 0.0, 1e-12);
}

TEST(Attitude, RaDecRollRotationQuaternionRoundTrips) {
  std::mt19937_64 rng(42);
  for (int i = 0; i < 1000; ++i) {
    const Attitude a = randomAttitude(rng);
    const Attitude from_matrix = attitudeFromCameraFromInertial(cameraFromInertial(a));
    const Attitude from_quaternion = attitudeFromQuaternion(quaternionFromAttitude(a));
    for (const Attitude& b : {from_matrix, from_quaternion}) {
      EXPECT_LT(boresightSeparationDeg(a, b), 1e-9);
      EXPECT_NEAR(rollDifferenceDeg(a, b), 0.0, 1e-7);
      EXPECT_NEAR((cameraFromInertial(a) - cameraFromInertial(b)).norm(), 0.0, 1e-9);
    }
  }
}

TEST(Attitude, RandomAttitudesAreUniformOnTheSphere) {
  std::mt19937_64 rng(3);
  const int n = 40000;
  int north = 0, polar_cap = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const Attitude a = randomAttitude(rng);
    const Eigen::Vector3d u = unitVectorFromRaDec(a.ra_deg, a.dec_deg);
    mean += u / n;
    north += u.z() > 0;
    polar_cap += u.z() > 0.9;  // cap of area fraction 0.05
  }
  EXPECT_LT(mean.norm(), 0.02);
  EXPECT_NEAR(north / double(n), 0.5, 0.01);
  EXPECT_NEAR(polar_cap / double(n), 0.05, 0.005);
}

// A pointing the user gives is RA,DEC,ROLL in degrees, finite, with DEC in [-90, 90]; every door
// (the CLI's --pointing, Python's render) refuses the rest in these words, naming its option.
TEST(Attitude, APointingIsThreeFiniteDegreesWithDecWithinTheSphere) {
  const Attitude pointing = pointingFromText("83.8,-5.4,12", "--pointing");
  EXPECT_DOUBLE_EQ(pointing.ra_deg, 83.8);
  EXPECT_DOUBLE_EQ(pointing.dec_deg, -5.4);
  EXPECT_DOUBLE_EQ(pointing.roll_deg, 12.0);
  const auto refusal = [](const std::string& text) {
    try {
      pointingFromText(text, "--pointing");
    } catch (const InputError& error) {
      return std::string(error.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(refusal("10,95,0"), "--pointing: DEC must lie in [-90, 90]");
  EXPECT_EQ(refusal("10,abc"), "--pointing: '10,abc' is not RA,DEC,ROLL in degrees");
  EXPECT_EQ(refusal("1,2,3,4"), "--pointing: '1,2,3,4' is not RA,DEC,ROLL in degrees");
  EXPECT_EQ(refusal("1,2x,3"), "--pointing: '1,2x,3' is not RA,DEC,ROLL in degrees");
  EXPECT_EQ(refusal("nan,0,0"), "--pointing: values must be finite");
  EXPECT_THROW(checkedPointing(0.0, 0.0, INFINITY, "pointing"), InputError);
}

}  // namespace
}  // namespace starcal
