// The pair equations seen from outside: one pair's residual, a whole linearisation and the
// angle errors, for tests and plots; each from the same code as the fit.
#include <vector>

#include <Eigen/Core>

#include "normal_sums.hpp"
#include "pair_model.hpp"
#include "pair_system.hpp"
#include "starcal/calibrate.hpp"

namespace starcal {

using calib::forEachResidual;
using calib::measure;
using calib::PairSystem;
using calib::PairTerm;
using calib::pairAngleErrorArcsec;
using calib::pairTerm;
using calib::parametersOf;
using calib::Vector6;

PairResidual pairResidual(const CameraModel& camera, const CalibrationStar& a, const CalibrationStar& b) {
  const PairTerm term = pairTerm(measure(camera, a), measure(camera, b), a.reference, b.reference);
  return {term.residual, term.gradient};
}

PairLinearisation lineariseAllPairs(const std::vector<CalibrationFrame>& frames, const CameraModel& camera, double robust_scale) {
  const PairSystem system(frames, camera, {0, 1, 2, 3, 4, 5});
  const Vector6 theta = parametersOf(camera);
  const PairSystem::Linearised linearised = system.linearise(theta, robust_scale);
  PairLinearisation out{{}, linearised.rhs, linearised.normal};
  forEachResidual(frames, linearised.directions, {0, frames.size()}, [&](double r) { out.residuals.push_back(r); });
  return out;
}

double pairAngleRmsArcsec(const std::vector<CalibrationFrame>& frames, const CameraModel& camera) {
  const PairSystem system(frames, camera, {});
  return system.angleErrorRms(parametersOf(camera));
}

std::vector<PairAngleError> pairAngleErrors(const std::vector<CalibrationFrame>& frames, const CameraModel& camera) {
  std::vector<PairAngleError> out;
  const Eigen::Vector2d centre(0.5 * (camera.width_px - 1), 0.5 * (camera.height_px - 1));
  for (const auto& frame : frames) {
    std::vector<Eigen::Vector3d> w;
    std::vector<double> radius;
    for (const auto& star : frame.stars) {
      w.push_back(measure(camera, star).w);
      radius.push_back((Eigen::Vector2d(star.x_px, star.y_px) - centre).norm());
    }
    for (std::size_t i = 0; i < w.size(); ++i) {
      for (std::size_t j = i + 1; j < w.size(); ++j) {
        out.push_back({radius[i], radius[j],
                       pairAngleErrorArcsec(w[i], w[j], frame.stars[i].reference, frame.stars[j].reference)});
      }
    }
  }
  return out;
}

}  // namespace starcal
