// The pair equations seen from outside: one pair's residual, a whole linearisation and the
// angle errors, for tests and plots; each from the same code as the fit.
#include <type_traits>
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
using calib::pairAngleErrorArcsec;
using calib::pairTerm;
using calib::parametersOf;

namespace {

// f(std::integral_constant<DistortionModel, M>{}) for the camera's model M.
template <class F>
auto forModelOf(const CameraModel& camera, const F& f) {
  if (camera.distortion_model == DistortionModel::kBrownConrady) return f(std::integral_constant<DistortionModel, DistortionModel::kBrownConrady>{});
  if (camera.distortion_model == DistortionModel::kFisheye) return f(std::integral_constant<DistortionModel, DistortionModel::kFisheye>{});
  return f(std::integral_constant<DistortionModel, DistortionModel::kRadial>{});
}

}  // namespace

PairResidual pairResidual(const CameraModel& camera, const CalibrationStar& a, const CalibrationStar& b) {
  return forModelOf(camera, [&](auto model) {
    constexpr DistortionModel M = decltype(model)::value;
    const auto term = pairTerm(measure<M>(camera, a), measure<M>(camera, b), a.reference, b.reference);
    return PairResidual{term.residual, term.gradient};
  });
}

PairLinearisation lineariseAllPairs(const std::vector<CalibrationFrame>& frames, const CameraModel& camera, double robust_scale) {
  return forModelOf(camera, [&](auto model) {
    constexpr DistortionModel M = decltype(model)::value;
    std::vector<int> every_slot(calib::kSlots<M>);
    for (int k = 0; k < calib::kSlots<M>; ++k) every_slot[k] = k;
    const PairSystem<M> system(frames, camera, every_slot);
    const auto linearised = system.linearise(parametersOf<M>(camera), robust_scale);
    PairLinearisation out{{}, linearised.rhs, linearised.normal};
    forEachResidual(frames, linearised.directions, {0, frames.size()}, [&](double r) { out.residuals.push_back(r); });
    return out;
  });
}

double pairAngleRmsArcsec(const std::vector<CalibrationFrame>& frames, const CameraModel& camera) {
  return forModelOf(camera, [&](auto model) {
    constexpr DistortionModel M = decltype(model)::value;
    const PairSystem<M> system(frames, camera, {});
    return system.angleErrorRms(parametersOf<M>(camera));
  });
}

std::vector<PairAngleError> pairAngleErrors(const std::vector<CalibrationFrame>& frames, const CameraModel& camera) {
  std::vector<PairAngleError> out;
  const Eigen::Vector2d centre(0.5 * (camera.width_px - 1), 0.5 * (camera.height_px - 1));
  for (const auto& frame : frames) {
    std::vector<Eigen::Vector3d> w;
    std::vector<double> radius;
    for (const auto& star : frame.stars) {
      w.push_back(forModelOf(camera, [&](auto model) { return measure<decltype(model)::value>(camera, star).w; }));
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
